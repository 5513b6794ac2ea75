"""Tests of ``swarm-des network``."""

from __future__ import annotations

import json

from swarm_des.cli import main
from swarm_des.networks import read_network


def test_generate_stats_plot(tmp_path, capsys):
    out = tmp_path / "40-1.txt"
    assert main(["network", "generate", "--size", "40", "--seed", "3", "-o", str(out)]) == 0
    assert read_network(out).size == 40
    capsys.readouterr()
    assert main(["network", "stats", "30-1", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["edges"] == 55 and round(record["hd_absolute"], 4) == 64.9869
    assert main(["network", "stats", str(out)]) == 0
    assert "diameter" in capsys.readouterr().out
    png = tmp_path / "n.png"
    assert main(["network", "plot", "30-1", "-o", str(png)]) == 0
    assert png.stat().st_size > 1000


def test_errors_are_one_line_and_exit_2(tmp_path, capsys):
    assert main(["network", "stats", str(tmp_path / "missing.txt")]) == 2
    err = capsys.readouterr().err.strip()
    assert "missing.txt:0: no such network file" in err and "\n" not in err
    bad = tmp_path / "3-1.txt"
    bad.write_text("0 0\n1 0\n")
    assert main(["network", "stats", str(bad)]) == 2
    assert "3-1.txt:2: name says 3 nodes" in capsys.readouterr().err
