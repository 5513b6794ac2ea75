"""The swarm-des command: conventions every scenario follows."""

import json
import subprocess
import sys

import pytest

from swarm_des.cli import main


def run_cli(*argv):
    return subprocess.run(
        [sys.executable, "-m", "swarm_des.cli", *argv], capture_output=True, text=True, timeout=300
    )


def test_gossip_json_summary(capsys):
    assert (
        main(
            [
                "run",
                "gossip",
                "--robots",
                "60",
                "--seed",
                "3",
                "--latency",
                "exp:0.05",
                "--loss",
                "0.1",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    for key in (
        "robots",
        "seed",
        "sim_time",
        "wall_s",
        "events",
        "messages_sent",
        "messages_delivered",
        "messages_lost",
        "converged",
    ):
        assert key in out
    assert out["robots"] == 60 and out["seed"] == 3
    assert out["converged"] is True and out["detected"] is True
    assert out["messages_lost"] > 0


def test_out_writes_summary_config_trace(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "gossip", "--robots", "20", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {
        "summary.json",
        "config.toml",
        "trace.jsonl",
        "graph.parquet",  # no snapshots: no others
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == 20
    lines = (out / "trace.jsonl").read_text().splitlines()
    assert lines and all(json.loads(line)["kind"] for line in lines)
    # the written config reproduces the run
    assert main(["run", "gossip", "--config", str(out / "config.toml"), "--json"]) == 0
    again = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert again["events"] == summary["events"]


def test_flags_override_config_file(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[swarm]\nrobots = 15\n[swarm.radio]\nloss = 0.2\nlatency = "const:0.01"\n')
    assert main(["run", "gossip", "--config", str(cfg), "--robots", "12", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robots"] == 12 and out["messages_lost"] > 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "gossip", "--loss", "1.5"], "RadioConfig.loss: must be a probability"),
        (["run", "gossip", "--latency", "fast"], "RadioConfig.latency: must be one of"),
        (["run", "gossip", "--crash", "3"], "--crash: must be ROBOT@TIME"),
        (["run", "gossip", "--seed", "-4"], "--seed: must be >= 0; got -4"),
        (["run", "gossip", "--config", "/nonexistent.toml"], "config file not found"),
        (["run", "gossip", "--robots", "x"], "argument --robots: must be an integer >= 1"),
        (["run", "nosuch"], "invalid choice"),
    ],
)
def test_errors_are_one_line_and_exit_2(argv, message):
    proc = run_cli(*argv)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert message in lines[-1]
    assert lines[-1].startswith("swarm-des: error:")
    assert "Traceback" not in proc.stderr


def test_help_everywhere():
    for argv in (["--help"], ["run", "--help"], ["run", "gossip", "--help"]):
        proc = run_cli(*argv)
        assert proc.returncode == 0 and "usage" in proc.stdout


def test_crash_and_partition_flags(capsys):
    assert (
        main(
            [
                "run",
                "gossip",
                "--robots",
                "30",
                "--crash",
                "29@0",
                "--partition",
                "0,1@0:0.5",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["robots"] == 30


def test_progress_reporter_only_after_two_seconds(capsys):
    from swarm_des.cli import _progress

    report = _progress(quiet=False)
    report(1.0, 0.5)
    assert capsys.readouterr().err == ""
    report(12.5, 3.0)
    assert "sim t=" in capsys.readouterr().err
    assert _progress(quiet=True) is None
