"""Tests of ``swarm-des run consensus`` and ``swarm-des run roles``."""

from __future__ import annotations

import json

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
