"""One-to-one role assignment by claims, relay and conflict resolution (spec 3.8).

Every robot claims its favourite role and tells everyone by relayed ``Claim`` messages
(per-source sequence numbers: the latest claim wins, duplicates and stale copies are
dropped). A robot that learns of a better claim on its own role, by ``(value, id)`` so that
exactly one of two claimants yields, moves to its best role not claimed in its view.

Default design (robust):

* **Gradients learned by messages**: a copy carries the sender's hop count from the
  source. A robot relays a new claim only to neighbours not known to be at most as far
  from the source as itself; after the first flood this is the reference's BFS relay.
* **State-based CHECK** after every merge, not only on the incoming claim.
* **Anti-entropy**: every ``gossip`` ticks a robot broadcasts the sequence numbers it holds;
  a neighbour that holds newer entries sends them back. Lost claims are repaired.
* **Finality**: robot 0, once its view is a full permutation that has not changed for a
  while, starts an echo wave carrying a digest of its view (roles and sequence numbers). A
  robot votes yes iff its own view is a permutation with that digest. All yes means every
  view was the same permutation and nobody held a newer claim, so it can never change: the
  root floods ``Final`` and robots act on their roles.

``RolesParams(reference=True)`` is the reference-faithful relay: gradient relay, no
retransmission, ``>=`` test on the incoming claim only, and a sticky local ``done`` flag.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

import numpy as np

from protocols import rules
from protocols.base import Protocol
from protocols.echo_wave import EchoWave
from protocols.reliable import ReliableLinks
from protocols.silence import SilenceWatch
from swarm_des.robot import RobotContext

__all__ = ["Claim", "ClaimBatch", "Final", "RolesParams", "RolesRobot", "SeqDigest"]


@dataclass(frozen=True)
class RolesParams:
    """Parameters of the role assignment (all robots share them).

    Attributes
    ----------
    reference : bool
        Reference-faithful relay (no retransmission, ``>=``, sticky done; fails under loss).
    relay : {"gradient", "flood"}
        Relay along learned gradients, or to every neighbour but the sender.
    gossip : int
        Anti-entropy period in ticks (0 = none).
    batch : float
        Claims to relay are collected for this long and sent as one batch per neighbour
        (0 = one message per claim, as the reference).
    quiet : float
        The root's view must be unchanged for this long before a finality wave.
    rto : float
        Retransmission time-out of the wave's reliable links.
    wave_backoff : float
        Wait this long after a failed wave.
    root : int
        The robot that starts finality waves.
    silence : float
        A neighbour silent this long (seconds; digests come every ``gossip`` ticks) is
        presumed crashed (:class:`protocols.silence.SilenceWatch`): no more relays to it,
        and a finality wave waiting for it fails and is retried without it. 0 = never.
    """

    reference: bool = False
    relay: str = "gradient"
    gossip: int = 4
    batch: float = 0.01
    quiet: float = 0.1
    rto: float = 0.06
    wave_backoff: float = 0.2
    root: int = 0
    silence: float = 3.0

    def __post_init__(self) -> None:
        if self.relay not in ("gradient", "flood"):
            raise ValueError(f"relay: must be 'gradient' or 'flood', got {self.relay!r}")


@dataclass(frozen=True, slots=True)
class Claim:
    """Robot ``source`` holds ``role`` with preference ``value`` (its ``seq``-th claim);
    ``hops`` is the sender's distance from the source."""

    source: int
    role: int
    value: float
    seq: int
    hops: int


@dataclass(frozen=True, slots=True)
class ClaimBatch:
    """Several entries at once (relayed claims, or an anti-entropy answer), in ascending
    source order, as columns: entry ``i`` is ``Claim(sources[i], roles[i], values[i],
    seqs[i], hops[i])``. Batches are short (about ten entries), so they are merged entry by
    entry in plain Python."""

    sources: tuple[int, ...]
    roles: tuple[int, ...]
    seqs: tuple[int, ...]
    hops: tuple[int, ...]
    values: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.sources)


@dataclass(frozen=True, slots=True)
class SeqDigest:
    """The sequence number the sender holds for every source (-1 = none), as the immutable
    bytes of an int64 array."""

    data: bytes

    def seqs(self) -> np.ndarray:
        """The sequence numbers as an array."""
        return np.frombuffer(self.data, dtype=np.int64)


