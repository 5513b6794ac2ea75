"""Round-synchronised consensus ("Mode A"): the reference's lock-step rule, step for step.

Each robot computes round k+1 only when it holds round k from every neighbour (an
alpha-synchroniser over reliable links, so latency, loss and reordering change timing,
never values). Within round k, exact group sizes are computed by messages: every robot
floods the set of ids it knows in its same-decision component, one sub-round at a time;
when a sub-round adds nobody the set is the whole component (with a ``final`` flag so
neighbours need not wait further). Robots then exchange sizes and apply the snapshot rule
of :func:`protocols.rules.consensus_update` (the lock-step engine with
``delta_rule="snapshot"`` does the same arithmetic in the same order).

A robot whose component has N members knows that every robot agrees at round k; all
robots learn this at the same round, and commit: the step count and the decision equal
the lock-step engine's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols import rules
from protocols.base import Context, Protocol
from protocols.blocks.reliable import ReliableLinks
from swarm_des.config import SwarmConfig
from swarm_des.networks import Placement

__all__ = ["Dist", "GroupSize", "Members", "RoundsRobot", "run_rounds_sim"]


@dataclass(frozen=True, slots=True)
class Dist:
    """Round ``k`` distribution of the sender."""

    k: int
    p: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Members:
    """Sub-round ``s`` of round ``k``: the ids the sender knows in its component."""

    k: int
    s: int
    ids: tuple[int, ...]
    final: bool


@dataclass(frozen=True, slots=True)
class GroupSize:
    """The sender's exact component size at round ``k``."""

    k: int
    size: int


class RoundsRobot(Protocol):
    """One robot of the round-synchronised consensus.

    Parameters
    ----------
    decisions : int
    initial : array_like
        Initial distribution (the same rows as the lock-step engine's).
    tie_break : bool
        Deterministic group-weight tie-break (off: the reference's rule).
    rto : float
        Retransmission time-out of the links.
    stubborn : tuple of (int, int), optional
        ``(option, k)``: at the start of round k the robot sets ``p[option] = 1``,
        renormalises and skips its update from then on, as the lock-step engine's
        :class:`protocols.oracles.lockstep.Stubborn` robots do.
    """

    def __init__(
        self,
        decisions: int,
        initial: Any,
        tie_break: bool = False,
        rto: float = 0.06,
        stubborn: tuple[int, int] | None = None,
    ) -> None:
        self.d = decisions
        self.p = np.array(initial, dtype=float)
        self.stubborn = stubborn
        self.fixed = False  # a stubborn robot past its round: never updates again
        self.tie_break = tie_break
        self.links = ReliableLinks(rto)
        self.k = 0
        self.decision = rules.dominant(self.p)
        self.committed = -1
        self.commit_time = math.nan
        self.steps = -1
        self.neighbours: tuple[int, ...] = ()
        self._dist: dict[int, dict[int, tuple[float, ...]]] = {}
        self._members: dict[tuple[int, int], dict[int, tuple[int, ...]]] = {}
        self._final: dict[int, dict[int, frozenset[int]]] = {}
        self._sizes: dict[int, dict[int, int]] = {}
        self._phase = "dist"
        self._s = 0
        self._known: frozenset[int] = frozenset()
        self._same: tuple[int, ...] = ()
        self._size = 0

    def on_start(self, ctx: Context) -> None:
        rc = ctx.config.comm_range
        self.neighbours = tuple(n.id for n in ctx.sense() if n.dist <= rc)
        self._maybe_turn_stubborn()
        self._send_all(ctx, self.neighbours, Dist(0, tuple(self.p.tolist())))
        self._advance(ctx)

    def _send_all(self, ctx: Context, targets: tuple[int, ...], msg: Any) -> None:
        for j in targets:
            self.links.send(ctx, j, msg)

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        payload = self.links.receive(ctx, sender, msg)
        if isinstance(payload, Dist):
            self._dist.setdefault(payload.k, {})[sender] = payload.p
        elif isinstance(payload, Members):
            if payload.final:
                self._final.setdefault(payload.k, {})[sender] = frozenset(payload.ids)
            self._members.setdefault((payload.k, payload.s), {})[sender] = payload.ids
        elif isinstance(payload, GroupSize):
            self._sizes.setdefault(payload.k, {})[sender] = payload.size
        else:
            return
        self._advance(ctx)

    def on_tick(self, ctx: Context) -> None:
        self.links.retransmit(ctx)
        if self.committed >= 0 and self.links.idle:
            ctx.pause_ticks()

    # -- the round machine ----------------------------------------------------------------
    def _advance(self, ctx: Context) -> None:
        """Make every step the messages held so far allow."""
        while self.committed < 0:
            if self._phase == "dist" and not self._dist_step(ctx):
                return
            if self._phase == "members" and not self._members_step(ctx):
                return
            if self._phase == "sizes" and not self._sizes_step(ctx):
                return

    def _dist_step(self, ctx: Context) -> bool:
        got = self._dist.get(self.k, {})
        if len(got) < len(self.neighbours):
            return False
        dec = {j: int(np.argmax(got[j])) for j in self.neighbours}
        self._same = tuple(j for j in self.neighbours if dec[j] == self.decision)
        self._known = frozenset((ctx.id,))
        self._s = 0
        self._phase = "members"
        self._send_all(ctx, self._same, Members(self.k, 0, (ctx.id,), not self._same))
        return True

    def _members_step(self, ctx: Context) -> bool:
        if not self._same:
            return self._sized(ctx, 1)
        k, s = self.k, self._s
        final = self._final.get(k, {})
        got = self._members.get((k, s), {})
        if any(j not in got and j not in final for j in self._same):
            return False
        merged = set(self._known)
        for j in self._same:
            merged.update(final[j] if j in final else got[j])
        if merged == self._known:  # the ball stopped growing: it is the whole component
            ids = tuple(sorted(self._known))
            self._send_all(ctx, self._same, Members(k, s + 1, ids, True))
            return self._sized(ctx, len(ids))
        self._known = frozenset(merged)
        self._s = s + 1
        self._send_all(ctx, self._same, Members(k, s + 1, tuple(sorted(merged)), False))
        return True

    def _sized(self, ctx: Context, size: int) -> bool:
        self._size = size
        self._phase = "sizes"
        self._send_all(ctx, self.neighbours, GroupSize(self.k, size))
        return True

    def _sizes_step(self, ctx: Context) -> bool:
        k = self.k
        sizes = self._sizes.get(k, {})
        if len(sizes) < len(self.neighbours):
            return False
        if self._size == ctx.config.robots:  # everyone agrees at round k: stop, as lock-step
            self._commit(ctx)
            return False
        got = self._dist[k]
        rows = [np.asarray(got[j]) for j in self.neighbours]
        decs = [int(np.argmax(r)) for r in rows]
        agree = all(x == self.decision for x in decs)
        weights = [self._w(sizes[j], x) for j, x in zip(self.neighbours, decs, strict=True)]
        if not self.fixed:
            self.p = rules.consensus_update(
                self.p, rows, agree, self._w(self._size, self.decision), weights
            )[0]
        self._forget(k)
        self.k = k + 1
        self._maybe_turn_stubborn()
        self.decision = rules.dominant(self.p)
        self._phase = "dist"
        self._send_all(ctx, self.neighbours, Dist(self.k, tuple(self.p.tolist())))
        return True

    def _maybe_turn_stubborn(self) -> None:
        """At the start of its round, a stubborn robot fixes its distribution for good."""
        if self.stubborn is not None and not self.fixed and self.k == self.stubborn[1]:
            self.p = rules.force_option(self.p, self.stubborn[0])
            self.decision = rules.dominant(self.p)
            self.fixed = True

    def _w(self, size: int, decision: int) -> float:
        if self.tie_break:
            return rules.tie_break_weight(float(size), decision, self.d)
        return float(size)

    def _forget(self, k: int) -> None:
        self._dist.pop(k, None)
        self._sizes.pop(k, None)
        self._final.pop(k, None)
        for key in [key for key in self._members if key[0] == k]:
            del self._members[key]

    def _commit(self, ctx: Context) -> None:
        self.committed = self.decision
        self.steps = self.k
        self.commit_time = ctx.now
        ctx.record("commit", k=self.k, decision=self.decision)
        ctx.set_state(f"committed{self.decision}")


