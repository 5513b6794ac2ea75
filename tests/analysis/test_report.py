"""swarm-des report: statistics per group, a seeded bootstrap interval, the plot."""

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis.report import factor_columns, summarise, unit_of
from analysis.report_cli import ReportCommand
from swarm_des.errors import ConfigError


def table() -> pd.DataFrame:
    rng = np.random.default_rng(1)
    rows = []
    for loss in (0.0, 0.2):
        for mode in ("a", "b"):
            for seed in range(8):
                rows.append({"key": f"{loss}{mode}{seed}", "scenario": "x", "loss": loss,
                             "mode": mode, "seed": seed, "status": "ok", "error": None,
                             "agreement": seed != 0, "periods": 10 + 20 * loss + rng.normal(),
                             "wall_s": 0.1})  # fmt: skip
    return pd.DataFrame(rows)


def test_statistics_per_group():
    frame = table()
    assert factor_columns(frame) == ["loss", "mode"]
    got = summarise(frame, ["periods"])
    assert len(got) == 4 and set(got["n"]) == {8}
    assert np.allclose(got["success_rate"], 7 / 8)  # seed 0 did not agree
    one = frame[(frame.loss == 0.2) & (frame["mode"] == "b") & frame.agreement]["periods"]
    row = got[(got.loss == 0.2) & (got["mode"] == "b")].iloc[0]
    assert row["n_values"] == 7
    assert row["median"] == pytest.approx(np.median(one), abs=1e-6)
    assert row["mean"] == pytest.approx(one.mean(), abs=1e-6)
    assert row["ci_low"] < row["mean"] < row["ci_high"]
    assert row["iqr"] == pytest.approx(np.subtract(*np.percentile(one, [75, 25])), abs=1e-6)
    assert summarise(frame, ["periods"]).equals(got)  # seeded: the same every time


def test_errors_and_units():
    with pytest.raises(ConfigError, match="no column 'nope'"):
        summarise(table(), ["nope"])
    assert unit_of("sim_time") == "s" and unit_of("periods") == "control periods"


def test_command_table_csv_and_plot(tmp_path, capsys):
    frame = table()
    frame.to_parquet(tmp_path / "results.parquet", index=False)
    parser = __import__("argparse").ArgumentParser()
    cmd = ReportCommand()
    cmd.add_arguments(parser)
    csv, png = str(tmp_path / "r.csv"), str(tmp_path / "p.png")
    args = parser.parse_args([str(tmp_path), "--metric", "periods", "--csv", csv, "--plot", png])
    assert cmd.run(args) == 0
    out = capsys.readouterr().out
    assert "ci_low" in out and "success_rate" in out
    assert len(pd.read_csv(tmp_path / "r.csv")) == 4
    with Image.open(tmp_path / "p.png") as im:
        assert im.size[0] > 300


def test_report_through_the_command_line(tmp_path, capsys):
    from swarm_des.cli import main

    table().to_csv(tmp_path / "results.csv", index=False)
    assert main(["report", str(tmp_path / "results.csv"), "--metric", "periods"]) == 0
    assert "success_rate" in capsys.readouterr().out
    assert main(["report", str(tmp_path / "none.csv")]) == 2
    assert "no such results table" in capsys.readouterr().err
