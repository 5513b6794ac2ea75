"""Decision making and one-to-one role assignment on a closed loop (the reference's demo_2.py).

Each robot knows its left and right loop neighbours and its loop order (right-steps from
the loop's first robot), as the loop-formation stage leaves them. It runs the free-running
consensus of :mod:`protocols.consensus.protocol` with three loop-specific changes:

* **roles**: N options (role r = target position r); the left neighbour's vector is
  rotated one place up and the right neighbour's one place down, and consistency means
  ``D_left + 1 = D_i = D_right - 1 (mod N)``; at consensus every robot shares the offset
  ``c = (D_i - order_i) mod N``, so roles ``c + order_i`` are a bijection by construction;
* **arc sizes by messages**: ``cl`` (consistent robots counted leftwards) and ``cr``
  (rightwards), each 1 + the neighbour's count, capped at N; arc size = ``cl + cr - 1``;
* host weight 1 and the equal-arc tie-break of :func:`protocols.rules.loop_tie_break`.

Termination is the same echo wave (on the ring) and commit flood; the wave asks every
robot to hold the same offset (roles) or decision.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from protocols import rules
from protocols.base import Context
from protocols.consensus.protocol import ConsensusParams, ConsensusRobot
from protocols.rules import loop_consistent

__all__ = ["ArcCounter", "ArcReport", "LoopRobot"]


@dataclass(frozen=True, slots=True)
class ArcReport:
    """A loop robot's group report: its argmax, epoch and arc counts."""

    decision: int
    epoch: int
    cl: int
    cr: int
    size: int


class ArcCounter:
    """Arc sizes on a loop from the two neighbours' counts (no leader needed)."""

    __slots__ = ("n", "left", "right", "roles", "report")

    def __init__(self, n: int, left: int, right: int, roles: bool) -> None:
        self.n, self.left, self.right, self.roles = n, left, right, roles
        self.report = ArcReport(-1, 0, 1, 1, 1)

    def learn(self, sender: int, rep: ArcReport) -> None:
        """Nothing to learn beyond the report itself."""

    def retire(self, who: int) -> None:
        """Nothing to retire: arc counts have no leaders."""

    def update(self, decision: int, epoch: int, reports: dict[int, ArcReport]) -> ArcReport:
        """Recompute the counts from the neighbours' latest reports."""
        n, lft, rgt = self.n, reports.get(self.left), reports.get(self.right)
        cl = cr = 1
        if lft is not None and loop_consistent(lft.decision, decision, n, self.roles):
            cl = min(n, lft.cl + 1)
        if rgt is not None and loop_consistent(decision, rgt.decision, n, self.roles):
            cr = min(n, rgt.cr + 1)
        new = ArcReport(decision, epoch, cl, cr, min(n, cl + cr - 1))
        if new != self.report:
            self.report = new  # an unchanged report stays the same object (cheap compares)
        return self.report


class LoopRobot(ConsensusRobot):
    """One robot of loop decision making (``roles=False``) or loop role assignment.

    Parameters
    ----------
    params : ConsensusParams
        ``decisions`` must be N for roles; ``host_weight`` is forced to ``"one"``.
    left, right : int
        Ids of the loop neighbours.
    order : int
        Loop order (right-steps from the loop's first robot).
    roles : bool
        Role assignment (shifted distributions) instead of decision making.
    initial : array_like, optional
        Initial distribution (default: drawn from the robot's stream).
    """

    def __init__(
        self,
        params: ConsensusParams,
        left: int,
        right: int,
        order: int,
        roles: bool,
        initial: Any = None,
    ) -> None:
        # arc counts are no leader tree (no subtree counts to push) and are capped at d,
        # not N, so quorum-gated waves do not apply: loop waves start on the fallback; the
        # graph's faster update schedule (on a neighbour's flip, pushed group reports) was
        # measured on graphs only, and a loop robot has just two neighbours anyway (its arc
        # counter has no leaders to beat)
        loop = replace(
            params, host_weight="one", push_majority=False, wave_quorum=1.0,
            update_on_flip=False, group_push=0.0, leader_beat=0,
        )  # fmt: skip
        super().__init__(loop, initial)
        self.left, self.right, self.order, self.roles = left, right, order, roles
        #: who starts the termination waves: the designated root, until it is presumed
        #: crashed; then its right neighbour (the one whose left it was) takes over
        self.root = loop.root

    @property
    def role(self) -> int:
        """The committed role (roles), or -1."""
        if self.committed < 0:
            return -1
        return (self.committed + self.order) % self.params.decisions

    def _find_neighbours(self, ctx: Context) -> tuple[int, ...]:
        return (self.left, self.right)

    def _may_lead_waves(self) -> bool:
        return self.me == self.root  # arc counters elect no leader

    def _drop(self, ctx: Context, j: int) -> None:
        super()._drop(ctx, j)
        if j == self.root and j == self.left:
            # Only the root's right neighbour takes over, so there is one root again; its
            # newer waves take over voters the old root's wave left frozen.
            self.root = self.me
            ctx.record("loop_root_takeover", dead=j)

    def _readmit(self, ctx: Context, j: int) -> None:
        super()._readmit(ctx, j)
        if j == self.left and self.root == self.me and j == self.params.root:
            self.root = j  # it was slow, not crashed: it leads again
            ctx.record("loop_root_returned", root=j)

    def _fallback_allowed(self) -> bool:
        return True  # arc counts stop at d: the fallback is how loop waves start

    def _new_estimator(self, ctx: Context) -> Any:
        return ArcCounter(self.params.decisions, self.left, self.right, self.roles)

    def _rows(self, nbs: tuple[int, ...]) -> list[np.ndarray]:
        # nbs: the live loop neighbours (one of them is gone once presumed crashed: the
        # loop is a chain from here)
        rows = []
        for j in nbs:
            row = np.asarray(self._nb_msg[j].p, dtype=float)
            if self.roles:
                row = rules.shift_left(row) if j == self.left else rules.shift_right(row)
            rows.append(row)
        return rows

    def _agrees(self, j: int) -> bool:
        n, other = self.params.decisions, self._nb_group[j].decision
        if j == self.left:
            return loop_consistent(other, self.decision, n, self.roles)
        return loop_consistent(self.decision, other, n, self.roles)

    def _key(self, j: int) -> int:
        n, dec = self.params.decisions, self._nb_group[j].decision
        if not self.roles:
            return dec
        order = self.order - 1 if j == self.left else self.order + 1
        return (dec - order) % n  # the neighbour's arc offset

    def _all_agree(self, nbs: tuple[int, ...]) -> bool:
        return all(self._agrees(j) for j in nbs)

    def _weights(self, nbs: tuple[int, ...]) -> list[float]:
        w = [float(self._nb_group[j].size) for j in nbs]
        if self.params.tie_break:
            return rules.loop_tie_break(w, [self._key(j) for j in nbs])
        return w

    def _break_stalemate(self, weights: list[float], nbs: tuple[int, ...]) -> list[float]:
        return weights  # (equal arcs are broken in _weights, by rules.loop_tie_break)

    def _wave_value(self) -> int:
        if self.roles:
            return (self.decision - self.order) % self.params.decisions
        return self.decision
