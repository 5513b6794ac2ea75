"""One-to-one role assignment by claims, relay and conflict resolution (asynchronous).

The reference's trigridnet_role_assignment.py made event-driven and loss-tolerant.

Every robot claims its favourite role and tells everyone by relayed ``Claim`` messages
(per-source sequence numbers: the latest claim wins, duplicates and stale copies are
dropped). A robot that learns of a better claim on its own role, by ``(value, id)`` so that
exactly one of two claimants yields, moves to its best role not claimed in its view.

Default design (robust):

* **Gradients learned by messages**: a copy carries the sender's hop count from the
  source. A robot relays a new claim only to neighbours not known to be at most as far
  from the source as itself; after the first flood this is the reference's BFS relay.
  Claims to relay are collected for ``batch`` seconds and flushed as one batch per
  neighbour; the gradient test is made at the flush, with all that was learned meanwhile.
* **Neighbour elimination**: digests also carry the sender's neighbours, so a robot knows
  which of its own neighbours hear a given neighbour. A flush of ``j`` reaches all of
  ``j``'s neighbours at once, so a claim accepted from ``j`` is not relayed to those, and a
  copy from ``j`` of a claim we hold already strikes it from their relay queues.
* **State-based CHECK** after every merge, not only on the incoming claim (the entries
  that just changed are the only ones that can beat us: see :meth:`RolesRobot._check`).
* **Anti-entropy**: every ``gossip`` control periods a robot broadcasts the sequence
  numbers it holds; a neighbour that has held newer entries for ``settle`` seconds sends
  them back (younger ones are most likely still on their way by relay). Lost claims are
  repaired.
* **Finality**: robot 0, once its view is a full permutation that has not changed for a
  while (longer the farther the farthest robot is), starts an echo wave carrying a digest
  of its view (roles and sequence numbers). A robot votes yes iff its own view is a
  permutation with that digest. All yes means every view was the same permutation and
  nobody held a newer claim, so it can never change: the root floods ``Final`` and robots
  act on their roles.
* **Crash release**: a robot that presumes a neighbour crashed (silent for ``silence``
  seconds, or never heard from by then: it crashed before it spoke) floods :class:`Down`,
  and digests repeat what is known to be down. A robot known to be down holds no role: its
  claim is released from the view (its entry is kept, for anti-entropy, but not counted),
  so a role it held, or shared with a better claim it never heard of, is free for a robot
  that yields. The view is complete when the live robots (those not known down) hold
  distinct roles: ``N - d`` of the ``N`` roles, ``d`` robots down, the rest stay free.
* **Root takeover**: every robot takes as root the first robot by id, from ``root`` on,
  not known to be down; the successor's waves are numbered ``n + j / (N + 1)`` for robot
  ``j``, above every wave it took part in and distinct from any other successor's, so
  two robots that briefly both believe they are root cannot both succeed on the same wave
  number (the newer wave takes the robots over and fails the older one).

A claim is made once, as an immutable :data:`Entry`: views and relayed copies share it.
The periodic work runs on timers rather than on the control tick: a robot gossips every
few periods, and only the root, a robot with unacknowledged wave frames, or one spreading
finality needs anything done every period.

``RolesParams(reference=True)`` is the reference-faithful relay: gradient relay, no
retransmission, ``>=`` test on the incoming claim only, and a sticky local ``done`` flag.
"""

from __future__ import annotations

import math
import zlib
from array import array
from collections import deque
from dataclasses import dataclass
from operator import getitem, itemgetter
from typing import Any

import numpy as np

from protocols import rules
from protocols.base import Context, Protocol
from protocols.blocks.announce import Announce
from protocols.blocks.echo_wave import EchoWave
from protocols.blocks.reliable import ReliableLinks
from protocols.blocks.silence import SilenceWatch
from protocols.roles.messages import Claim, ClaimBatch, ClaimLedger, Down, Entry, Final, SeqDigest
from swarm_des.validate import check_fields

__all__ = [
    "Claim",
    "ClaimBatch",
    "ClaimLedger",
    "Down",
    "Final",
    "RolesParams",
    "RolesRobot",
    "SeqDigest",
]

