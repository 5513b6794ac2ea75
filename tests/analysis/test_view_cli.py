"""``swarm-des view RUN_DIR`` writes the replay of a run folder and prints its path."""

from __future__ import annotations

import argparse
import json

import pytest

from analysis.view_cli import ViewCommand
from swarm_des.config import SwarmConfig
from swarm_des.errors import DataFileError
from swarm_des.rundata import write_run_data
from swarm_des.simulation import Simulation


class Idle:
    def on_start(self, ctx):
        ctx.set_state("awake")


def parse(argv):
    parser = argparse.ArgumentParser()
    cmd = ViewCommand()
    cmd.add_arguments(parser)
    return cmd, parser.parse_args(argv)


def test_view_writes_replay_html_and_prints_its_path(tmp_path, capsys):
    result = Simulation(
        SwarmConfig(robots=5, snapshot_interval=0.5, dormant=(0.0, 1.0)), lambda i: Idle(), seed=1
    ).run(until=2.0)
    write_run_data(tmp_path, result, messages=False)
    (tmp_path / "summary.json").write_text(json.dumps({"robots": 5, "seed": 1}))
    cmd, args = parse([str(tmp_path)])
    assert cmd.run(args) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str((tmp_path / "replay.html").resolve())
    page = (tmp_path / "replay.html").read_text(encoding="utf-8")
    assert "swarm-des: run, 5 robots, seed 1" in page and "window.swarmReplay" in page
    assert "<script src" not in page and "<link" not in page  # nothing to fetch


def test_view_of_a_folder_without_run_data_is_a_clear_error(tmp_path):
    cmd, args = parse([str(tmp_path)])
    with pytest.raises(DataFileError, match="graph.parquet:0: missing"):
        cmd.run(args)
