"""The kit finds planted bugs: broken variants of consensus and roles, defined here only.

Each search is Hypothesis over connected placements, seeds and a message schedule
(:class:`~swarm_des.testing.HypothesisSchedule`), derandomised, at most 200 examples. It
must find the bug, and shrink it to at most 10 perturbed copies on at most 10 robots; the
shrunk schedule, saved to a file, must replay to the same failure.
"""

from __future__ import annotations

import argparse
from typing import Any

import pytest
from hypothesis import strategies as st

from protocols.consensus import ConsensusParams, ConsensusRobot
from protocols.roles import RolesParams, RolesRobot
from swarm_des.schedule import load_schedule, save_schedule
from swarm_des.schedule_cli import ReplayScheduleCommand
from swarm_des.testing import (
    HypothesisSchedule,
    check_termination,
    commits_from_trace,
    placements,
)
from tests.protocols.kit_props import Hunt, consensus_outcome, hunt, preference_rows, roles_outcome

UNTIL = 60.0
DECISIONS = 3


class LocalCommit(ConsensusRobot):
    """Planted bug 1: commits on local agreement (settled with its neighbours), no wave."""

    def _maybe_start_wave(self, ctx: Any) -> None:
        if self.committed < 0 and self.settled:
            self._commit(ctx, (0, self.me), int(self.decision))
            return
        super()._maybe_start_wave(ctx)


class DropConflictRelay(RolesRobot):
    """Planted bug 2: relays every new claim but one on its own role (the conflict)."""

    def _queue(self, ctx: Any, targets: tuple[int, ...], accepted: list[int]) -> None:
        own = self._view[self.me][2]
        super()._queue(ctx, targets, [s for s in accepted if self._view[s][2] != own])


class ValueOnlyTieBreak(RolesRobot):
    """Planted bug 3: a claim beats ours only by a larger value (not total: ties stay)."""

    def _check(self, ctx: Any, accepted: list[int]) -> None:
        _, _, own, mine = self._view[self.me]
        if self._count[own] < 2:
            return
        for s in accepted:
            _, _, r, v = self._view[s]
            if r == own and v > mine:
                self._yield(ctx)
                return


class CommitOnce(ConsensusRobot):
    """Planted bug 4: tells its commit once, never again (trusts the radio)."""

    def _spread_commit(self, ctx: Any) -> None:
        if self.links.idle:
            ctx.pause_ticks()


def commit_once_robot(robot_id: int, decisions: int = DECISIONS) -> CommitOnce:
    """Factory of bug 4's robots, named in its schedule file for ``replay-schedule``."""
    return CommitOnce(ConsensusParams(decisions=decisions))


def everyone_commits(sim: Any, result: Any) -> str | None:
    """The check named in bug 4's schedule file: termination by the end of the run."""
    live = [i for i, r in enumerate(sim.robots) if not r.crashed]
    return check_termination(commits_from_trace(result.trace), live, by=result.sim_time)


CASES = dict(pl=placements(max_size=12), seed=st.integers(0, 1000), data=st.data())


def _consensus(robot: type[ConsensusRobot], **schedule: Any) -> Any:
    def prop(pl: Any, seed: int, data: Any) -> Any:
        src = HypothesisSchedule(data, **schedule)
        params = ConsensusParams(decisions=DECISIONS)
        out = consensus_outcome(
            pl, seed=seed, params=params, schedule=src, robot=robot, until=UNTIL
        )
        return out, src, {"pl": pl, "seed": seed}

    return prop


def _roles(robot: type[RolesRobot], params: RolesParams, ties: bool, **schedule: Any) -> Any:
    def prop(pl: Any, seed: int, data: Any) -> Any:
        pref = data.draw(preference_rows(len(pl.positions))) if ties else None
        src = HypothesisSchedule(data, **schedule)
        out = roles_outcome(
            pl, seed=seed, params=params, preferences=pref, schedule=src, robot=robot, until=UNTIL
        )
        return out, src, {"pl": pl, "seed": seed, "pref": pref}

    return prop


# anti-entropy off: the relay alone must spread every claim, so no copy may be lost
NO_GOSSIP = RolesParams(gossip=0)
NO_LOSS = {"actions": ("delay", "duplicate")}