_Split = tuple[tuple[int, ...], tuple[int, ...]]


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
        Anti-entropy period in control periods (0 = no digests).
    batch : float
        Claims to relay are collected for this long and sent as one batch per neighbour
        (0 = one message per claim, as the reference).
    quiet : float
        The root's view must be unchanged for this long before a finality wave...
    quiet_hop : float
        ... and for this long per hop of the root's eccentricity (its largest hop count to
        a source, learned from the copies): a claim made far away reaches the root about
        that much later, and a wave that starts before every view settled fails, which
        costs a whole round trip and ``wave_backoff``.
    rto : float
        Retransmission time-out of the wave's reliable links.
    wave_backoff : float
        Wait this long after a failed wave.
    root : int
        The robot that starts finality waves (while it is not presumed crashed).
    silence : float
        A neighbour silent this long (seconds; digests come every ``gossip`` periods) is
        presumed crashed (:class:`protocols.blocks.silence.SilenceWatch`): no more relays to it,
        its claim is released, and a finality wave waiting for it fails and is retried
        without it. 0 = never; also never with ``gossip = 0`` (no heartbeat to miss).
    settle : float
        An anti-entropy answer offers only entries held at least this long (seconds):
        while a claim is younger, the neighbour that lacks it most likely has a relayed
        copy on its way (a flush waits ``batch``, and the digest and the copy each take
        up to a radio latency), so answering would only duplicate it.
    """

    reference: bool = False
    relay: str = "gradient"
    gossip: int = 4
    batch: float = 0.01
    quiet: float = 0.1
    quiet_hop: float = 0.01
    rto: float = 0.06
    wave_backoff: float = 0.2
    root: int = 0
    silence: float = 3.0
    settle: float = 0.05

    def __post_init__(self) -> None:
        check_fields(
            self,
            flags=("reference",),
            choices={"relay": ("gradient", "flood")},
            integers={"gossip": 0, "root": 0},
            positive=("rto",),
            non_negative=("batch", "quiet", "quiet_hop", "wave_backoff", "silence", "settle"),
        )


#: The view's entry of a source not heard of yet (only its sequence number and role count).
_UNKNOWN: Entry = (-1, -1, -1, 0.0)

#: Sequence numbers in views and digests (a robot's claims: 1 + its yields).
_SEQ = np.int32
#: ... held in 2 B while they are short: a robot's 32,768th claim widens its view (_widen_seq)
_NARROW_SEQ = "h"
#: "Not heard of" in the 1-byte hop table; real hop counts stay below it (see _widen_hops).
_NARROW_UNKNOWN = 255

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def _mask_type(bits: int) -> str | None:
    """The smallest unsigned array type holding ``bits`` bits (None: Python ints)."""
    for code in "BHIQ":
        if array(code).itemsize * 8 >= bits:
            return code
    return None


class RolesRobot(Protocol):
    """One robot of the role assignment.

    Parameters
    ----------
    params : RolesParams
    preferences : array_like, optional
        ``pref[r]`` for every role (default: uniform draws from the robot's stream).
    claims : ClaimLedger
        The run's ledger of claims, one shared by every robot of this role assignment
        (:func:`protocols.roles.run.run_roles_sim` and the mission's ``roles`` stage make
        it): the view keeps each source's sequence number and finds the claim there.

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
    The view is the sequence number of every source's claim (an ``int16`` array, ``int32``
    once a claim numbered past 32,767 arrives, that the per-entry merges read and write one
    by one, and digests and anti-entropy compare whole through ``seq``); the claim itself,
    an :data:`Entry` made once by its claimant, is found in the shared
    :class:`ClaimLedger` by source and sequence number. ``role`` is built from the view
    when asked for. Where every neighbour stands from every source is two bits a
    neighbour (``_nb_state``: closer, level or farther than us).

    Relay queues are per neighbour. An entry accepted from ``j`` is queued only for the
    neighbours that do not hear ``j``; a copy of an entry we already hold, relayed by ``j``,
    removes it from the queues of the neighbours that hear ``j`` (they have it, or have it
    on its way, from ``j``'s flush).
    """

    def __init__(
        self, params: RolesParams, preferences: Any = None, claims: ClaimLedger | None = None
    ) -> None:
        self.params = params
        self.claims = claims
        self._pref = None if preferences is None else np.asarray(preferences, dtype=float)
        self._pref_stream: tuple[type, dict[str, Any], int] | None = None
        self.neighbours: tuple[int, ...] = ()
        self.me = -1
        self.yields = 0
        self.final = False
        self.final_time = math.nan
        self.done = False  # the reference's sticky local flag
        self._changed_at = 0.0
        self._next_wave = 0.0
        self._flush_armed = False  # whether the "flush" timer is pending
        self.root = params.root  # who we believe starts the finality waves
        self._down: set[int] = set()  # robots presumed crashed: no role, not counted
        self.news = Announce()  # the final assignment, told to every neighbour
        self._period = 0.0  # the control period, and the digests' (set at start)
        self._gossip_every = 0.0
        self._ledger: list[list[Entry]] = []  # claims.by_source: [source][seq]
        self._seq = array(_NARROW_SEQ)  # the view: every source's claim's sequence number
        self._their_nbs: dict[int, tuple[int, ...]] = {}  # from digests
        # per sender: (our neighbours that do not hear it, those that do), for its relay
        # batches and for its anti-entropy answers
        self._splits: tuple[dict[int, _Split], dict[int, _Split]] = ({}, {})
        # the digests are the heartbeat: without them a quiet live neighbour looks crashed
        watch = 0.0 if params.reference or not params.gossip else params.silence
        self.silence = SilenceWatch(watch)
        self.links = ReliableLinks(params.rto)
        self.wave = EchoWave(self.links, self._vote, self._decide)

    # -- set-up -------------------------------------------------------------------------
    def on_start(self, ctx: Context) -> None:
        n, me = ctx.config.robots, ctx.id
        self.me = me
        rc = ctx.config.comm_range
        self.neighbours = tuple(nb.id for nb in ctx.sense() if nb.dist <= rc)
        self.wave.neighbours = self.neighbours
        if self._pref is None:
            # our preferences are our own stream's first n draws: we remember where the
            # stream stood and draw them again when a yield needs them, rather than keep
            # n floats (8 B per view entry, 0.8 GB for 10,000 robots)
            bits = ctx.rng.bit_generator
            self._pref_stream = (type(bits), bits.state, n)
            pref = ctx.rng.random(n)  # the same draws, and the stream moves on as before
        else:
            pref = self._pref
        if self.claims is None:
            raise ValueError(
                f"robot {me}: RolesRobot needs its run's claim ledger, one ClaimLedger shared "
                "by every robot of the role assignment (claims=...; run_roles_sim makes it)"
            )
        self.claims.reserve(n)
        self._ledger = self.claims.by_source
        # A run holds N * N entries of every per-source table, so each costs as few bytes
        # as it can (issue 14: 10,000 robots hold 10^8): the view is a sequence number a
        # source (the claim is in the shared ledger), counts 2 B, sequence numbers and hop
        # counts 2 B and 1 B while they are short. Arrays rather than lists: no object per
        # slot, and the cyclic garbage collector does not scan them.
        self._seq = array(_NARROW_SEQ, [-1]) * n
        small = "H" if n + 1 <= 0xFFFF else "l"
        self._count = array(small, [0]) * n  # claimants of every role in the view
        self._ones = 0  # roles with exactly one claimant (n: the view is a permutation)
        # hops: 1 B with "unknown" = min(n + 1, 255); a hop count of 254 or more (a network
        # that deep, N > 254) widens every table of this robot to ``small`` (_widen_hops)
        self._unknown = min(n + 1, _NARROW_UNKNOWN)
        self._narrow = n + 1 > _NARROW_UNKNOWN  # whether a deep network must widen them
        self._hop_type = small
        self._dist = array("B", [self._unknown]) * n  # our hops from every source (copies)
        self._dist[me] = 0
        # Where each neighbour stands from every source, relative to us, as the copies it
        # sent tell: one hop closer, level, or farther (or not heard of). Relaying needs no
        # more than that, and the lowest hop count a neighbour announced is never below
        # ours minus one, so the three cases are all there are: two bits a neighbour and
        # source ("near": closer or level, bit i; "closer": bit m + i), m + m bits a source
        # (2 B for up to 8 neighbours) rather than a 1-byte hop table per neighbour.
        m = len(self.neighbours)
        self._nb_m = m
        self._nb_bits = {
            k: (1 << i, (1 << i) | (1 << (m + i))) for i, k in enumerate(self.neighbours)
        }
        code = _mask_type(2 * m)
        self._nb_state: Any = [0] * n if code is None else array(code, [0]) * n
        self._pending = {k: set() for k in self.neighbours}  # relay queue per neighbour
        # the sources accepted in the last ``settle`` seconds, as (time, sources) in time
        # order (the merge's own lists; older ones are dropped at each merge and digest):
        # an answer offers the newer entries not found here. A time per source would cost
        # 8 B per view entry; this holds only the young ones.
        self._recent: deque[tuple[float, list[int]]] = deque()
        r0 = int(np.argmax(pref))
        claim = (me, 0, r0, float(pref[r0]))
        self.claims.publish(claim)
        self._set_entry(claim, ctx.now)
        ctx.set_state(f"r{r0}")
        self._announce(ctx)
        # The periodic work runs on timers, at the pace each part needs: a digest every
        # ``gossip`` periods, the root's checks and the wave's retransmissions every period
        # while they have something to do. The reference has no periodic behaviour at all.
        ctx.pause_ticks()
        if not self.params.reference:
            self._gossip(ctx)  # tells the neighbours whom our relays reach, from the start
            # every robot starts at once: a neighbour not heard from within ``silence``
            # crashed before it ever spoke, and its claim will never come
            self.silence.expect(self.neighbours, ctx.now)
            self._period = ctx.config.control_period
            self._gossip_every = max(self.params.gossip, 1) * self._period
            # a phase of its own for every robot (the golden ratio spreads ids evenly)
            ctx.set_timer("gossip", self._gossip_every * (1.0 - me * _GOLDEN % 1.0))
            self._arm_pulse(ctx)

    @property
    def seq(self) -> np.ndarray:
        """The sequence number of every robot's claim in the view (-1 unknown), as an
        array sharing the view's memory (``int16``; ``int32`` once widened)."""
        return np.frombuffer(self._seq, dtype=np.dtype(self._seq.typecode))

    def _widen_seq(self) -> None:
        """Hold sequence numbers in 4 B from now on (a claim numbered 32,768 or more)."""
        self._seq = array("i", self._seq)

    def _entry(self, s: int) -> Entry:
        """The view's claim of source ``s`` (``_UNKNOWN`` before any was heard of)."""
        q = self._seq[s]
        return self._ledger[s][q] if q >= 0 else _UNKNOWN

    @property
    def pref(self) -> np.ndarray | None:
        """``pref[r]`` for every role (None before the start when drawn from the stream)."""
        if self._pref is not None or self._pref_stream is None:
            return self._pref
        kind, state, n = self._pref_stream
        stream = np.random.Generator(kind())
        stream.bit_generator.state = state
        return stream.random(n)

    @property
    def role(self) -> np.ndarray:
        """The role of every robot in the view (-1 unknown or released), as a new array
        (for observers: the protocol itself reads the view)."""
        role = np.array([self._entry(s)[2] for s in range(len(self._seq))], dtype=np.int64)
        if self._down:
            role[list(self._down)] = -1  # released: a robot down holds no role
        return role

    def role_of(self, s: int) -> int:
        """The role of robot ``s`` in the view (-1 unknown or released), without building
        the whole view as :attr:`role` does."""
        return -1 if s in self._down else self._entry(s)[2]

    def _widen_hops(self) -> None:
        """Widen the 1-byte hop table before a hop count of 254 or more is stored: the
        values stay the same, "unknown" becomes ``N + 1`` (the network is that deep)."""
        old, new = self._unknown, len(self._count) + 1
        self._dist = array(self._hop_type, [new if h == old else h for h in self._dist])
        self._unknown, self._narrow = new, False

    @property
    def down(self) -> frozenset[int]:
        """The robots this robot knows to be presumed crashed (their claims released)."""
        return frozenset(self._down)

    def _set_entry(self, entry: Entry, now: float) -> None:
        """Put ``entry`` in the view (the slow path of :meth:`_merge`, which inlines it);
        it is in the ledger already (our own claims are published first)."""
        s, q, r = entry[0], entry[1], entry[2]
        counted = s not in self._down  # a released claim is kept but not counted
        if counted:
            self._uncount(self._entry(s)[2])
        try:
            self._seq[s] = q
        except OverflowError:
            self._widen_seq()
            self._seq[s] = q
        self._recent.append((now, [s]))
        if counted:
            c = self._count[r]
            self._count[r] = c + 1
            self._ones += (c == 0) - (c == 1)

    def _uncount(self, r: int) -> None:
        """Take one claimant off role ``r`` (nothing for -1, no claim)."""
        if r >= 0:
            c = self._count[r]
            self._count[r] = c - 1
            self._ones += (c == 2) - (c == 1)

    def _announce(self, ctx: Context) -> None:
        if self.params.batch <= 0 or self.params.reference:
            for k in self.neighbours:
                ctx.send(k, self._claim(self.me))
            return
        for k in self.neighbours:
            self._pending[k].add(self.me)
        self._arm_flush(ctx)

    def _arm_flush(self, ctx: Context) -> None:
        # our own flag rather than ctx.has_timer: a merge asks this for every batch, and
        # only a crash (after which nothing runs) cancels the timer behind our back
        if not self._flush_armed:
            self._flush_armed = True
            ctx.set_timer("flush", self.params.batch)

    def _claim(self, s: int) -> Claim:
        _, q, r, v = self._entry(s)
        return Claim(s, r, v, q, self._dist[s])

    def _batch(self, srcs: list[int], answer: bool = False) -> ClaimBatch:
        ledger, seq = self._ledger, self._seq
        if len(srcs) == 1:
            s = srcs[0]
            return ClaimBatch((ledger[s][seq[s]],), (self._dist[s],), answer)
        pick = itemgetter(*srcs)  # one C call per column, and map(getitem) for the claims
        return ClaimBatch(tuple(map(getitem, pick(ledger), pick(seq))), pick(self._dist), answer)

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        if name == "flush":
            self._flush_armed = False
            self._flush(ctx)
        elif name == "gossip":
            self._on_gossip(ctx)
        elif name == "pulse":
            self._on_pulse(ctx)

    def _flush(self, ctx: Context) -> None:
        """Send every neighbour the batch collected for it."""
        gradient = self.params.relay == "gradient"
        for k in self.neighbours:
            queue = self._pending[k]
            if not queue:
                continue
            if gradient:
                # what we learned while waiting may show k is no farther from a source than
                # us (never for our own claim: k's hops from us are at least 1)
                near, states = self._nb_bits[k][0], self._nb_state
                srcs = sorted([s for s in queue if not states[s] & near])
            else:
                srcs = sorted(queue)
            queue.clear()
            if srcs:
                ctx.send(k, self._batch(srcs))

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        now = ctx.now
        watch = self.silence
        watch.last[sender] = now  # SilenceWatch.heard, inlined for the common case
        if watch.dropped and watch.heard(sender, now):
            self._set_neighbours(tuple(sorted((*self.neighbours, sender))))
            if self.wave.active:
                self.wave.ok = False  # it may have missed this wave: vote it down
            ctx.record("readmitted", neighbour=sender)
        if isinstance(msg, ClaimBatch):
            accepted = self._merge(ctx, now, sender, msg)
            if accepted or self.params.reference:
                self._after_merge(ctx, accepted)  # the view is unchanged otherwise
        elif isinstance(msg, SeqDigest):
            self._on_digest(ctx, sender, msg)
        elif isinstance(msg, Claim):
            new = self._on_claim(ctx, sender, msg.source, msg.role, msg.value, msg.seq, msg.hops)
            self._after_merge(ctx, [msg.source] if new else [])
        elif isinstance(msg, Final):
            self.news.heard_from(sender)
            if not self.final:
                self._finish(ctx)
        elif isinstance(msg, Down):
            self._learn_down(ctx, msg.robots)
        else:
            payload = self.links.receive(ctx, sender, msg)
            if payload is not None:
                self.wave.handle(ctx, sender, payload)
                self._arm_pulse(ctx)

    def _on_claim(
        self, ctx: Context, sender: int, s: int, r: int, v: float, q: int, hops: int
    ) -> bool:
        """Merge one claim and relay it at once if it is new; True if it was."""
        if self._narrow and hops >= _NARROW_UNKNOWN - 1:
            self._widen_hops()
        self._hear_hops(sender, s, hops)
        if s == self.me or q <= self._seq[s]:
            return False  # our own claim coming back, a duplicate or a stale copy
        self._set_entry((s, q, r, v), ctx.now)
        self._changed_at = ctx.now
        self._relay(ctx, sender, s)
        _, _, own, mine = self._entry(self.me)
        if self.params.reference and r == own and v >= mine:
            self._yield(ctx)  # the reference tests only the incoming claim, with >=
        return True

    def _hear_hops(self, sender: int, s: int, h: int) -> None:
        """Learn from a copy of ``s``'s claim that ``sender`` is ``h`` hops from ``s``
        (:meth:`_merge` inlines it)."""
        near, both = self._nb_bits.get(sender, (0, 0))  # not a neighbour: only our hops
        dist, states = self._dist, self._nb_state
        d = dist[s]
        if h == d:
            states[s] |= near  # level with us (unless it was closer: then nothing changes)
        elif h == d - 1:
            states[s] |= both  # one hop closer
        elif h < d - 1:
            # we are nearer to s than we knew: our hops fall to h + 1, and the states are
            # relative to them (those one hop closer before are level now, the rest farther)
            states[s] = (states[s] >> self._nb_m | both) if h == d - 2 else both
            dist[s] = h + 1

    def _relay(self, ctx: Context, sender: int, s: int) -> None:
        """Relay one accepted claim at once (the reference's per-claim relay)."""
        gradient = self.params.relay == "gradient"
        msg = self._claim(s)
        state = self._nb_state[s]
        for k in self.neighbours:
            if k == sender or (gradient and state & self._nb_bits[k][0]):
                continue  # k is not farther from the source than we are
            ctx.send(k, msg)

    def _merge(self, ctx: Context, now: float, sender: int, msg: ClaimBatch) -> list[int]:
        """Accept the newer entries of a batch and queue their relay; return their sources.

        :meth:`_set_entry` is inlined: this loop runs for every entry of every copy.
        """
        if self._narrow and max(msg.hops) >= _NARROW_UNKNOWN - 1:
            self._widen_hops()  # before h + 1 would reach the 1-byte "unknown"
        # the sender's bits (0: not a neighbour of ours at the start, rare: hops only)
        near, both = self._nb_bits.get(sender, (0, 0))
        me, dist, ledger, seq = self.me, self._dist, self._ledger, self._seq
        states, m = self._nb_state, self._nb_m
        count, ones = self._count, self._ones
        down = self._down
        accepted: list[int] = []
        known: list[int] = []  # entries we hold already, in the same version
        for entry, h in zip(msg.entries, msg.hops, strict=True):
            s, q, r, _ = entry
            d = dist[s]
            if h <= d:  # (_hear_hops inlined; a copy from farther changes nothing)
                if h == d:
                    w = states[s]
                    if not w & near:
                        states[s] = w | near
                elif h == d - 1:
                    w = states[s]
                    if w & both != both:
                        states[s] = w | both
                else:
                    states[s] = (states[s] >> m | both) if h == d - 2 else both
                    dist[s] = h + 1
            own = seq[s]
            if q == own:
                known.append(s)
            elif q > own and s != me:
                try:
                    seq[s] = q  # the claim is the ledger's ledger[s][q], this very entry
                except OverflowError:  # (a try costs nothing until it raises)
                    self._widen_seq()
                    seq = self._seq
                    seq[s] = q
                accepted.append(s)
                if down and s in down:
                    continue  # released: kept for anti-entropy, not counted
                if own >= 0:
                    r_old = ledger[s][own][2]
                    c = count[r_old]
                    count[r_old] = c - 1
                    ones += (c == 2) - (c == 1)
                c = count[r]
                count[r] = c + 1
                ones += (c == 0) - (c == 1)
        self._ones = ones
        split = self._splits[msg.answer].get(sender)
        targets, hearers = split if split is not None else self._split(sender, msg.answer)
        if known:
            pending = self._pending
            for k in hearers:
                queue = pending[k]
                if queue:
                    queue.difference_update(known)
        if accepted:
            self._changed_at = now
            recent = self._recent
            recent.append((now, accepted))  # never changed after: kept as it is
            # dropped as soon as they are ``settle`` old, not only at the next digest (which
            # drops the same ones): the first flood accepts about N entries per robot
            # between two digests, N * N lists' worth for the run (issue 14)
            settled = now - self.params.settle
            while recent and recent[0][0] <= settled:
                recent.popleft()
            self._queue(ctx, targets, accepted)
        return accepted

    def _queue(self, ctx: Context, targets: tuple[int, ...], accepted: list[int]) -> None:
        """Queue newly accepted entries for relay to ``targets``.

        The gradient test is left to the flush: it knows at least as much by then.
        """
        if not targets:
            return
        pending = self._pending
        for k in targets:
            pending[k].update(accepted)
        self._arm_flush(ctx)

    def _split(self, sender: int, answer: bool) -> _Split:
        """Our neighbours that do not hear ``sender``'s copy, and those that do.

        A relay batch reached all of ``sender``'s neighbours (its digests tell us who they
        are); an anti-entropy answer reached us only. The plain flood relays to every
        neighbour but the sender and drops nothing. Cached in ``_splits`` (the merge looks
        there first) until a neighbourhood changes.
        """
        if self.params.relay != "gradient":
            heard: tuple[int, ...] = ()
        elif answer:
            heard = (sender,)
        else:
            heard = (sender, *self._their_nbs.get(sender, ()))
        targets = tuple(k for k in self.neighbours if k != sender and k not in heard)
        hearers = tuple(k for k in self.neighbours if k in heard)
        split = self._splits[answer][sender] = (targets, hearers)
        return split

    def _after_merge(self, ctx: Context, accepted: list[int]) -> None:
        if not self.params.reference:
            self._check(ctx, accepted)
        elif not self.done and self.complete:
            self.done = True
            self.final_time = ctx.now
            ctx.record("done", role=self._entry(self.me)[2])

    def _check(self, ctx: Context, accepted: list[int]) -> None:
        """State-based conflict test: yield if a better claim holds our role in the view.

        Only the entries just ``accepted`` need a look: after every test no claim in the
        view beats ours (or we would have yielded), and a yield moves us to a role that
        nobody claims in our view, so a better claim on our role can only be a new entry.
        """
        me, ledger, seq = self.me, self._ledger, self._seq
        _, _, own, mine = ledger[me][seq[me]]
        if self._count[own] < 2 or me in self._down:
            return
        down = self._down
        for s in accepted:
            _, _, r, v = ledger[s][seq[s]]
            if r == own and rules.claim_beats(v, s, mine, me) and s not in down:
                self._yield(ctx)
                return

    def _yield(self, ctx: Context) -> None:
        me = self.me
        _, q, own, _ = self._entry(me)
        taken = np.array(self._count) > 0
        taken[own] = True  # our own role is not free to move to
        pref = self.pref
        new = rules.best_free_role(pref, taken)
        if new < 0:
            return  # cannot happen with N roles for N robots; keep the claim
        claim = (me, q + 1, new, float(pref[new]))
        self.claims.publish(claim)
        self._set_entry(claim, ctx.now)
        self.yields += 1
        self._changed_at = ctx.now
        ctx.set_state(f"r{new}")
        self._announce(ctx)

    # -- periodic work ------------------------------------------------------------------
    def _on_gossip(self, ctx: Context) -> None:
        """Every ``gossip`` periods until final: look for silent neighbours, send a digest."""
        if self.final:
            return  # nothing can change any more
        for j in self.silence.silent(self.neighbours, ctx.now):
            self._drop(ctx, j)
        if self.params.gossip:
            self._gossip(ctx)
        ctx.set_timer("gossip", self._gossip_every)

    def _on_pulse(self, ctx: Context) -> None:
        """Every period while needed: retransmit, spread finality, or (root) start a wave."""
        self.links.retransmit(ctx)
        if self.final:
            self.news.repeat(ctx, self.neighbours, Final(self.wave.k))
        else:
            self._maybe_start_wave(ctx)
        self._arm_pulse(ctx)

    def _arm_pulse(self, ctx: Context) -> None:
        """Keep the per-period pulse going while there is something to do each period."""
        if self.params.reference:
            return
        busy = not self.links.idle
        if self.final:
            busy = busy or not self.news.known_around(self.neighbours)
        else:
            busy = busy or self.me == self.root
        if busy and not ctx.has_timer("pulse"):
            ctx.set_timer("pulse", self._period)

    # -- anti-entropy -------------------------------------------------------------------
    def _gossip(self, ctx: Context) -> None:
        down = tuple(sorted(self._down)) if self._down else ()
        ctx.broadcast(SeqDigest(self._digest_bytes(), self.neighbours, down))

    def _digest_bytes(self) -> bytes:
        # made afresh (a few microseconds for 10,000 robots) rather than kept: a copy per
        # robot would cost 4 B per view entry
        seq = self._seq
        if seq.typecode == "i":
            return seq.tobytes()
        return np.frombuffer(seq, dtype=np.int16).astype(_SEQ).tobytes()  # int32 on the air

    def _drop(self, ctx: Context, j: int) -> None:
        """Presume neighbour j crashed: stop relaying to it and waiting for it."""
        self._set_neighbours(tuple(k for k in self.neighbours if k != j))
        self._pending[j].clear()
        self.wave.drop(ctx, j)
        self.links.forget(j)
        ctx.record("presumed_crashed", neighbour=j)
        self._learn_down(ctx, (j,))  # its claim is released everywhere, its role free
        self._arm_pulse(ctx)

    def _set_neighbours(self, nbs: tuple[int, ...]) -> None:
        self.neighbours = nbs
        self.wave.neighbours = nbs
        self._clear_splits()

    def _clear_splits(self) -> None:
        for cache in self._splits:
            cache.clear()

    def _on_digest(self, ctx: Context, sender: int, msg: SeqDigest) -> None:
        if self.params.reference:
            return
        if msg.down:
            self._learn_down(ctx, msg.down)
        if self._their_nbs.get(sender) != msg.neighbours:
            self._their_nbs[sender] = msg.neighbours
            self._clear_splits()
        settled = ctx.now - self.params.settle
        recent = self._recent
        while recent and recent[0][0] <= settled:
            recent.popleft()  # accepted ``settle`` ago or more: never holds an answer back
        if msg.data == self._digest_bytes():
            return  # the same view (the common case once the assignment has settled)
        newer = np.flatnonzero(self.seq > msg.seqs()).tolist()
        if newer and recent:
            # an entry accepted again lately is young even if it was first held long ago
            young = set().union(*[srcs for _, srcs in recent])
            newer = [s for s in newer if s not in young]
        if newer:
            ctx.send(sender, self._batch(newer, answer=True))

    # -- root takeover ------------------------------------------------------------------
    def _learn_down(self, ctx: Context, robots: tuple[int, ...]) -> None:
        """Note robots presumed crashed: release their claims, pass the news on, and move
        the root on if it was one of them."""
        new = [j for j in robots if j not in self._down]
        if not new or self.params.reference:
            return
        for j in new:
            self._uncount(self._entry(j)[2])  # before it joins _down: it was counted
            self._down.add(j)
        self._changed_at = ctx.now  # the view changed: the root waits for quiet again
        if self.me in new:
            # presumed crashed by a neighbour that heard nothing from us for ``silence``
            # seconds: the others have released our claim, so we hold no role either
            # (our views stay the same and finality can still be reached)
            ctx.record("excluded")
        n = len(self._count)
        root = self.root
        for _ in range(n):  # at most once round the ids (all down: keep the last root)
            if root not in self._down:
                break
            root = (root + 1) % n  # (a neighbour we dropped is in _down already)
        down = tuple(sorted(self._down))
        ctx.broadcast(Down(down))  # once per robot per news: a flood; digests repair
        if root != self.root:
            self.root = root
            ctx.record("root", root=root, down=down)
            if root == self.me:
                self._next_wave = ctx.now  # a wave as soon as the view is quiet
                self._arm_pulse(ctx)

    # -- finality -----------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        """Whether the live robots (not known down) hold distinct roles in the view: a full
        permutation when nobody is down (non-sticky)."""
        return self._ones == len(self._count) - len(self._down)

    def digest(self) -> int:
        """CRC of the view: its sequence numbers and the robots released.

        A sequence number names one claim of its source (each claim is made once), so
        two views with the same numbers and the same released robots hold the same roles.
        """
        down = np.array(sorted(self._down), dtype=_SEQ).tobytes() if self._down else b""
        return zlib.crc32(self._digest_bytes() + down)

    def _maybe_start_wave(self, ctx: Context) -> None:
        p = self.params
        if self.me != self.root or p.reference or self.wave.active or ctx.now < self._next_wave:
            return
        quiet = max(p.quiet, p.quiet_hop * self._eccentricity())
        if self.complete and ctx.now - self._changed_at >= quiet:
            self.wave.start(ctx, self._next_wave_number(), self.digest())

    def _eccentricity(self) -> int:
        """Our largest hop count to a source heard of (a released robot that never spoke
        has none: it must not stretch the wait to ``N`` hops)."""
        hops = np.frombuffer(self._dist, dtype=np.dtype(self._dist.typecode))
        known = hops[hops != self._unknown]
        return int(known.max()) if known.size else 0

    def _next_wave_number(self) -> int | float:
        """The number of our next wave: above every wave we took part in.

        The first root numbers its waves 1, 2, ...; a successor ``j`` uses
        ``n + j / (N + 1)`` with ``n`` the next whole number, so that two successors never
        share a wave number (they may both believe they are root until the news of a
        crash has spread).
        """
        k = self.wave.k
        if self.me == self.params.root:
            return k + 1
        return math.floor(max(k, 0)) + 1 + self.me / (len(self._count) + 1)

    def _vote(self, ctx: Context, k: int, digest: Any) -> bool:
        return self.complete and self.digest() == digest

    def _decide(self, ctx: Context, k: int, digest: Any, ok: bool) -> None:
        ctx.record("wave", k=k, ok=ok)
        if ok:
            self._finish(ctx)
        else:
            self._next_wave = ctx.now + self.params.wave_backoff

    def _finish(self, ctx: Context) -> None:
        own = -1 if self.me in self._down else self._entry(self.me)[2]  # -1: excluded
        self.final = True
        self.final_time = ctx.now
        if self._down:  # the live robots hold N - d roles: say which robots are out
            ctx.record("final", role=own, released=tuple(sorted(self._down)))
        else:
            ctx.record("final", role=own)
        ctx.set_state(f"final{own}")
        self.news.say(ctx, Final(self.wave.k))
        self._arm_pulse(ctx)
