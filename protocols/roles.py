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
from typing import Any

import numpy as np

from protocols import rules
from protocols.base import Protocol
from protocols.echo_wave import EchoWave
from protocols.reliable import ReliableLinks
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
    """

    reference: bool = False
    relay: str = "gradient"
    gossip: int = 4
    batch: float = 0.01
    quiet: float = 0.1
    rto: float = 0.06
    wave_backoff: float = 0.2
    root: int = 0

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


#: Row layout of a claim batch: source, role, seq, sender's hops from the source, value.
BATCH_DTYPE = np.dtype([("s", "<i8"), ("r", "<i8"), ("q", "<i8"), ("h", "<i8"), ("v", "<f8")])


@dataclass(frozen=True, slots=True)
class ClaimBatch:
    """Several entries at once (relayed claims, or an anti-entropy answer), packed as the
    immutable bytes of a :data:`BATCH_DTYPE` array so that merging is column-wise."""

    data: bytes

    def rows(self) -> np.ndarray:
        """The entries as a structured array."""
        return np.frombuffer(self.data, dtype=BATCH_DTYPE)

    def __len__(self) -> int:
        return len(self.data) // BATCH_DTYPE.itemsize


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
    final : bool
        Whether the robot knows the assignment is final.
    final_time : float
    yields : int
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
        self.value = np.zeros(n)
        self.seq = np.full(n, -1, dtype=np.int64)
        self.count = np.zeros(n, dtype=np.int64)
        self.dist = np.full(n, n + 1, dtype=np.int64)
        self.dist[me] = 0
        self._nb_dist = {k: np.full(n, n + 1, dtype=np.int64) for k in self.neighbours}
        self._pending = np.zeros((len(self.neighbours), n), dtype=bool)  # per-neighbour queue
        r0 = int(np.argmax(self.pref))
        self._set_entry(me, r0, float(self.pref[r0]), 0)
        ctx.set_state(f"r{r0}")
        self._announce(ctx)
        if self.params.reference:
            ctx.pause_ticks()  # the reference has no periodic behaviour at all

    def _set_entry(self, s: int, role: int, value: float, seq: int) -> None:
        old = self.role[s]
        if old >= 0:
            self.count[old] -= 1
        self.role[s], self.value[s], self.seq[s] = role, value, seq
        self.count[role] += 1

    def _announce(self, ctx: RobotContext) -> None:
        if self.params.batch <= 0 or self.params.reference:
            for k in self.neighbours:
                ctx.send(k, self._claim(self.me))
            return
        self._pending[:, self.me] = True
        self._arm_flush(ctx)

    def _arm_flush(self, ctx: RobotContext) -> None:
        if not ctx.has_timer("flush"):
            ctx.set_timer("flush", self.params.batch)

    def _claim(self, s: int) -> Claim:
        return Claim(
            s, int(self.role[s]), float(self.value[s]), int(self.seq[s]), int(self.dist[s])
        )

    def _batch(self, srcs: np.ndarray) -> ClaimBatch:
        rows = np.empty(len(srcs), dtype=BATCH_DTYPE)
        rows["s"], rows["r"], rows["q"] = srcs, self.role[srcs], self.seq[srcs]
        rows["h"], rows["v"] = self.dist[srcs], self.value[srcs]
        return ClaimBatch(rows.tobytes())

    def on_timer(self, ctx: RobotContext, name: str, data: Any) -> None:
        if name != "flush":
            return
        gradient = self.params.relay == "gradient"
        for a, k in enumerate(self.neighbours):
            srcs = np.flatnonzero(self._pending[a])
            if gradient and len(srcs):
                # what we learned while waiting may show k is no farther from a source than us
                keep = (srcs == self.me) | (self._nb_dist[k][srcs] > self.dist[srcs])
                srcs = srcs[keep]
            if len(srcs):
                ctx.send(k, self._batch(srcs))
        self._pending[:] = False

    def on_message(self, ctx: RobotContext, sender: int, msg: Any) -> None:
        if isinstance(msg, Claim):
            self._on_claim(ctx, sender, msg.source, msg.role, msg.value, msg.seq, msg.hops)
            self._after_merge(ctx)
        elif isinstance(msg, SeqDigest):
            self._on_digest(ctx, sender, msg)
        elif isinstance(msg, ClaimBatch):
            self._merge(ctx, sender, msg)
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
        if sender in self._nb_dist:
            nd = self._nb_dist[sender]
            nd[s] = min(nd[s], hops)
        self.dist[s] = min(self.dist[s], hops + 1)
        if s == self.me or q <= self.seq[s]:
            return  # our own claim coming back, a duplicate or a stale copy
        self._set_entry(s, r, v, q)
        self._changed_at = ctx.now
        self._relay(ctx, sender, s)
        if self.params.reference and r == self.role[self.me] and v >= self.value[self.me]:
            self._yield(ctx)  # the reference tests only the incoming claim, with >=

    def _relay(self, ctx: RobotContext, sender: int, s: int) -> None:
        """Relay one accepted claim at once (the reference's per-claim relay)."""
        mine = self.dist[s]
        gradient = self.params.relay == "gradient"
        msg = self._claim(s)
        for k in self.neighbours:
            if k == sender or (gradient and self._nb_dist[k][s] <= mine):
                continue  # k is not farther from the source than we are
            ctx.send(k, msg)

    def _merge(self, ctx: RobotContext, sender: int, msg: ClaimBatch) -> None:
        """Accept the newer entries of a batch, column-wise, and queue their relay."""
        rows = msg.rows()
        src, seq, hops = rows["s"], rows["q"], rows["h"]
        nd = self._nb_dist.get(sender)
        if nd is not None:
            nd[src] = np.minimum(nd[src], hops)
        self.dist[src] = np.minimum(self.dist[src], hops + 1)
        new = (src != self.me) & (seq > self.seq[src])
        if not new.any():
            return
        s = src[new]
        roles = rows["r"][new]
        count = self.count
        for o, r in zip(self.role[s].tolist(), roles.tolist(), strict=True):
            if o >= 0:
                count[o] -= 1  # few entries per batch: a loop beats bincount
            count[r] += 1
        self.role[s] = roles
        self.value[s] = rows["v"][new]
        self.seq[s] = seq[new]
        self._changed_at = ctx.now
        gradient = self.params.relay == "gradient"
        for a, k in enumerate(self.neighbours):
            if k == sender:
                continue
            self._pending[a, s[self._nb_dist[k][s] > self.dist[s]] if gradient else s] = True
        self._arm_flush(ctx)

    def _after_merge(self, ctx: RobotContext) -> None:
        if not self.params.reference:
            self._check(ctx)
        elif not self.done and (self.count == 1).all():
            self.done = True
            self.final_time = ctx.now
            ctx.record("done", role=int(self.role[self.me]))

    def _check(self, ctx: RobotContext) -> None:
        """State-based conflict test: yield if a better claim holds our role in the view."""
        me = self.me
        own = self.role[me]
        if self.count[own] < 2:
            return
        mine = (float(self.value[me]), me)
        for s in np.flatnonzero(self.role == own).tolist():
            if s != me and rules.claim_beats(float(self.value[s]), s, *mine):
                self._yield(ctx)
                return

    def _yield(self, ctx: RobotContext) -> None:
        me = self.me
        self.count[self.role[me]] -= 1  # our own role is not free to move to
        taken = self.count > 0
        taken[self.role[me]] = True
        new = rules.best_free_role(self.pref, taken)
        self.count[self.role[me]] += 1
        if new < 0:
            return  # cannot happen with N roles for N robots; keep the claim
        self._set_entry(me, new, float(self.pref[new]), int(self.seq[me]) + 1)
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
        self._ticks += 1
        if self.params.gossip and self._ticks % self.params.gossip == 0:
            ctx.broadcast(SeqDigest(self.seq.tobytes()))
        self._maybe_start_wave(ctx)

    def _on_digest(self, ctx: RobotContext, sender: int, msg: SeqDigest) -> None:
        if self.params.reference:
            return
        theirs = msg.seqs()
        newer = np.flatnonzero(self.seq > theirs)
        if len(newer):
            ctx.send(sender, self._batch(newer))

    # -- finality -----------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        """Whether the view is a full permutation (non-sticky)."""
        return bool((self.count == 1).all())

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
        ctx.record("final", role=int(self.role[self.me]))
        ctx.set_state(f"final{int(self.role[self.me])}")
        ctx.broadcast(Final(self.wave.k))

    def _spread_final(self, ctx: RobotContext) -> None:
        if all(j in self._heard_final for j in self.neighbours):
            if self.links.idle:
                ctx.pause_ticks()
            return
        ctx.broadcast(Final(self.wave.k))