BUGS = {
    "local-commit": (_consensus(LocalCommit), "no commit before agreement"),
    "drop-conflict-relay": (
        _roles(DropConflictRelay, NO_GOSSIP, False, **NO_LOSS),
        "views of robots",
    ),
    "value-only-tie-break": (_roles(ValueOnlyTieBreak, RolesParams(), True), "held by robots"),
    "commit-once": (_consensus(CommitOnce, kinds=("Commit",), max_gap=20), "never committed"),
}


def _report(name: str, h: Hunt) -> None:
    # shown with -s / -rP: the figures of the closing note
    print(
        f"\n[{name}] first failure at example {h.examples_to_first_failure}; {h.examples} "
        f"examples in all; shrunk to {len(h.case['pl'].positions)} robots, seed "
        f"{h.case['seed']}\n{h.message}\n{h.schedule.format()}"
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BUGS))
def test_the_kit_finds_and_shrinks_a_planted_bug(name: str, tmp_path: Any) -> None:
    prop, expected = BUGS[name]
    h = hunt(prop, CASES, max_examples=200)
    assert h.examples_to_first_failure is not None, f"{name}: not found in 200 examples"
    assert h.examples_to_first_failure <= 200
    assert expected in h.message
    _report(name, h)
    schedule = h.schedule.schedule()
    assert len(schedule) <= 10 and len(h.case["pl"].positions) <= 10
    # the printed schedule, saved, replays to the same failure
    path = save_schedule(tmp_path / "schedule.json", schedule)
    again = load_schedule(path)
    assert again.format() == h.schedule.format()
    out = _replay(name, h, path)
    assert out.message == h.message


def _replay(name: str, h: Hunt, path: Any) -> Any:
    pl, seed = h.case["pl"], h.case["seed"]
    if name in ("local-commit", "commit-once"):
        robot = LocalCommit if name == "local-commit" else CommitOnce
        params = ConsensusParams(decisions=DECISIONS)
        return consensus_outcome(
            pl, seed=seed, params=params, schedule=path, robot=robot, until=UNTIL
        )
    robot, params = BUGS_ROLES[name]
    return roles_outcome(
        pl,
        seed=seed,
        params=params,
        preferences=h.case["pref"],
        schedule=path,
        robot=robot,
        until=UNTIL,
    )


BUGS_ROLES = {
    "drop-conflict-relay": (DropConflictRelay, NO_GOSSIP),
    "value-only-tie-break": (ValueOnlyTieBreak, RolesParams()),
}


@pytest.mark.slow
def test_the_shipped_protocols_pass_the_same_searches() -> None:
    # the properties are not simply always failing: the shipped robots pass them
    for prop in (
        _consensus(ConsensusRobot),
        _roles(RolesRobot, NO_GOSSIP, False, **NO_LOSS),
        _roles(RolesRobot, RolesParams(), True),
        _consensus(ConsensusRobot, kinds=("Commit",), max_gap=20),
    ):
        h = hunt(prop, CASES, max_examples=25)
        assert h.examples_to_first_failure is None, h.message


@pytest.mark.slow
def test_replay_schedule_command_reproduces_the_failure(tmp_path: Any, capsys: Any) -> None:
    prop, _ = BUGS["commit-once"]
    h = hunt(prop, CASES, max_examples=200)
    pl, seed = h.case["pl"], h.case["seed"]
    cfg = pl.swarm_config(dormant=(0.0, 0.0))
    run = {
        "config": _consensus_config_dict(pl),
        "seed": seed,
        "positions": pl.positions.tolist(),
        "until": UNTIL,
        "factory": f"{__name__}:commit_once_robot",
        "check": f"{__name__}:everyone_commits",
    }
    assert cfg.robots == len(pl.positions)
    path = save_schedule(tmp_path / "s.json", h.schedule.schedule(run))
    parser = argparse.ArgumentParser()
    command = ReplayScheduleCommand()
    command.add_arguments(parser)
    code = command.run(parser.parse_args([str(path)]))
    out = capsys.readouterr().out
    assert code == 1
    assert h.schedule.format() in out
    assert "failure: termination" in out and "never committed" in out


def _consensus_config_dict(pl: Any) -> dict[str, Any]:
    from protocols.consensus_run import consensus_config

    return consensus_config(pl).to_dict()
