"""The kit finds planted role-assignment bugs (broken variants defined here, never shipped).

Same searches as the consensus ones (:func:`tests.protocols.kit_props.found_and_shrunk`).
"""

from __future__ import annotations

from typing import Any

import pytest

from protocols.roles.protocol import RolesParams, RolesRobot
from swarm_des.testing import HypothesisSchedule
from tests.protocols.kit_props import cases, found_and_shrunk, hunt, preference_rows, roles_outcome

UNTIL = 60.0
# anti-entropy off: the relay alone must spread every claim, so no copy may be lost
NO_GOSSIP = RolesParams(gossip=0)
NO_LOSS = {"actions": ("delay", "duplicate")}


class DropConflictRelay(RolesRobot):
    """Planted bug: relays every new claim but one on its own role (the conflict)."""

    def _queue(self, ctx: Any, targets: tuple[int, ...], accepted: list[int]) -> None:
        own = self._entry(self.me)[2]
        super()._queue(ctx, targets, [s for s in accepted if self._entry(s)[2] != own])


class ValueOnlyTieBreak(RolesRobot):
    """Planted bug: a claim beats ours only by a larger value (not total: ties stay)."""

    def _check(self, ctx: Any, accepted: list[int]) -> None:
        _, _, own, mine = self._entry(self.me)
        if self._count[own] < 2:
            return
        for s in accepted:
            _, _, r, v = self._entry(s)
            if r == own and v > mine:
                self._yield(ctx)
                return


def _run(robot: type[RolesRobot], params: RolesParams, h_or_case: dict[str, Any], schedule: Any):
    c = h_or_case
    return roles_outcome(
        c["pl"],
        seed=c["seed"],
        params=params,
        preferences=c["pref"],
        schedule=schedule,
        robot=robot,
        until=UNTIL,
    )


def _prop(robot: type[RolesRobot], params: RolesParams, ties: bool, **schedule: Any) -> Any:
    def prop(pl: Any, seed: int, data: Any) -> Any:
        pref = data.draw(preference_rows(len(pl.positions))) if ties else None
        src = HypothesisSchedule(data, **schedule)
        case = {"pl": pl, "seed": seed, "pref": pref}
        return _run(robot, params, case, src), src, case

    return prop


def _replay(robot: type[RolesRobot], params: RolesParams) -> Any:
    return lambda h, path: _run(robot, params, h.case, path)


@pytest.mark.slow
def test_a_relay_that_drops_a_conflict_claim_is_found(tmp_path: Any) -> None:
    found_and_shrunk(
        "drop-conflict-relay",
        _prop(DropConflictRelay, NO_GOSSIP, False, **NO_LOSS),
        "views of robots",
        _replay(DropConflictRelay, NO_GOSSIP),
        tmp_path,
    )


@pytest.mark.slow
def test_a_tie_break_that_is_not_total_is_found(tmp_path: Any) -> None:
    found_and_shrunk(
        "value-only-tie-break",
        _prop(ValueOnlyTieBreak, RolesParams(), True),
        "held by robots",
        _replay(ValueOnlyTieBreak, RolesParams()),
        tmp_path,
    )


@pytest.mark.slow
def test_the_shipped_roles_pass_the_same_searches() -> None:
    for prop in (
        _prop(RolesRobot, NO_GOSSIP, False, **NO_LOSS),
        _prop(RolesRobot, RolesParams(), True),
    ):
        h = hunt(prop, cases(), max_examples=25)
        assert h.examples_to_first_failure is None, h.message