def run_rounds_sim(
    placement: Placement,
    decisions: int,
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    initial: np.ndarray | None = None,
    tie_break: bool = False,
    forced: dict[int, int] | None = None,
    stubborn: dict[int, tuple[int, int]] | None = None,
    until: float = 600.0,
) -> tuple[dict[str, Any], Any, Any]:
    """Run Mode A on a placed network.

    ``initial`` defaults to :func:`protocols.rules.initial_preferences` drawn from
    ``numpy.random.default_rng(seed)`` (with ``forced``: robot -> option), the rows the
    lock-step engine gets for the same seed. ``stubborn`` maps a robot to ``(option, k)``.
    """
    from swarm_des.simulation import Simulation

    cfg = config if config is not None else placement.swarm_config(awake=True)
    n = cfg.robots
    stub = stubborn or {}
    if initial is None:
        initial = rules.initial_preferences(np.random.default_rng(seed), n, decisions, forced)
    elif forced:
        raise ValueError("forced: with initial given, force its rows (initial_preferences)")
    sim = Simulation(
        cfg,
        lambda i: RoundsRobot(decisions, initial[i], tie_break, stubborn=stub.get(i)),
        seed=seed,
        positions=placement.positions,
    )
    start = time.perf_counter()
    result = sim.run(until=until)
    wall = time.perf_counter() - start
    robots = sim.protocols
    done = all(r.committed >= 0 for r in robots)
    decs = {r.committed for r in robots}
    steps = {r.steps for r in robots}
    commit_time = max(r.commit_time for r in robots) if done else math.nan
    summary = {
        "robots": n,
        "decisions": decisions,
        "seed": seed,
        "mode": "rounds",
        "agreement": bool(done and len(decs) == 1),
        "decision": int(next(iter(decs))) if done and len(decs) == 1 else None,
        "steps": int(next(iter(steps))) if done and len(steps) == 1 else None,
        "first_agreement_time": None,
        "commit_time": None if math.isnan(commit_time) else float(commit_time),
        "periods": None if math.isnan(commit_time) else float(commit_time / cfg.control_period),
        "messages_sent": result.metrics["messages_sent"],
        "sim_time": result.sim_time,
        "stop_reason": result.stop_reason,
        "wall_s": round(wall, 6),
    }
    return summary, sim, result
