"""Aggregation (stage 1): dormant / active / in-group robots gather into one group.

The robot state machine of the reference's demo_1 aggregation, made asynchronous and fully
distributed: a robot knows only what it senses, what its neighbours' beacons and messages
told it, and what it remembers.

* **dormant**: moves straight (walls reflect; a heading within 10 degrees of the normal turns
  20 degrees further), ignores groups except that it keeps away from the largest one it hears, until
  its own timer fires.
* **active**: a free robot.  On hearing a group member it sends ``JoinReq`` to the closest
  member of the largest group it hears; otherwise it sends ``PairReq`` to its closest free
  neighbour (only pairs containing a seed may found a group).  Requests time out.
* **in-group**: keeps its links and adjusts its position (the formation's motion rule);
  gossips the group record (:class:`~protocols.aggregation.messages.GroupInfo`) in its beacons;
  disbands its group when it expires (10 s + 5 s per joiner, not while dominant) or meets a
  larger group, by a flooded ``Disband``.

* **stage end**: a member whose live estimate equals N (less the robots presumed crashed:
  sensed on two checks in a row but not heard for ``silent_after``) for ``grace`` seconds
  records ``aggregation_detected``.  A robot that crashed where no member ever senses it
  would keep the stage open for ever, so a dominant group whose live estimate has not
  changed for ``quiet_factor`` times the time a free robot needs to find it (arena area over
  the swath it sweeps, see :meth:`AggregationProtocol.quiet_after`) presumes the missing
  robots crashed; the observer's predicate is in
  :mod:`protocols.aggregation.observe`.

Free and dormant robots need no control tick (they move straight and react to beacons), so
they pause their ticks: this is what keeps large swarms cheap.  Members tick while they
orbit, and otherwise poll by timer (every ``moving_poll`` under the spring rule, every
``settled_poll`` at rest); they beacon at half the free robots' rate.

The formation-specific parts (where to join, how to move, the link set) are methods that
:class:`~protocols.aggregation.chain.ChainAggregation` overrides for the line and the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols import rules
from protocols.aggregation.handshakes import HandshakeMixin
from protocols.aggregation.messages import (
    ACTIVE,
    CHAIN,
    DORMANT,
    JOINING,
    MEMBER,
    PAIRING,
    STATE_LABELS,
    Beacon,
    Disband,
    GroupInfo,
    Insert,
    JoinAck,
    JoinNack,
    JoinReq,
    Leave,
    PairAck,
    PairNack,
    PairReq,
    live_ids,
    slot_bit,
    slots_upto,
)
from protocols.base import Context, Protocol
from swarm_des.config import SwarmConfig
from swarm_des.validate import check_fields

__all__ = ["AggregationParams", "AggregationProtocol", "FORMATIONS", "quiet_wait"]

FORMATIONS = ("network", "line", "loop")
EXPIRED = -1  # Disband.winner of an expired group
BROKEN = -2  # Disband.winner of a line / loop that lost a link: disbands even a dominant group
_IN_GROUP = (MEMBER, CHAIN)
_MAX_SLOTS = 64  # slot indices a disband tombstones for a departing sender


@dataclass(frozen=True, slots=True, kw_only=True)
class AggregationParams:
    """Design parameters of the aggregation protocol (every robot is built with them).

    Attributes
    ----------
    formation : {"network", "line", "loop"}
        The shape the group takes.
    spacing : float
        Desired spacing ``D`` (0.8 of the 0.65 range in the reference).
    spring_gain, dead_zone : float
        The spring rule: step along ``sum_j gain (d_j - D) unit(p_j - p)`` unless its norm
        is below ``dead_zone``.
    tolerance : float
        Arrival / spacing tolerance of the line and loop mergers.
    beacon_period : float
        Seconds between beacons of robots outside a group (encounters are brief).
    member_beacon_period : float
        Seconds between beacons of group members (they gossip the membership and let
        passing robots find the group; half the rate halves the radio load).
    beacon_stale : float
        Beacon information older than this is not acted on.
    silent_after : float
        A sensed member whose beacons stopped this long ago is tombstoned (crashed).
    handshake_timeout : float
        Pairing and join requests time out after this.
    merge_timeout : float
        A line / loop merger that has not reached its slot after this gives up.
    group_life, join_bonus : float
        Group life at creation and its extension per joiner: the deadline is
        ``t0 + group_life + join_bonus * (members - 2)``.
    lost_after : float
        A member with no same-group neighbour for this long leaves (goes dormant).
    dead_memory : float
        How long a disbanded group id is ignored (longer than any message in flight).
    grace : float
        The size estimate must equal N this long before the robot declares the stage over.
    settled_poll : float
        A member at rest polls at this period instead of every control tick.
    moving_poll : float
        A member under the spring rule (or keeping a line or loop) polls at this period;
        orbiting and merging robots use every control tick.
    wall_deviation : bool
        Apply the reference's anti-perpendicular wall deviation to straight movers.
    wall_turn : float
        A straight mover leaving a wall also turns by an angle drawn uniformly from
        ``[-wall_turn, wall_turn]`` (radians; 0 is the reference's exact bounce).  Exact
        bounces make billiard orbits that can miss the last group for ever (N = 100, seed
        7: one free robot on a slope-2 orbit for 1,600 s); the turn makes the path cover
        the arena.  Needs ``wall_deviation`` (the bounce is a sensed event then).
    quiet_factor : float
        A dominant group whose live estimate has not changed for this many search times
        presumes the robots it lacks crashed and ends the stage without them (``inf``: never).
    """

    formation: str = "network"
    spacing: float = 0.52
    spring_gain: float = 0.5
    dead_zone: float = 0.08
    tolerance: float = 0.06
    beacon_period: float = 0.25
    member_beacon_period: float = 0.5
    beacon_stale: float = 1.2
    silent_after: float = 3.0
    handshake_timeout: float = 0.15
    merge_timeout: float = 4.0
    group_life: float = 10.0
    join_bonus: float = 5.0
    lost_after: float = 0.5
    dead_memory: float = 1.0
    grace: float = 3.0
    settled_poll: float = 0.25
    moving_poll: float = 0.1
    wall_deviation: bool = True
    wall_turn: float = 0.5
    quiet_factor: float = 8.0

    def __post_init__(self) -> None:
        check_fields(
            self,
            choices={"formation": FORMATIONS},
            positive=(
                "spacing", "beacon_period", "member_beacon_period", "beacon_stale",
                "silent_after", "handshake_timeout", "merge_timeout", "group_life",
                "lost_after", "grace", "settled_poll", "moving_poll", "quiet_factor",
            ),
            non_negative=(
                "spring_gain", "dead_zone", "tolerance", "join_bonus", "dead_memory", "wall_turn",
            ),
            flags=("wall_deviation",),
        )  # fmt: skip


class AggregationProtocol(HandshakeMixin, Protocol):
    """One robot's brain for stage 1, the network formation (base of line and loop).

    Parameters
    ----------
    params : AggregationParams
        Shared design parameters.
    seed : bool
        Whether this robot is a seed (may found a group).  A swarm without the seed
        mechanism builds every robot with ``seed=True``.

    Notes
    -----
    Observer-readable attributes (never read by other robots): ``state``, ``gid`` (-1 when
    none), ``size_estimate``, ``detected_at``, ``groups_founded``, ``disbands_started``.
    """

    def __init__(self, params: AggregationParams, *, seed: bool = False) -> None:
        self.p = params
        self.seed = seed
        self.state = DORMANT
        self.k = -1  # index of my latest join slot (only I increment it)
        self.counter = 0  # groups I founded (part of the group id)
        self._clear_group()
        self.table: dict[int, tuple[float, Beacon]] = {}
        self.dead: dict[int, float] = {}
        self.pending = -1  # robot a handshake is waiting on
        self.pending_gid = -1
        self.links: set[int] = set()
        self.lost_since: float | None = None
        self.full_since: float | None = None
        self.detected_at: float | None = None
        self.groups_founded = 0
        self.disbands_started = 0
        self.disbanded: list[int] = []  # groups whose disband I started (observer counts)
        self.notified: dict[int, float] = {}
        self.polling = False
        self.last_heard = -math.inf
        self.beacons_sent = 0
        self.partner_k = -1
        self.mute = 0  # robots presumed crashed (kept across groups, gossiped within them)
        self.suspects: dict[int, float] = {}
        self._info: tuple[tuple, GroupInfo] | None = None  # the last group record sent
        self._last_beacon: Beacon | None = None
        self._dispatch = {
            Beacon: self._on_beacon,
            PairReq: self._on_pair_req,
            PairAck: self._on_pair_ack,
            PairNack: self._on_pair_nack,
            JoinReq: self._on_join_req,
            JoinAck: self._on_join_ack,
            JoinNack: self._on_join_nack,
            Leave: self._on_leave,
            Disband: self._on_disband,
            Insert: self._on_insert,
        }

    # ---- group record --------------------------------------------------------------------
    def _clear_group(self) -> None:
        self.gid = -1
        self.t0 = 0.0
        self.joined = 0
        self.left = 0
        self.chain = 0
        self.dominant = False
        self.quiet_size = 0  # my live estimate, and since when it has not changed
        self.quiet_since = 0.0
        self.quiet = False  # dominant and quiet for quiet_after: the rest presumed crashed

    @property
    def size_estimate(self) -> int:
        """Live members of my group as far as I know (0 outside a group)."""
        if self.gid < 0:
            return 0
        return (self.joined & ~self.left).bit_count()

    def deadline(self) -> float:
        """Group deadline derived from the merged membership, so replicas agree; ``inf`` while
        dominant."""
        if self.dominant:
            return math.inf
        return self.t0 + self.p.group_life + self.p.join_bonus * (self.joined.bit_count() - 2)

    def group_info(self) -> GroupInfo:
        """An immutable copy of my group record, for beacons and acks.

        The record changes far less often than a member beacons, so the last copy is
        reused while its fields are unchanged (it is immutable: sharing it is safe).
        """
        fields = (self.gid, self.t0, self.joined, self.left, self.chain, self.dominant, self.mute)
        last = self._info
        if last is not None and last[0] == fields:
            return last[1]
        info = GroupInfo(*fields)
        self._info = (fields, info)
        return info

    def _adopt(self, g: GroupInfo) -> None:
        self.gid, self.t0 = g.gid, g.t0
        self.joined, self.left, self.chain = g.joined, g.left, g.chain
        self.dominant = False
        self.mute |= g.mute

    def _merge(self, g: GroupInfo) -> None:
        self.t0 = min(self.t0, g.t0)
        self.joined |= g.joined
        self.left |= g.left
        self.chain |= g.chain
        self.mute |= g.mute
        # Dominance is not merged: each replica judges it from its own live estimate, so a
        # group that lost members (partial disbands, tombstones) becomes mortal again.

    def _is_dead(self, gid: int, now: float) -> bool:
        t = self.dead.get(gid)
        return t is not None and now - t < self.p.dead_memory

    # ---- kernel handlers -----------------------------------------------------------------
    def on_init(self, ctx: Context) -> None:
        """Still asleep: start moving straight on a random heading."""
        self._random_heading(ctx)
        ctx.set_state("dormant")

    def on_start(self, ctx: Context) -> None:
        """Wake up (kernel dormant timer over): become active, start beaconing."""
        self._become_active(ctx)
        ctx.set_timer("beacon", float(ctx.rng.random()) * self.p.beacon_period)

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        """Dispatch by message type."""
        handler = self._dispatch.get(type(msg))
        if handler is not None:
            handler(ctx, sender, msg)

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        """Beacons, wake-up from dormancy, handshake time-outs, wall bounces, polling."""
        if name == "beacon":
            self._beacon(ctx)
            in_group = self.state in _IN_GROUP
            ctx.set_timer(
                "beacon", self.p.member_beacon_period if in_group else self.p.beacon_period
            )
        elif name == "wake":
            if self.state == DORMANT:
                self._become_active(ctx)
                self._free_decide(ctx)
        elif name == "handshake":
            if self.state in (PAIRING, JOINING) and data == self.pending:
                self._become_active(ctx)
        elif name == "wall":
            self._wall_bounce(ctx)
        elif name == "poll":
            if self.state in _IN_GROUP:
                self.on_tick(ctx)
        else:
            self._on_other_timer(ctx, name, data)

    def on_tick(self, ctx: Context) -> None:
        """Members only (free and dormant robots pause their ticks)."""
        if self.state not in _IN_GROUP:
            ctx.pause_ticks()
            return
        now = ctx.now
        n = ctx.config.robots
        size = self.size_estimate
        self.dominant = size * 2 > n
        if size != self.quiet_size:
            self.quiet_size, self.quiet_since = size, now
        self.quiet = self.dominant and now - self.quiet_since >= self.quiet_after(ctx, size)
        if not self.dominant and now > self.deadline():
            self._disband(ctx, EXPIRED, 0)
            return
        if size <= 1:  # everybody else left: nothing to keep
            self._dissolve(ctx)
            return
        loc = self._group_neighbours(ctx)
        if not loc:
            if self.lost_since is None:
                self.lost_since = now
            elif now - self.lost_since > self.p.lost_after:
                self._leave_lost(ctx)
                return
        else:
            self.lost_since = None
        self._detect(ctx, size, n)
        self._set_polling(ctx, self._member_motion(ctx, loc))

    # ---- beacons -------------------------------------------------------------------------
    def _beacon_msg(self) -> Beacon:
        st = self.state
        g = self.group_info() if st in _IN_GROUP else None
        last = self._last_beacon  # reused while nothing in it changed (it is immutable)
        if last is not None and last.group is g and last.state == st and last.k == self.k:
            return last
        b = self._last_beacon = Beacon(st, self.seed, self.k, g)
        return b

    def _beacon(self, ctx: Context) -> None:
        ctx.broadcast(self._beacon_msg())
        self.beacons_sent += 1
        if self.state in _IN_GROUP and self.beacons_sent % 4 == 0:
            self._silent_repair(ctx)  # about once a second: crashes are rare, sensing is not
        elif self.p.wall_deviation:
            self._schedule_wall(ctx)
        if self.state == ACTIVE:
            self._free_decide(ctx)
        if len(self.table) > 64:
            self._prune_table(ctx.now)

    def _prune_table(self, now: float) -> None:
        old = now - 4.0 * self.p.beacon_stale
        for j in [j for j, (t, _b) in self.table.items() if t < old]:
            del self.table[j]

    def _on_beacon(self, ctx: Context, s: int, b: Beacon) -> None:
        now = ctx.now
        self.table[s] = (now, b)
        self.last_heard = now
        st = self.state
        if st in _IN_GROUP:
            self._member_hears(ctx, s, b)
        elif st == ACTIVE:
            if b.state in _IN_GROUP or b.state == ACTIVE:
                self._free_decide(ctx)
        elif st == DORMANT and b.state in _IN_GROUP:
            self._dormant_repel(ctx)

    def _member_hears(self, ctx: Context, s: int, b: Beacon) -> None:
        n = ctx.config.robots
        g = b.group
        if g is not None and g.gid == self.gid:
            self._merge(g)
            mine = slot_bit(s, b.k, n)
            if not (self.joined & mine) and not (self.left & mine):
                self.joined |= mine  # the sender asserts its membership
            older = slots_upto(s, b.k - 1, n) if b.k > 0 else 0
            self.left |= self.joined & older & ~self.left
            me = slot_bit(ctx.id, self.k, n)
            if self.left & me:  # somebody tombstoned me by mistake: take a fresh slot
                self.k += 1
                self.joined |= slot_bit(ctx.id, self.k, n)
                if self.state == CHAIN:
                    self.chain |= slot_bit(ctx.id, self.k, n)
                ctx.record("reslot", gid=self.gid, k=self.k)
            return
        # The sender is not with my group: tombstone whatever slot of its I still count.
        k = b.k - 1 if b.state in (PAIRING, JOINING) else b.k
        if k >= 0:
            stale = self.joined & ~self.left & slots_upto(s, k, n)
            if stale:
                self.left |= stale
        if g is not None and b.state in _IN_GROUP and not self._is_dead(g.gid, ctx.now):
            mine = (self.size_estimate, self.gid)
            if mine < (g.size, g.gid) and not self.dominant:
                self._disband(ctx, g.gid, g.size)

    def _silent_repair(self, ctx: Context) -> None:
        """Presume crashed the robots sensed on two checks in a row but not heard for long.

        Such a robot's slots are tombstoned and its id joins the ``mute`` set, so the stage
        can end without it.  Two checks in a row, because a robot that has just come back
        into range is sensed before its next beacon arrives.  Robots never heard at all
        (still asleep) are not suspected.
        """
        now = ctx.now
        n = ctx.config.robots
        live = self.joined & ~self.left
        suspects: dict[int, float] = {}
        for nb in ctx.sense():
            e = self.table.get(nb.id)
            if e is None or now - e[0] < self.p.silent_after:
                continue
            since = self.suspects.get(nb.id, now)
            suspects[nb.id] = since
            if now - since < self.p.silent_after:
                continue
            self.mute |= 1 << nb.id
            stale = live & slots_upto(nb.id, e[1].k, n)
            if stale:
                self.left |= stale
        self.suspects = suspects

    # ---- leaving and disbanding ----------------------------------------------------------
    def _on_disband(self, ctx: Context, s: int, m: Disband) -> None:
        now = ctx.now
        self.dead[m.gid] = now
        self.table.pop(s, None)
        if self.state in _IN_GROUP and m.gid == self.gid:
            refuse = self.dominant and m.winner != BROKEN
            if m.winner >= 0 and (self.size_estimate, self.gid) >= (m.size_winner, m.winner):
                refuse = True  # my estimate says we are the larger group (ties by id)
            if refuse:
                # The sender leaves all the same: stop counting it, or the estimate of
                # a partly disbanded group would stay inflated for ever.
                self.left |= self.joined & slots_upto(s, _MAX_SLOTS, ctx.config.robots)
                return
            ctx.broadcast(m)  # flood once: I am leaving the group now
            self._go_dormant(ctx)
        elif self.state in (PAIRING, JOINING) and self.pending_gid == m.gid:
            self._become_active(ctx)

    def _disband(self, ctx: Context, winner: int, size_winner: int) -> None:
        """Start the disband flood of my own group and go dormant."""
        self.disbands_started += 1
        self.disbanded.append(self.gid)
        ctx.record("disband", gid=self.gid, winner=winner, size=self.size_estimate)
        self.dead[self.gid] = ctx.now
        ctx.broadcast(Disband(self.gid, winner, size_winner, self.size_estimate))
        self._go_dormant(ctx)

    def _dissolve(self, ctx: Context) -> None:
        """My group has no other live member: drop it quietly and look again."""
        self.dead[self.gid] = ctx.now
        self._leave_group(ctx)
        self._become_active(ctx)

    def _leave_lost(self, ctx: Context) -> None:
        """No same-group neighbour for a while (lost): leave singly, go dormant."""
        ctx.record("lost", gid=self.gid)
        self.dead[self.gid] = ctx.now
        self._go_dormant(ctx)

    def _leave_group(self, ctx: Context) -> None:
        for j in sorted(self.links):
            ctx.unlink(j)
        self.links.clear()
        self.polling = False
        ctx.cancel_timer("poll")
        self._clear_group()

    def _go_dormant(self, ctx: Context, heading: float | None = None) -> None:
        if heading is None and self.state in _IN_GROUP:
            heading = self._leave_heading(ctx)
        self._leave_group(ctx)
        self.state = DORMANT
        self.pending = -1
        ctx.cancel_timer("handshake")
        ctx.pause_ticks()
        ctx.set_state(STATE_LABELS[DORMANT])
        if heading is None:
            self._random_heading(ctx)
        else:
            ctx.set_velocity(*rules.heading_vector(heading, ctx.config.speed))
        lo, hi = ctx.config.dormant
        ctx.set_timer("wake", float(ctx.rng.uniform(lo, hi)) if hi > lo else lo)

    # ---- members -------------------------------------------------------------------------
    def _group_neighbours(self, ctx: Context) -> list[tuple[int, float, float, float]]:
        """Sensed robots whose fresh beacon says they are in my group."""
        fresh = ctx.now - self.p.beacon_stale
        gid = self.gid
        out = []
        table = self.table
        for nb in ctx.sense():
            e = table.get(nb.id)
            if e is not None and e[0] >= fresh:
                g = e[1].group
                if g is not None and g.gid == gid:
                    out.append(nb)
        return out

    def _detect(self, ctx: Context, size: int, n: int) -> None:
        if self._stage_complete(size, n):
            if self.full_since is None:
                self.full_since = ctx.now
            elif self.detected_at is None and ctx.now - self.full_since >= self.p.grace:
                self.detected_at = ctx.now
                if self.quiet and self._expected(n) < n:
                    ctx.record("aggregation_detected", gid=self.gid, size=size, quiet=True)
                else:
                    ctx.record("aggregation_detected", gid=self.gid, size=size)
        else:
            self.full_since = None

    def _stage_complete(self, size: int, n: int) -> bool:
        return size == self._expected(n)

    def _expected(self, n: int) -> int:
        """Robots the group should hold: N less those presumed crashed and not seen since.

        Once the group is :attr:`quiet`, every robot still missing is presumed crashed.
        """
        expected = n
        if self.mute:
            gone = self.mute & ~live_ids(self.joined, self.left, n)
            expected = n - gone.bit_count()
        if self.quiet:
            expected = min(expected, self.quiet_size)
        return expected

    def quiet_after(self, ctx: Context, size: int) -> float:
        """How long a dominant group of ``size`` waits unchanged before it ends the stage.

        ``quiet_factor`` times the mean time a free robot needs to find the group: a robot
        moving straight at ``speed`` sweeps a swath as wide as the group plus twice the
        sensing range, so it covers the arena's area in ``area / (speed * width)``.  The
        group's width is estimated from its size and the spacing (a packed disc).  Every
        term is a design parameter the robot was built with or its own estimate.
        """
        return quiet_wait(self.p, ctx.config, size)

    def _set_polling(self, ctx: Context, delay: float) -> None:
        """Next control step of a member: the next tick (``delay == 0``) or a poll timer.

        Members that orbit or merge need every control period; members under the spring
        rule are fine at a slower rate and members at rest slower still.  Polling instead of
        ticking is what keeps a settled swarm cheap.
        """
        if self.state not in _IN_GROUP:
            return
        if delay <= 0.0:
            if self.polling:
                self.polling = False
                ctx.cancel_timer("poll")
            ctx.resume_ticks()
        else:
            self.polling = True
            ctx.pause_ticks()
            ctx.set_timer("poll", delay)

    def _update_links(self, ctx: Context, ids: list[int]) -> None:
        new = set(ids)
        if new == self.links:
            return  # the usual tick: nothing to declare or withdraw
        for j in sorted(self.links - new):
            ctx.unlink(j)
        for j in sorted(new - self.links):
            ctx.link(j)
        self.links = new

    # ---- motion --------------------------------------------------------------------------
    def _random_heading(self, ctx: Context) -> None:
        h = float(ctx.rng.uniform(-np.pi, np.pi))
        ctx.set_velocity(*rules.heading_vector(h, ctx.config.speed))

    def _dormant_repel(self, ctx: Context) -> None:
        """Dormant robots head away from the closest member of the largest group heard."""
        groups, _free = self._survey(ctx)
        if not groups:
            return
        gid, size = self._largest(groups)
        if len(groups) > 1:
            self._notify_smaller(ctx, groups, gid, size)
        near = min(groups[gid])
        b = next(nb for nb in ctx.sense() if nb.id == near[1])
        h = math.atan2(-b.dy, -b.dx)
        ctx.set_velocity(*rules.heading_vector(h, ctx.config.speed))
        if self.p.wall_deviation:
            self._schedule_wall(ctx)

    def _schedule_wall(self, ctx: Context) -> None:
        walls = ctx.sense_walls()
        if not walls:
            return  # no wall within sensing range (the usual case): no velocity to read
        vx, vy = ctx.velocity
        horizon = self.p.beacon_period
        for w in walls:
            vn = vx * w.nx + vy * w.ny
            if vn < 0.0:
                t = w.dist / -vn
                if t < horizon:
                    ctx.set_timer("wall", t + 1e-4)
                    return

    def _wall_bounce(self, ctx: Context) -> None:
        if self.state in _IN_GROUP:
            return
        walls = ctx.sense_walls()
        if not walls:
            return
        w = min(walls, key=lambda w: w.dist)
        if w.dist > 0.02:
            return
        v = np.array(ctx.velocity)
        n = np.array([w.nx, w.ny])
        if float(v @ n) < 0.0:
            v = rules.reflect(v, n)
        v = rules.deviate_from_normal(v, n)
        if self.p.wall_turn > 0.0:
            turn = float(ctx.rng.uniform(-self.p.wall_turn, self.p.wall_turn))
            v = rules.turn_from_wall((float(v[0]), float(v[1])), (w.nx, w.ny), turn)
        ctx.set_velocity(float(v[0]), float(v[1]))

    def _member_motion(self, ctx: Context, loc: list) -> float:
        """Network rule (orbit a lone neighbour, else springs); returns the delay to the next
        control step."""
        self._update_links(ctx, [nb.id for nb in loc])
        speed = ctx.config.speed
        if not loc:
            ctx.set_velocity(0.0, 0.0)
            return 0.0  # keep ticking: the lost timer runs on ticks
        if len(loc) == 1 and self.size_estimate > 2:
            nb = loc[0]
            h = rules.orbit_heading(
                (nb.dx, nb.dy), self.p.spacing, speed * ctx.config.control_period
            )
            ctx.set_velocity(*rules.heading_vector(h, speed))
            return 0.0
        m = rules.spring_sum([(nb.dx, nb.dy) for nb in loc], self.p.spacing, self.p.spring_gain)
        if rules.dead_zone(m, self.p.dead_zone):
            ctx.set_velocity(0.0, 0.0)
            return self.p.settled_poll
        h = math.atan2(m[1], m[0])
        ctx.set_velocity(*rules.heading_vector(h, speed))
        return self.p.moving_poll

    # ---- formation hooks (network defaults; the chain formations override them) ---------------
    def _choose_join(self, ctx: Context, gid: int, members: list) -> tuple[int, int] | None:
        """(host, side) to ask for a seat in ``gid``: the closest member."""
        return min(members)[1], 0

    def _accept_join(self, ctx: Context, s: int, m: JoinReq) -> tuple[int, int] | None:
        """Host side of a join: the slot granted, or None to refuse."""
        return (-1, -1)

    def _on_founded(self, ctx: Context, partner: int) -> None:
        """I founded a group with ``partner``."""

    def _on_paired(self, ctx: Context, founder: int) -> None:
        """``founder`` accepted my pairing request."""

    def _on_joined(self, ctx: Context, host: int, m: JoinAck) -> None:
        """``host`` granted me a seat."""

    def _on_insert(self, ctx: Context, s: int, m: Insert) -> None:
        """A merger took its slot next to me (line and loop only)."""

    def _leave_heading(self, ctx: Context) -> float | None:
        """Heading of a member leaving on a disband (None: random)."""
        return None

    def _on_other_timer(self, ctx: Context, name: str, data: Any) -> None:
        """Formation-specific timers."""


def quiet_wait(params: AggregationParams, config: SwarmConfig, size: int) -> float:
    """How long a dominant group of ``size`` waits unchanged before it ends the stage
    (see :meth:`AggregationProtocol.quiet_after`); ``inf`` with ``quiet_factor = inf``."""
    if math.isinf(params.quiet_factor):
        return math.inf
    area = config.arena[0] * config.arena[1]
    width = 2.0 * config.sensing_range + params.spacing * math.sqrt(max(size, 1))
    return params.quiet_factor * area / (config.speed * width)
