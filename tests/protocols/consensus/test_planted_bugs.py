"""The kit finds planted consensus bugs (broken variants defined here, never shipped).

Each search is Hypothesis over connected placements, seeds and a message schedule
(:class:`~swarm_des.testing.HypothesisSchedule`), derandomised, at most 200 examples
(:func:`tests.protocols.kit_props.found_and_shrunk`).
"""

from __future__ import annotations

import argparse
from typing import Any

import pytest

from protocols.consensus.protocol import ConsensusParams, ConsensusRobot
from swarm_des.schedule import save_schedule
from swarm_des.schedule_cli import ReplayScheduleCommand
from swarm_des.testing import HypothesisSchedule, check_termination, commits_from_trace
from tests.protocols.kit_props import cases, consensus_outcome, found_and_shrunk, hunt

UNTIL = 60.0
PARAMS = ConsensusParams(decisions=3)


class LocalCommit(ConsensusRobot):
    """Planted bug: commits on local agreement (settled with its neighbours), no wave."""

    def _maybe_start_wave(self, ctx: Any) -> None:
        if self.committed < 0 and self.settled:
            self._commit(ctx, (0, self.me), int(self.decision))
            return
        super()._maybe_start_wave(ctx)


class CommitOnce(ConsensusRobot):
    """Planted bug: tells its commit once, never again (trusts the radio). It stays alive,
    sending its state as heartbeats, so a neighbour that missed the commit never presumes it
    crashed (which would let that neighbour's part decide on its own and hide the bug)."""

    def _spread_commit(self, ctx: Any) -> None:
        self._broadcast(ctx)


def commit_once_robot(robot_id: int) -> CommitOnce:
    """Factory of :class:`CommitOnce` robots, named in a schedule file's run table."""
    return CommitOnce(PARAMS)


def everyone_commits(sim: Any, result: Any) -> str | None:
    """The check a schedule file names: every live robot committed by the run's end."""
    live = [i for i, r in enumerate(sim.robots) if not r.crashed]
    return check_termination(commits_from_trace(result.trace), live, by=result.sim_time)


# the search for a lost commit looks only at Commit copies: a few dozen per run
COMMITS = {"kinds": ("Commit",), "max_gap": 20}


def _prop(robot: type[ConsensusRobot], **schedule: Any) -> Any:
    def prop(pl: Any, seed: int, data: Any) -> Any:
        src = HypothesisSchedule(data, **schedule)
        out = consensus_outcome(
            pl, seed=seed, params=PARAMS, schedule=src, robot=robot, until=UNTIL
        )
        return out, src, {"pl": pl, "seed": seed}

    return prop


def _replay(robot: type[ConsensusRobot]) -> Any:
    def replay(h: Any, path: Any) -> Any:
        pl, seed = h.case["pl"], h.case["seed"]
        return consensus_outcome(
            pl, seed=seed, params=PARAMS, schedule=path, robot=robot, until=UNTIL
        )

    return replay


@pytest.mark.slow
def test_commit_on_local_agreement_without_the_wave_is_found(tmp_path: Any) -> None:
    found_and_shrunk(
        "local-commit",
        _prop(LocalCommit),
        "no commit before agreement",
        _replay(LocalCommit),
        tmp_path,
    )


@pytest.mark.slow
def test_a_commit_told_once_is_found_and_shrinks_to_the_lost_copy(tmp_path: Any) -> None:
    h = found_and_shrunk(
        "commit-once",
        _prop(CommitOnce, **COMMITS),
        "never committed",
        _replay(CommitOnce),
        tmp_path,
    )
    applied = h.schedule.applied
    assert applied and all(p.kind == "Commit" for p in applied)
    # the command replays it from the file, with the run table
    pl = h.case["pl"]
    run = {
        "config": pl.swarm_config(awake=True).to_dict(),
        "seed": h.case["seed"],
        "positions": pl.positions.tolist(),
        "until": UNTIL,
        "factory": f"{__name__}:commit_once_robot",
        "check": f"{__name__}:everyone_commits",
    }
    path = save_schedule(tmp_path / "with-run.json", h.schedule.schedule(run))
    parser = argparse.ArgumentParser()
    command = ReplayScheduleCommand()
    command.add_arguments(parser)
    assert command.run(parser.parse_args([str(path)])) == 1  # the failure is back


@pytest.mark.slow
def test_the_shipped_consensus_passes_the_same_searches() -> None:
    # the properties are not simply always failing: the shipped robot passes them
    for prop in (_prop(ConsensusRobot), _prop(ConsensusRobot, **COMMITS)):
        h = hunt(prop, cases(), max_examples=25)
        assert h.examples_to_first_failure is None, h.message
