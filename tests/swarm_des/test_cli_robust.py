"""Bad destinations, bad config files, closed pipes, full disks and signals: one line, never
a traceback, and a run folder that holds one complete run or does not exist."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from swarm_des.cli import main

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
CLI = [sys.executable, "-m", "swarm_des.cli"]


def one_line(capsys, code, expected_code=2):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == expected_code
    assert len(err) == 1 and err[0].startswith("swarm-des: error:"), err
    return err[0]


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("/proc/swarm-des-x", "--out: cannot create /proc/swarm-des-x"),
        ("FILE", "exists and is not a folder"),
        ("FILE/under", "is a file, so"),
        ("", "--out: must name a folder; got an empty path"),
        ("FULL", "is not empty (use --force to replace it)"),
    ],
)
def test_destination_is_checked_before_the_run(tmp_path, capsys, monkeypatch, out, message):
    (tmp_path / "FILE").write_text("x")
    (tmp_path / "FULL").mkdir()
    (tmp_path / "FULL" / "old.txt").write_text("x")
    started = []
    import swarm_des.runner as runner

    monkeypatch.setattr(runner.ScenarioEnv, "__init__", lambda *a: started.append(1) or None)
    target = out.replace("FILE", str(tmp_path / "FILE")).replace("FULL", str(tmp_path / "FULL"))
    line = one_line(capsys, main(["run", "gossip", "--robots", "5", "--out", target]))
    assert message in line and not started  # refused before any simulation
    assert (tmp_path / "FULL" / "old.txt").exists()
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name]


def test_force_replaces_the_folder_whole(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "consensus", "--out", str(out), "--quiet"]) == 0
    assert (out / "metrics.csv").exists()
    assert main(["run", "gossip", "--robots", "5", "--out", str(out), "--force", "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["config.toml", "graph.parquet", "summary.json", "trace.jsonl"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no stale sibling


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("DIR", "is a folder, not a config file"),
        ("\ufeff[swarm]\nrobots = 3\n".encode("utf-16"), "not UTF-8 text"),
        (b"[swarm\n", "not valid TOML"),
    ],
)
def test_unreadable_config_files(tmp_path, capsys, content, message):
    path = tmp_path / "c.toml"
    if content == "DIR":
        path.mkdir()
    else:
        path.write_bytes(content)
    assert message in one_line(capsys, main(["run", "gossip", "--config", str(path)]))


def test_until_inf_is_refused(capsys):
    # (consensus and the missions have stall detectors: they accept inf, see their tests)
    for name in ("gossip",):
        line = one_line(capsys, main(["run", name, "--until", "inf"]))
        assert "--until: must be a finite time > 0" in line


def test_closed_pipe_and_full_disk_are_one_line():
    for shell in (
        f"{' '.join(CLI)} run gossip --robots 8 | true",
        f"{' '.join(CLI)} run gossip --robots 8 > /dev/full",
    ):
        proc = subprocess.run(
            ["bash", "-c", shell + "; echo rc=${PIPESTATUS[0]}"],
            capture_output=True, text=True, env=ENV, timeout=120,
        )  # fmt: skip
        assert proc.stdout.strip().endswith("rc=2"), (shell, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
        assert proc.stderr.strip().splitlines()[-1].startswith("swarm-des: error: cannot write")


def _folder_is_whole_or_absent(out: Path, old_digest: str | None) -> str:
    siblings = [p.name for p in out.parent.iterdir() if p.name != out.name]
    assert not siblings, f"left behind: {siblings}"
    if not out.exists():
        assert old_digest is None, "the previous complete run was lost"
        return "absent"
    names = sorted(p.name for p in out.iterdir())
    assert names == ["config.toml", "graph.parquet", "summary.json", "trace.jsonl"], names
    digest = json.loads((out / "summary.json").read_text())["header"]["digest"]
    lines = (out / "trace.jsonl").read_text().splitlines()
    assert all(json.loads(line) for line in lines)
    return "old" if digest == old_digest else "new"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_folder_integrity_under_signals_at_random_moments(tmp_path, sig):
    rng = np.random.default_rng(int(sig))
    argv = [*CLI, "run", "gossip", "--robots", "150", "--seed", "2", "--quiet"]
    # the moments are drawn over one whole run timed here, start-up included: a delay fixed
    # in seconds let every signal of the test come after the run on a fast, quiet machine
    start = time.perf_counter()
    subprocess.run([*argv, "--out", str(tmp_path / "timed" / "run")], env=ENV, check=True)
    whole = time.perf_counter() - start
    seen = set()
    for i in range(8):
        out = tmp_path / f"case{i}" / "run"
        out.parent.mkdir()
        old = None
        if i % 2:  # half of the cases replace an existing run with --force
            subprocess.run([*argv, "--robots", "10", "--out", str(out)], env=ENV, check=True)
            old = json.loads((out / "summary.json").read_text())["header"]["digest"]
        proc = subprocess.Popen(
            [*argv, "--out", str(out), "--force"], env=ENV,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=_as_a_shell_starts_it,
        )  # fmt: skip
        time.sleep(float(rng.uniform(0.0, whole)))
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, err
        assert proc.returncode in (0, 130, 143, -int(sig)), (proc.returncode, err)
        if proc.returncode == 130:
            assert err.strip().splitlines()[-1] == "swarm-des: interrupted"
        seen.add(_folder_is_whole_or_absent(out, old))
    state = (signal.getsignal(sig), signal.pthread_sigmask(signal.SIG_BLOCK, []))
    assert seen - {"new"}, f"no signal acted before a run's end; the test tested nothing {state}"


def _as_a_shell_starts_it() -> None:
    """In the child before exec: the signals' default actions, none blocked. A child
    inherits an ignored or blocked signal, and a suite started as a background job of a
    non-interactive shell (``pytest &``, as a CI script or a tool may start it) has SIGINT
    ignored from the start: a probe at the session's start saw ``SIG_IGN`` before any test
    ran, so no test leaves it so. Without this, SIGINT reached no run of this test there."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def _python_start_up() -> float:
    """Wall time of a bare ``python -c pass`` here: before it, no swarm-des code runs yet.

    The median of three: one start-up slowed by a load spike made the maximum longer than
    a whole run, and every signal of one test then came after its run had ended."""
    times = []
    for _ in range(3):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], env=ENV, check=True)
        times.append(time.perf_counter() - start)
    return sorted(times)[1]