@dataclass(frozen=True, slots=True)
class Final:
    """Finality wave ``k`` succeeded: every view is the same permutation for good."""

    k: int


class RolesRobot(Protocol):
    """One robot of the role assignment.

    Parameters
    ----------
    params : RolesParams
    preferences : array_like, optional
        ``pref[r]`` for every role (default: uniform draws from the robot's stream).

    Attributes
    ----------
    role : numpy.ndarray
        The robot's view: role of every robot (-1 unknown); ``role[id]`` is its own.
    seq : numpy.ndarray
        The sequence number of every robot's claim in the view (-1 unknown).
    final : bool
        Whether the robot knows the assignment is final.
    final_time : float
    yields : int

    Notes
    -----
    The view is kept twice: as Python lists, which the per-entry merges read and write
    (a batch holds a few entries, where numpy's per-call cost dominates), and as the numpy
    arrays ``role`` and ``seq`` that digests, anti-entropy and observers use whole.
    """

    def __init__(self, params: RolesParams, preferences: Any = None) -> None:
        self.params = params
        self.pref = None if preferences is None else np.asarray(preferences, dtype=float)
        self.neighbours: tuple[int, ...] = ()
        self.me = -1
        self.yields = 0
        self.final = False
        self.final_time = math.nan
        self.done = False  # the reference's sticky local flag
        self._changed_at = 0.0
        self._ticks = 0
        self._next_wave = 0.0
        self._heard_final: set[int] = set()
        self.silence = SilenceWatch(0.0 if params.reference else params.silence)
        self.links = ReliableLinks(params.rto)
        self.wave = EchoWave(self.links, self._vote, self._decide)

    # -- set-up -------------------------------------------------------------------------
    def on_start(self, ctx: RobotContext) -> None:
        n, me = ctx.config.robots, ctx.id
        self.me = me
        rc = ctx.config.comm_range
        self.neighbours = tuple(nb.id for nb in ctx.sense() if nb.dist <= rc)
        self.wave.neighbours = self.neighbours
        if self.pref is None:
            self.pref = ctx.rng.random(n)
        self.role = np.full(n, -1, dtype=np.int64)
        self.seq = np.full(n, -1, dtype=np.int64)
        self._role = [-1] * n
        self._value = [0.0] * n
        self._seq = [-1] * n
        self._count = [0] * n  # claimants of every role in the view
        self._ones = 0  # roles with exactly one claimant (n: the view is a permutation)
        self._dist = [n + 1] * n  # our hops from every source, learned from copies
        self._dist[me] = 0
        self._nb_dist = {k: [n + 1] * n for k in self.neighbours}
        self._pending = {k: set() for k in self.neighbours}  # relay queue per neighbour
        r0 = int(np.argmax(self.pref))
        self._set_entry(me, r0, float(self.pref[r0]), 0)
        ctx.set_state(f"r{r0}")
        self._announce(ctx)
        if self.params.reference:
            ctx.pause_ticks()  # the reference has no periodic behaviour at all

    def _set_entry(self, s: int, role: int, value: float, seq: int) -> None:
        count = self._count
        old = self._role[s]
        if old >= 0:
            c = count[old]
            count[old] = c - 1
            self._ones += (c == 2) - (c == 1)
        self._role[s], self._value[s], self._seq[s] = role, value, seq
        self.role[s], self.seq[s] = role, seq
        c = count[role]
        count[role] = c + 1
        self._ones += (c == 0) - (c == 1)

    def _announce(self, ctx: RobotContext) -> None:
        if self.params.batch <= 0 or self.params.reference:
            for k in self.neighbours:
                ctx.send(k, self._claim(self.me))
            return
        for k in self.neighbours:
            self._pending[k].add(self.me)
        self._arm_flush(ctx)

    def _arm_flush(self, ctx: RobotContext) -> None:
        if not ctx.has_timer("flush"):
            ctx.set_timer("flush", self.params.batch)

    def _claim(self, s: int) -> Claim:
        return Claim(s, self._role[s], self._value[s], self._seq[s], self._dist[s])

    def _batch(self, srcs: list[int]) -> ClaimBatch:
        if len(srcs) == 1:
            s = srcs[0]
            return ClaimBatch(
                (s,), (self._role[s],), (self._seq[s],), (self._dist[s],), (self._value[s],)
            )
        pick = itemgetter(*srcs)  # one C call per column
        return ClaimBatch(
            tuple(srcs), pick(self._role), pick(self._seq), pick(self._dist), pick(self._value)
        )

    def on_timer(self, ctx: RobotContext, name: str, data: Any) -> None:
        if name != "flush":
            return
        gradient = self.params.relay == "gradient"
        me, dist = self.me, self._dist
        for k in self.neighbours:
            queue = self._pending[k]
            if not queue:
                continue
            srcs = sorted(queue)
            queue.clear()
            if gradient:
                # what we learned while waiting may show k is no farther from a source than us
                nd = self._nb_dist[k]
                srcs = [s for s in srcs if s == me or nd[s] > dist[s]]
            if srcs:
                ctx.send(k, self._batch(srcs))

    def on_message(self, ctx: RobotContext, sender: int, msg: Any) -> None:
        if self.silence.heard(sender, ctx.now):
            self._set_neighbours(tuple(sorted((*self.neighbours, sender))))
            if self.wave.active:
                self.wave.ok = False  # it may have missed this wave: vote it down
            ctx.record("readmitted", neighbour=sender)
        if isinstance(msg, ClaimBatch):
            if self._merge(ctx, sender, msg) or self.params.reference:
                self._after_merge(ctx)  # the view is unchanged otherwise: nothing to check
        elif isinstance(msg, SeqDigest):
            self._on_digest(ctx, sender, msg)
        elif isinstance(msg, Claim):
            self._on_claim(ctx, sender, msg.source, msg.role, msg.value, msg.seq, msg.hops)
            self._after_merge(ctx)
        elif isinstance(msg, Final):
            self._heard_final.add(sender)
            if not self.final:
                self._finish(ctx)
        else:
            payload = self.links.receive(ctx, sender, msg)
            if payload is not None:
                self.wave.handle(ctx, sender, payload)

    def _on_claim(
        self, ctx: RobotContext, sender: int, s: int, r: int, v: float, q: int, hops: int
    ) -> None:
        nd = self._nb_dist.get(sender)
        if nd is not None and hops < nd[s]:
            nd[s] = hops
        if hops + 1 < self._dist[s]:
            self._dist[s] = hops + 1
        if s == self.me or q <= self._seq[s]:
            return  # our own claim coming back, a duplicate or a stale copy
        self._set_entry(s, r, v, q)
        self._changed_at = ctx.now
        self._relay(ctx, sender, s)
        if self.params.reference and r == self._role[self.me] and v >= self._value[self.me]:
            self._yield(ctx)  # the reference tests only the incoming claim, with >=

    def _relay(self, ctx: RobotContext, sender: int, s: int) -> None:
        """Relay one accepted claim at once (the reference's per-claim relay)."""
        mine = self._dist[s]
        gradient = self.params.relay == "gradient"
        msg = self._claim(s)
        for k in self.neighbours:
            if k == sender or (gradient and self._nb_dist[k][s] <= mine):
                continue  # k is not farther from the source than we are
            ctx.send(k, msg)

    def _merge(self, ctx: RobotContext, sender: int, msg: ClaimBatch) -> bool:
        """Accept the newer entries of a batch and queue their relay; True if any was new.

        :meth:`_set_entry` is inlined: this loop runs for every entry of every copy.
        """
        nd = self._nb_dist.get(sender)
        me, dist, seqs, roles, values = self.me, self._dist, self._seq, self._role, self._value
        role_a, seq_a, count, ones = self.role, self.seq, self._count, self._ones
        accepted = []
        if nd is not None:
            for s, h in zip(msg.sources, msg.hops, strict=True):
                if h < nd[s]:
                    nd[s] = h
        cols = (msg.sources, msg.roles, msg.seqs, msg.hops, msg.values)
        for s, r, q, h, v in zip(*cols, strict=True):
            if h + 1 < dist[s]:
                dist[s] = h + 1
            if q > seqs[s] and s != me:
                old = roles[s]
                if old >= 0:
                    c = count[old]
                    count[old] = c - 1
                    ones += (c == 2) - (c == 1)
                roles[s], values[s], seqs[s] = r, v, q
                role_a[s], seq_a[s] = r, q
                c = count[r]
                count[r] = c + 1
                ones += (c == 0) - (c == 1)
                accepted.append(s)
        self._ones = ones
        if not accepted:
            return False
        self._changed_at = ctx.now
        gradient = self.params.relay == "gradient"
        for k in self.neighbours:
            if k == sender:
                continue
            queue = self._pending[k]
            if gradient:
                nk = self._nb_dist[k]
                for s in accepted:
                    if nk[s] > dist[s]:
                        queue.add(s)
            else:
                queue.update(accepted)
        self._arm_flush(ctx)
        return True

    def _after_merge(self, ctx: RobotContext) -> None:
        if not self.params.reference:
            self._check(ctx)
        elif not self.done and self.complete:
            self.done = True
            self.final_time = ctx.now
            ctx.record("done", role=int(self._role[self.me]))

    def _check(self, ctx: RobotContext) -> None:
        """State-based conflict test: yield if a better claim holds our role in the view."""
        me = self.me
        own = self._role[me]
        if self._count[own] < 2:
            return
        mine, value = self._value[me], self._value
        for s in np.flatnonzero(self.role == own).tolist():
            if s != me and rules.claim_beats(value[s], s, mine, me):
                self._yield(ctx)
                return

    def _yield(self, ctx: RobotContext) -> None:
        me = self.me
        own = self._role[me]
        taken = np.array(self._count) > 0
        taken[own] = True  # our own role is not free to move to
        new = rules.best_free_role(self.pref, taken)
        if new < 0:
            return  # cannot happen with N roles for N robots; keep the claim
        self._set_entry(me, new, float(self.pref[new]), self._seq[me] + 1)
        self.yields += 1
        self._changed_at = ctx.now
        ctx.set_state(f"r{new}")
        self._announce(ctx)

    # -- anti-entropy -------------------------------------------------------------------
    def on_tick(self, ctx: RobotContext) -> None:
        self.links.retransmit(ctx)
        if self.final:
            self._spread_final(ctx)
            return
        for j in self.silence.silent(self.neighbours, ctx.now):
            self._drop(ctx, j)
        self._ticks += 1
        if self.params.gossip and self._ticks % self.params.gossip == 0:
            ctx.broadcast(SeqDigest(self.seq.tobytes()))
        self._maybe_start_wave(ctx)

    def _drop(self, ctx: RobotContext, j: int) -> None:
        """Presume neighbour j crashed: stop relaying to it and waiting for it."""
        self._set_neighbours(tuple(k for k in self.neighbours if k != j))
        self._pending[j].clear()
        self.wave.drop(ctx, j)
        self.links.forget(j)
        ctx.record("presumed_crashed", neighbour=j)

    def _set_neighbours(self, nbs: tuple[int, ...]) -> None:
        self.neighbours = nbs
        self.wave.neighbours = nbs

    def _on_digest(self, ctx: RobotContext, sender: int, msg: SeqDigest) -> None:
        if self.params.reference:
            return
        theirs = msg.seqs()
        newer = np.flatnonzero(self.seq > theirs)
        if len(newer):
            ctx.send(sender, self._batch(newer.tolist()))

    # -- finality -----------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        """Whether the view is a full permutation (non-sticky)."""
        return self._ones == len(self._count)

    def digest(self) -> int:
        """CRC of the view's roles and sequence numbers."""
        return zlib.crc32(self.role.tobytes() + self.seq.tobytes())

    def _maybe_start_wave(self, ctx: RobotContext) -> None:
        p = self.params
        if self.me != p.root or p.reference or self.wave.active or ctx.now < self._next_wave:
            return
        if self.complete and ctx.now - self._changed_at >= p.quiet:
            self.wave.start(ctx, self.wave.k + 1, self.digest())

    def _vote(self, ctx: RobotContext, k: int, digest: Any) -> bool:
        return self.complete and self.digest() == digest

    def _decide(self, ctx: RobotContext, k: int, digest: Any, ok: bool) -> None:
        ctx.record("wave", k=k, ok=ok)
        if ok:
            self._finish(ctx)
        else:
            self._next_wave = ctx.now + self.params.wave_backoff

    def _finish(self, ctx: RobotContext) -> None:
        self.final = True
        self.final_time = ctx.now
        ctx.record("final", role=self._role[self.me])
        ctx.set_state(f"final{self._role[self.me]}")
        ctx.broadcast(Final(self.wave.k))

    def _spread_final(self, ctx: RobotContext) -> None:
        if all(j in self._heard_final for j in self.neighbours):
            if self.links.idle:
                ctx.pause_ticks()
            return
        ctx.broadcast(Final(self.wave.k))
