"""Tests of ``swarm-des run consensus`` and ``swarm-des run roles``."""

from __future__ import annotations

import json

import pytest

from swarm_des.cli import main

CONSENSUS_KEYS = {
    "robots", "decisions", "seed", "agreement", "decision", "first_agreement_time",
    "commit_time", "periods", "messages_sent", "wall_s",
}  # fmt: skip
ROLES_KEYS = {
    "robots", "seed", "bijection", "views_consistent", "final_time", "periods",
    "messages_sent", "wall_s",
}  # fmt: skip


def test_run_consensus_json(capsys, tmp_path):
    argv = ["run", "consensus", "--network", "30-1", "--decisions", "5", "--seed", "2"]
    assert main([*argv, "--json", "--quiet", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert CONSENSUS_KEYS <= set(summary)
    assert summary["agreement"] and summary["robots"] == 30 and summary["seed"] == 2
    assert (tmp_path / "metrics.csv").read_text().startswith("time,groups")
    assert (tmp_path / "summary.json").exists()


def test_run_roles_json_with_loss(capsys):
    argv = ["run", "roles", "--network", "30-1", "--loss", "0.1", "--json", "--quiet"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert ROLES_KEYS <= set(summary)
    assert summary["bijection"] and summary["views_consistent"]


def test_bad_flags_exit_2(capsys):
    assert main(["run", "consensus", "--network", "30-1", "--decisions", "1", "--quiet"]) == 2
    assert "--decisions" in capsys.readouterr().err
    assert main(["run", "roles", "--network", "30-1", "--robots", "4", "--quiet"]) == 2


REVERSAL = [
    "run", "consensus", "--network", "100-3", "--decisions", "30", "--seed", "1",
    "--forced", "22,34,36,50,57,61,72,87,91,92:0",
    "--stubborn", "8,9,20,22,24,27,34,36,44,45,50,52,57,61,67,72,77:1@5",
    "--stubborn", "87,91,92:1",
    "--json", "--quiet",
]  # fmt: skip


@pytest.mark.parametrize("leader", [[], ["--leader", "senior"]], ids=["default", "senior"])
def test_stubborn_minority_reverses_the_decision_from_the_cli(capsys, leader):
    # the reference's experiment: forced top-right robots, then 20 stubborn robots for option 1
    # (seed 1 stalled for 315 s of wall time with the default leaders before they were fixed)
    assert main([*REVERSAL, *leader]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["agreement"] and summary["decision"] == 1
    assert not summary["early_commit"]


def test_forced_and_stubborn_flags_in_rounds_mode(capsys):
    assert main([*REVERSAL, "--mode", "rounds"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["agreement"] and summary["decision"] == 1


def test_bad_forced_and_stubborn_flags_name_the_flag(capsys):
    base = ["run", "consensus", "--network", "30-1", "--decisions", "3", "--quiet"]
    for extra, words in [
        (["--forced", "3,4"], "--forced: expected IDS:OPTION"),
        (["--forced", "3:3"], "option 3 not in 0..2"),
        (["--stubborn", "31:1"], "no robot 31"),
        (["--stubborn", "3:1@x"], "K after @"),
        (["--forced", "3:0", "--forced", "3:1"], "robot 3 already given option 0"),
    ]:
        assert main([*base, *extra]) == 2
        assert words in capsys.readouterr().err, extra


def test_until_inf_ends_by_the_stall_stop(capsys):
    # two stubborn robots of different options: agreement can never come, and with
    # --until inf only the stall stop ends the run
    argv = ["run", "consensus", "--network", "30-1", "--seed", "1"]
    stubborn = ["--stubborn", "0:0", "--stubborn", "29:1"]
    assert main([*argv, *stubborn, "--until", "inf", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["stop_reason"] == "stalled" and not summary["agreement"]
    assert summary["sim_time"] < 20.0
    assert summary["parts"][-1]["decision"] is None  # the robots that never committed


def test_a_cut_vertex_crashed_at_start_ends_in_one_decision_per_part(capsys):
    # robot 20 is a cut vertex of 30-1: crashed at t = 0 it cuts 4 robots off, which
    # decide on their own once their part has been quiet (they used to stall)
    argv = ["run", "consensus", "--network", "30-1", "--seed", "1", "--crash", "20@0"]
    assert main([*argv, "--until", "inf", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["stop_reason"] == "stop_when" and not summary["early_commit"]
    assert sorted(len(p["robots"]) for p in summary["parts"]) == [4, 25]
    assert all(p["decision"] is not None for p in summary["parts"])


def test_a_partition_for_good_from_the_cli_records_each_part(capsys, tmp_path):
    # the 10 left-most robots of 30-1 cut off from 0.5 s on: two parts, one decision each,
    # in the printed summary and the run folder's summary.json
    side = "0,1,3,14,20,21,22,23,24,26"
    argv = ["run", "consensus", "--network", "30-1", "--seed", "1", "--decisions", "3"]
    out = tmp_path / "run"
    assert (
        main([*argv, "--partition", f"{side}@0.5:1e6", "--json", "--quiet", "--out", str(out)]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["stop_reason"] == "stop_when" and not summary["early_commit"]
    parts = sorted(summary["parts"], key=lambda p: len(p["robots"]))
    assert parts[0]["robots"] == [int(i) for i in side.split(",")] and len(parts[1]["robots"]) == 20
    assert all(p["decision"] is not None and p["commit_time"] < 12.0 for p in parts)
    assert json.loads((out / "summary.json").read_text())["parts"] == summary["parts"]


def test_stall_flag_is_checked(capsys):
    base = ["run", "consensus", "--network", "30-1", "--quiet"]
    for extra in (["--stall", "0"], ["--stall", "-1"], ["--stall", "inf"]):
        assert main([*base, *extra]) == 2
        assert "--stall" in capsys.readouterr().err
    assert main([*base, "--mode", "rounds", "--until", "inf"]) == 2
    assert "--until" in capsys.readouterr().err
