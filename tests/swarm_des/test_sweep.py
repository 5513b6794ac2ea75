"""Sweeps: one row per run, resume by parameter hash, failures as rows, SIGKILL-safe."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import swarm_des
from swarm_des.cli import main
from swarm_des.errors import ConfigError
from swarm_des.experiment import parse_grid, plan, read_study, run_key

ROOT = Path(__file__).resolve().parents[2]


def sweep_cli(*argv, **kw):
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "swarm_des.cli", "sweep", *argv],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **kw,
    )  # fmt: skip


def records(out: Path) -> dict[str, float]:
    return {p.stem: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}


def test_grid_and_plan():
    assert parse_grid(["loss=0,0.1", "mode=async"]) == {"loss": [0, 0.1], "mode": ["async"]}
    runs = plan("gossip", grid={"loss": [0, 0.1], "robots": [10, 20]}, seeds=3)
    assert len(runs) == 12 and len({r.key for r in runs}) == 12
    assert runs[0].factors == {"loss": 0, "robots": 10} and runs[0].seed == 0
    # the key is the run's full parameters: a fixed setting changes it too
    again = plan("gossip", grid={"loss": [0]}, seeds=1, settings={"robots": 10})
    assert again[0].key == run_key("gossip", {"robots": 10, "loss": 0}, 0)
    assert again[0].key != plan("gossip", grid={"loss": [0]}, settings={"robots": 11})[0].key
    with pytest.raises(ConfigError, match="--grid: expected NAME=V1,V2"):
        parse_grid(["loss"])
    with pytest.raises(ConfigError, match="'seed' is set by the sweep itself"):
        plan("gossip", grid={"seed": [1]})


def test_study_file_zip_grid_points(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(
        'scenario = "gossip"\nseeds = 2\n[settings]\nloss = 0.1\n'
        "[zip]\nrobots = [10, 12]\ndegree = [6.0, 8.0]\n[grid]\nmoving = [false, true]\n"
    )
    doc = read_study(study)
    runs = plan("gossip", grid=doc["grid"], zipped=doc["zip"], seeds=doc["seeds"],
                settings=doc["settings"])  # fmt: skip
    assert len(runs) == 2 * 2 * 2
    assert {(r.factors["robots"], r.factors["degree"]) for r in runs} == {(10, 6.0), (12, 8.0)}
    assert all(r.settings["loss"] == 0.1 for r in runs)
    study.write_text('scenario = "gossip"\nsed = 3\n')
    with pytest.raises(ConfigError, match="unknown key 'sed'"):
        read_study(study)


def test_sweep_table_resume_and_changed_factor(tmp_path, capsys):
    out = tmp_path / "S"
    argv = ["sweep", "gossip", "--robots", "12", "--grid", "loss=0,0.2", "--seeds", "3",
            "--workers", "2", "--out", str(out), "--json"]  # fmt: skip
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 6
    frame = pd.read_parquet(out / "results.parquet")
    assert len(frame) == 6 and frame.columns.is_unique
    assert list(frame.columns[:4]) == ["key", "scenario", "loss", "seed"]
    for col in ("status", "error", "version", "digest", "wall_s", "events", "converged"):
        assert col in frame
    columns = list(frame.columns)
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(frame.columns) and len(csv) == 6
    before = records(out)
    assert main(argv) == 0  # the same command: nothing runs again
    assert records(out) == before
    argv[argv.index("loss=0,0.2")] = "loss=0,0.3"
    assert main(argv) == 0  # one value changed: only its 3 runs
    after = records(out)
    assert len(set(after) - set(before)) == 3
    assert all(after[k] == before[k] for k in before)
    frame = pd.read_parquet(out / "results.parquet")
    assert sorted(frame["loss"].unique()) == [0.0, 0.3] and len(frame) == 6
    assert list(frame.columns) == columns  # rows read back from disk keep the column order


def test_same_rows_as_single_runs(tmp_path, capsys):
    frame = swarm_des.sweep("gossip", grid={"loss": [0.1]}, seeds=[4], robots=12,
                            executor="serial")  # fmt: skip
    assert main(["run", "gossip", "--robots", "12", "--loss", "0.1", "--seed", "4", "--json"]) == 0
    single = json.loads(capsys.readouterr().out)
    row = frame.iloc[0]
    assert row["digest"] == single["digest"] and row["events"] == single["events"]
    outcome = swarm_des.run("gossip", robots=12, loss=0.1, seed=4)
    assert outcome.digest == single["digest"]
    assert outcome.summary["messages_sent"] == single["messages_sent"]


def test_failing_runs_are_rows_and_the_sweep_goes_on(tmp_path, capsys):
    out = tmp_path / "F"
    code = main(["sweep", "consensus", "--grid", "decisions=1,2", "--seeds", "2",
                 "--workers", "2", "--out", str(out), "--json"])  # fmt: skip
    assert code == 1  # some runs failed
    info = json.loads(capsys.readouterr().out)
    assert info == {**info, "runs": 4, "failed": 2}
    frame = pd.read_parquet(out / "results.parquet")
    bad = frame[frame["status"] == "error"]
    assert sorted(bad["decisions"]) == [1, 1]
    for _, row in bad.iterrows():
        assert row["key"] in row["error"] and "--decisions: must be >= 2" in row["error"]
    assert (frame[frame["status"] == "ok"]["agreement"]).all()


def test_sweep_errors_are_one_line(tmp_path):
    for argv, message in (
        (["gossip", "--grid", "loss", "--out", str(tmp_path / "a")], "--grid: expected"),
        (["nosuch", "--out", str(tmp_path / "b")], "unknown scenario 'nosuch'"),
        (["gossip", "--robts", "3", "--out", str(tmp_path / "c")], "unrecognized arguments"),
        (["gossip", "--workers", "0", "--out", str(tmp_path / "d")], "--workers: must be >= 1"),
    ):
        proc = sweep_cli(*argv)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, err
        assert len(err.strip().splitlines()) == 1 and message in err, err


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(x) for x in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


@pytest.mark.slow
def test_sigkill_loses_only_runs_in_flight_and_leaves_no_workers(tmp_path):
    out = tmp_path / "K"
    argv = ["consensus", "--network", "30-1", "--grid", "loss=0,0.1,0.2,0.3", "--seeds", "5",
            "--workers", "2", "--out", str(out), "--quiet"]  # fmt: skip
    proc = sweep_cli(*argv)
    deadline = time.monotonic() + 240
    while len(records(out) if (out / "runs").exists() else {}) < 8:
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    done = records(out)
    assert 8 <= len(done) < 20
    time.sleep(2.0)
    assert workers and not [w for w in workers if _alive(w)], "workers outlived the sweep"
    assert not list((out / "runs").glob(".*"))  # no half-written record
    again = sweep_cli(*argv)
    _, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    after = records(out)
    assert all(after[k] == done[k] for k in done)  # finished runs were not run again
    frame = pd.read_parquet(out / "results.parquet")
    assert len(frame) == 20 and frame["key"].is_unique and (frame["status"] == "ok").all()


def test_ctrl_c_while_the_pool_shuts_down_ends_its_workers(monkeypatch):
    # Ctrl-C landing in the final shutdown (after the last run came back) left the idle
    # workers waiting for work, and the interpreter's exit then joined them for ever
    from concurrent.futures import ProcessPoolExecutor

    from swarm_des import experiment

    pools = []
    real = ProcessPoolExecutor.shutdown

    def interrupted(self, wait=True, *, cancel_futures=False):
        if not pools:
            # the pool itself is kept: collected, it would stop its workers, which the
            # interpreter's exit does not wait for
            pools.append((self, list(self._processes.values())))
            raise KeyboardInterrupt  # as if Ctrl-C came in the middle of it
        return real(self, wait, cancel_futures=cancel_futures)

    monkeypatch.setattr(ProcessPoolExecutor, "shutdown", interrupted)
    runs = plan("gossip", grid={"loss": [0.0, 0.1]}, seeds=[1], settings={"robots": 8})
    with pytest.raises(KeyboardInterrupt):
        experiment._run_process_pool([[r] for r in runs], 2, lambda record: None)
    pool, workers = pools[0]
    try:
        assert len(workers) == 2
        deadline = time.monotonic() + 10.0
        while any(p.is_alive() for p in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(p.is_alive() for p in workers)
    finally:
        for p in workers:
            p.kill()
        real(pool, True, cancel_futures=True)