@pytest.mark.slow
def test_ctrl_c_in_the_first_second_of_any_command(tmp_path):
    base = _python_start_up()
    for k, delay in enumerate(base + d for d in (0.05, 0.2, 0.4, 0.7, 1.0)):
        # a fresh folder each time: a sweep finished in an earlier attempt (or an earlier
        # suite: /tmp outlives it) would answer "already done" and end right at the signal
        out = str(tmp_path / f"sweep-{k}")
        for command in (["run", "consensus"], ["sweep", "gossip", "--out", out]):
            proc = subprocess.Popen(
                [*CLI, *command], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                text=True,
            )  # fmt: skip
            time.sleep(delay)
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=120)
            assert "Traceback" not in err, (delay, command, err)
            # -2 (ended by SIGINT at interpreter exit) is status 130 to a shell too
            assert proc.returncode in (0, 130, -2), (delay, command, proc.returncode, err)
            # a signal inside the interpreter's own start-up ends it before any Python code
            # runs: status -2 and nothing printed, which is what a shell's Ctrl-C gives too
            if proc.returncode != 0 and err.strip():
                assert err.strip().splitlines()[-1] == "swarm-des: interrupted"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_just_after_the_work_is_done_is_never_a_death_by_signal(tmp_path, sig):
    # The tear-down after a sweep (its worker pool joined, the interpreter finalised) takes
    # about a tenth of a second, and Python restores the default handlers in it: a signal
    # sent 30-100 ms after the "done" line ended the process by that signal (status -2)
    # after its output was complete, with no word of an interruption. CI met this in the
    # test above. Now the signal is ignored once the work is done (exit 0, the output
    # complete), or, a moment earlier, the command says it was interrupted.
    for k, delay in enumerate((0.0, 0.03, 0.06, 0.1)):
        proc = subprocess.Popen(
            [*CLI, "sweep", "gossip", "--out", str(tmp_path / f"s{k}")], env=ENV,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        err = ""
        for line in proc.stderr:
            err += line
            if " done, " in line:
                break
        time.sleep(delay)
        proc.send_signal(sig)
        try:
            err += proc.communicate(timeout=60)[1]
        except subprocess.TimeoutExpired:
            # (it hung once: a Ctrl-C during the pool's shutdown left the workers waiting
            # for work, and the interpreter's exit joined them for ever)
            proc.kill()
            proc.communicate()
            raise AssertionError(f"hung after a signal {delay} s after the last run") from None
        assert "Traceback" not in err, (delay, err)
        said = "swarm-des: interrupted" if sig == signal.SIGINT else "swarm-des: terminated"
        code = 130 if sig == signal.SIGINT else 143
        last = err.strip().splitlines()[-1]
        # ended by the signal after saying so (-sig: 128 + sig to a shell) is an interruption too
        assert proc.returncode in (0, code, -sig), (delay, proc.returncode, err)
        assert proc.returncode == 0 or last == said, (delay, err)
        assert (tmp_path / f"s{k}").is_dir()


def test_main_called_from_python_leaves_sigterm_as_it_was() -> None:
    from swarm_des.cli import main

    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    hook = sys.unraisablehook
    sigint = signal.getsignal(signal.SIGINT)
    assert main(["run", "gossip", "--robots", "6", "--seed", "1", "--quiet", "--json"]) == 0
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert sys.unraisablehook is hook
    # the console script ignores Ctrl-C once its work is done; a caller's process must not
    assert signal.getsignal(signal.SIGINT) is sigint


class _Dying:
    """Its ``__del__`` raises what a Ctrl-C landing there would raise."""

    def __del__(self) -> None:
        raise KeyboardInterrupt


def test_a_signal_swallowed_in_a_del_is_raised_again_in_the_main_flow(monkeypatch) -> None:
    # found under load: a SIGTERM that landed in an import's weakref callback was printed
    # as "Exception ignored ... Traceback" and lost; the hook raises it again by SIGALRM
    from swarm_des.cli import _redeliver_swallowed

    monkeypatch.setattr(sys, "unraisablehook", _redeliver_swallowed)
    previous = signal.getsignal(signal.SIGALRM)
    try:
        with pytest.raises(KeyboardInterrupt):
            _Dying()  # Python swallows the exception at the __del__ ...
            time.sleep(2.0)  # ... and it comes back here, not after the sleep
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_other_unraisable_exceptions_go_to_the_default_hook() -> None:
    from types import SimpleNamespace

    from swarm_des.cli import _redeliver_swallowed

    seen = []
    args = SimpleNamespace(exc_type=ValueError)
    _redeliver_swallowed(args, previous=seen.append)
    assert seen == [args]
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
