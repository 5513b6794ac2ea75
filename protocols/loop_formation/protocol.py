"""Ordered loop formation by climbing (the reference's demo_1, its fourth stage).

Robots with assigned roles disperse, then gather into one loop whose counter-clockwise
order is the role order:

* ``dormant``: the robot drives straight on for a random time (dispersal), heading away
  from any loop robot it senses.
* ``free``: it drives straight on (walls reflect it) until it senses a loop robot. The robot
  holding role 0 is the loop's founder: while free it asks the closest robot it senses to
  pair (``PairReq``); a free robot accepts and the two form a 2-robot loop. With
  ``home_leash`` (missions) a free robot searches in out-and-back excursions around home, the
  last place it sensed a loop robot (at first where it started), by dead reckoning.
* ``climbing``: it orbits its key robot K counter-clockwise. Loop robots beacon their role,
  right neighbour and its role; when K's right neighbour Nx is in sensing range and the
  climber's role falls between r_K and r_Nx it asks K for the slot (``InsertReq``) once it
  is beside the slot, outside the loop (``insert_beside``), otherwise it takes Nx as its key
  and climbs on.
* ``on-loop``: K arbitrates its right slot. It collects the requests that arrive before its
  next tick, lets in the one whose role comes first after its own (the reference's rule)
  among those it still senses beside the slot,
  answers the others with the new right neighbour (``InsertNack``), and tells its old right
  neighbour its new left (``SetLeft``, retransmitted until acknowledged). Loop robots keep
  their spacing with the fixed-step SMA rule towards the regular polygon of the loop's
  current size, which they learn by gossiping a grow-only membership set in the beacons.

Only one robot (role 0) can found a loop, so there are never competing groups to disband;
roles are unique after role assignment, which is what makes this possible.

The founder ends the stage: once its membership estimate reaches N it sends a counting
wave around the loop (:mod:`protocols.blocks.ring`); when the wave comes back having visited N
robots, each of which had the sender as its left neighbour and no insertion in progress,
every robot is on the loop in role order. After ``grace`` seconds of spacing it sends a
``done`` wave, on which every robot stops (and a mission starts reshaping).

Crash repair (crash-stop faults). A loop robot whose neighbour's body it senses within radio
range, but whose beacons it has not heard for ``silence`` (+ the founder's wave time-out, so
that a neighbour which stopped on the ``done`` wave is never taken for crashed), presumes the
neighbour crashed. The left side of the gap closes the loop: it drives to the body and
broadcasts :class:`LoopBridge` (who has the crashed one as its left?) until a robot answers
(:class:`LoopBridgeAck`), then tells it by ``SetLeft``. The crashed robot's last beacon alone
is not trusted to name that robot, since someone may have climbed in since. If the crashed
robot founded the loop, the robot bridged to takes over the counting. A pair whose partner
crashed dissolves. Presumed crashes spread in the beacons (a grow-only set), so the founder
counts N minus the
crashed robots. A robot that crashed before it ever joined is never heard by the loop: the
founder presumes the robots it never counted crashed once the loop has not grown for
``absent`` seconds. The ``done`` wave then renumbers the loop: each robot's new role is its
position right of the
founder and the wave carries the loop's size, so a mission reshapes to the shape for the
robots that are left.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from protocols.base import Context
from protocols.blocks.ring import RingAck, RingRelay, RingToken
from protocols.blocks.stage import StageProtocol
from protocols.loop_formation.messages import (
    NO_WALLS,
    InsertAck,
    InsertNack,
    InsertReq,
    LoopBeacon,
    LoopBridge,
    LoopBridgeAck,
    PairAck,
    PairCancel,
    PairNack,
    PairReq,
    SetLeft,
    SetLeftAck,
)
from protocols.rules.loop_geometry import (
    beside_gap,
    between,
    circle_angle,
    cross,
    crowding_push,
    orbit_velocity,
    seek_remembered,
    slot_offset,
    sma_feedback,
)
from swarm_des.config import SwarmConfig
from swarm_des.validate import check_fields

__all__ = [
    "absent_wait",
    "InsertAck",
    "InsertNack",
    "InsertReq",
    "LoopBeacon",
    "LoopBridge",
    "LoopBridgeAck",
    "LoopFormationParams",
    "LoopFormationProtocol",
    "LoopFormer",
    "PairAck",
    "PairCancel",
    "PairNack",
    "PairReq",
    "SetLeft",
    "SetLeftAck",
]


_MESSAGES = (
    LoopBeacon,
    PairReq,
    PairAck,
    PairNack,
    PairCancel,
    InsertReq,
    InsertAck,
    InsertNack,
    SetLeft,
    SetLeftAck,
    RingToken,
    RingAck,
    LoopBridge,
    LoopBridgeAck,
)


@dataclass(frozen=True, kw_only=True)
class LoopFormationParams:
    """Parameters of loop formation (the reference demos' values where they have them).

    Attributes
    ----------
    spacing : float
        Desired side D (0.52).
    disperse : (float, float)
        Range of the dispersal time (the reference's dormant life U[2, 6) s).
    beacon_period : float
        A loop robot beacons at most this often (seconds), at its next tick or poll.
    fresh : float
        Age (s) beyond which a beacon is not acted on.
    dead_zone : float
        Loop robots stand still when ``0.5 |fb|`` is below this and both sides exceed
        ``crowd * spacing`` (the reference's fixed-step SMA).
    crowd : float
        Crowding guard, as a fraction of the spacing (0.85).
    k_lin, k_bend : float
        SMA constants (1.0, 0.8).
    side_margin : float
        Margin of the 2-robot-loop side test: a climber inserts only when the cross product
        exceeds it (near collinear, the side is unreliable).
    retry : float
        Seconds before a pairing or insertion request is repeated.
    rto : float
        Retransmission time-out of ``SetLeft`` and of wave hops.
    grace : float
        Seconds of spacing between detecting the complete loop and stopping (1.0).
    done_patience : float
        A robot that has stopped (done) gives up its hop of the done wave if no
        acknowledgement came for this long. Robots stop one by one as the wave passes, so
        a side that was just within the radio's range when the token hopped can be just
        beyond it when the ack is sent back, and two robots that no longer move never come
        back within range: the hop was retransmitted for ever, the robot's stage never
        closed and the run never ended (a 1,000-robot loop, seed 0: 5 of 1,000 hops, sides
        0.650-0.661 against a range of 0.65). The token did arrive (the ack answers it).
        A right neighbour that never got it is still on the loop and moving: only while it
        comes back within range in this time does it still get the token from us.
    count_every : float
        Seconds between the founder's counting waves.
    wall_gain : float
        Loop robots are pushed off walls closer than the sensing range with this gain
        (a deviation: the reference lets climbing and loop robots leave the world).
    wander : float
        Mean seconds between random changes of heading of a free robot that has not yet
        sensed the loop; 0 (the default): one arena crossing, the arena's longer side over
        the speed. Straight runs sweep the arena as :func:`absent_wait` assumes, and the
        rare turns still break periodic paths between walls; with a new heading every 5 s
        (the old default) a robot diffused instead, and at 100 robots one wandered 580 s
        without sensing the loop (``run loop-formation --robots 100``, seeds 0-9: 10/10
        loops formed, in 238-489 s, median 305, against 9/10, median 389, at 5 s).
    poll : float
        Dormant and free robots act every this many seconds instead of every tick.
    lost_pair : float
        A member of a 2-robot loop that has not sensed its partner for this long leaves it
        (a lost robot); a climber whose key drove out of sensing range heads for where it
        was for at most this long.
    rest_poll : float
        A loop robot standing still in the dead zone acts every this many seconds.
    silence : float
        A loop neighbour sensed within radio range but silent this long (plus the founder's
        wave time-out, 2 + 0.1 N s) is presumed crashed; so is a pairing or insertion
        partner that never answers for this long.
    absent : float
        The founder presumes the robots its loop never counted crashed once the loop has
        not grown for this long (the longest wait between two joins was 18 s in the
        seed-1 mission of 30 robots), or for ``absent_factor`` times what the last robot
        may need if that is longer (:func:`absent_wait`).
    absent_factor : float
        How many times the time the last robot may need to join (finding the loop, then
        climbing round all of it) the founder waits before presuming it crashed: at 300
        robots climbers took over 60 s round a 150-unit loop, and a founder that gave up on
        them after 60 s closed the loop without 10 live robots.
    home_leash : float
        Free robots search around home (where they last sensed a loop robot, or where they
        were when the stage began) in out-and-back excursions, the first up to
        ``home_leash * N * spacing / (2 pi)`` (the complete loop's radius) from it and each
        fruitless one a quarter longer (up to 8 times), tracking home by dead reckoning of
        their own motion; 0 (the default) turns this off: free robots wander the whole arena.
        Missions use 1: their loop stage starts from the gathered network and the loop grows
        where the swarm was, so a search centred there finds it far sooner than one spread
        over an arena that grows faster than the loop (issue 14: at N = 300 free robots
        waited a median 42 s, the longest over 180 s, to meet a loop in the middle of a
        58 x 58 arena). Robots scattered at random (the stand-alone scenario) have homes far
        from the loop, and the search is slower there than wandering.
    expand : float
        Gain of the crowding push (a deviation from the reference): a crowded loop robot
        (a side shorter than ``crowd * spacing``) also steers out of the loop, along the
        outward normal its two neighbours define, by ``expand * (spacing - mean side)``.
        Every insertion shortens two sides, and in a uniformly compressed loop the SMA
        springs' outward pull is only about ``2 (D - side) sin(pi / size)``: at N = 300
        climbers came in faster than that widened the loop, the sides shrank to 0.2 and
        the loop crumpled (turning number 3, ``run loop-formation --robots 300``). With
        the push (1.0) seeds 0-2 formed simple loops (turning 1) in 627-730 s; 0 turns it
        off.
    drift : float
        Speed (per wall) at which every loop robot drifts away from the walls the loop has
        been pressed against in the last ``drift_hold`` seconds (a deviation from the
        reference). A crowded loop robot (a side shorter than ``crowd * spacing``) that
        senses a wall stamps it, and the stamps travel round the loop in the
        beacons, so the whole loop moves off a wall rather than only the robots against it.
        Not once a crash is known (its repair drives to the crashed body). 0 turns it off.
    drift_hold : float
        Seconds a wall contact keeps the loop drifting away from that wall.
    drift_follow : float
        The drift keeps up with the loop's growth: it is at least this many times the rate
        at which a round loop's radius grows, ``spacing / (2 pi)`` times the robots that
        joined per second, which each robot measures by its own membership count over the
        last ``drift_hold`` seconds. A loop that grows faster than it drifts off a wall stays
        pressed against it and its wall stretch compresses: a 1,000-robot loop grown from a
        packed disc near a corner grew its radius by about 0.2 per second against the drift's
        0.1, lay flat along both walls (sides 0.2) and twisted there (turning 2, issue 14).
        1.5 leaves a margin over the round loop's rate: it is the loop's centre, not its
        edge, that the drift moves, and a crowded loop grows flattened along the walls. A
        loop of 30 robots seldom grows fast enough for it to act (about 0.5 robots per
        second, 0.04 per second of radius, against the 0.8 per second it takes): the demo
        digests are unchanged, and 3 of 10 random 30-robot runs formed 0.1-1.1 s later.
        0 turns it off (the drift is ``drift``).
    insert_beside : bool
        A climber asks for its slot only from beside it, outside the loop (its foot on the
        line from the key to the key's right neighbour falls between the two, and it is
        right of that line by ``side_margin``: :func:`~protocols.rules.loop_geometry.beside_gap`),
        and the key lets it in only if it still senses it there (a deviation from the
        reference, which inserts a climber wherever it asked from). Climbers orbit their key
        at the spacing, so a climber behind the key, beyond the right neighbour or inside the
        loop asked from where its joining makes a hairpin or crosses other sides. A loop grown
        in the middle of a gathered swarm has climbers on every side, inside it too: at
        1,000 robots such a loop (seed 0) folded in its first seconds and stayed wound round
        twice, and at 300 robots 4 of 6 folded for a while. With it those stay simple (and
        1,000-robot seeds 2-4 too); a climber on the wrong side orbits on, round its key,
        into the slot. It does not cure a loop pressed into a corner as it grows (a
        1,000-robot start near a corner still twisted at a wall: ``drift_follow`` does).
        False: the reference's rule (and the 2-robot loop's side test alone).
    """

    spacing: float = 0.52
    disperse: tuple[float, float] = (2.0, 6.0)
    beacon_period: float = 0.2
    fresh: float = 0.6
    dead_zone: float = 0.1
    crowd: float = 0.85
    k_lin: float = 1.0
    k_bend: float = 0.8
    side_margin: float = 0.01
    retry: float = 0.3
    rto: float = 0.1
    grace: float = 1.0
    done_patience: float = 5.0
    count_every: float = 1.0
    wall_gain: float = 2.0
    wander: float = 0.0
    poll: float = 0.15
    lost_pair: float = 5.0
    rest_poll: float = 0.2
    silence: float = 3.0
    absent: float = 60.0
    absent_factor: float = 2.0
    home_leash: float = 0.0
    expand: float = 1.0
    drift: float = 0.1
    drift_hold: float = 20.0
    drift_follow: float = 1.5
    insert_beside: bool = True

    def __post_init__(self) -> None:
        check_fields(
            self,
            positive=(
                "spacing", "beacon_period", "fresh", "crowd", "retry", "rto", "count_every",
                "poll", "lost_pair", "rest_poll", "silence", "absent", "absent_factor",
                "drift_hold",
            ),
            non_negative=(
                "dead_zone", "k_lin", "k_bend", "side_margin", "grace", "wall_gain", "home_leash",
                "done_patience", "wander", "expand", "drift", "drift_follow",
            ),
            ranges=("disperse",),
            flags=("insert_beside",),
        )  # fmt: skip


#: Inward normals of the arena's walls, in the order of ``LoopBeacon.walls``.
_WALL_NORMALS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))


def _wall_index(nx: float, ny: float) -> int:
    """Which of the four walls has inward normal (nx, ny)."""
    if abs(nx) >= abs(ny):
        return 0 if nx > 0.0 else 1
    return 2 if ny > 0.0 else 3


@dataclass(slots=True)
class _Seen:
    """The last beacon heard from a loop robot, and when."""

    time: float
    beacon: LoopBeacon


class LoopFormer:
    """One robot's loop-formation stage; usable alone or inside a mission.

    Parameters
    ----------
    role : int
        This robot's role (0 founds the loop).
    robots : int
        N, the number of robots and roles (a design parameter).
    params : LoopFormationParams
    on_done : callable, optional
        ``on_done(ctx, left, right)`` when the robot learns the loop is complete and stops.
    """

    def __init__(
        self,
        role: int,
        robots: int,
        params: LoopFormationParams | None = None,
        *,
        on_done: Callable[[Context, int, int], None] | None = None,
    ) -> None:
        self.role = role
        self.n = robots
        self.params = params or LoopFormationParams()
        self.on_done = on_done
        self.state = "dormant"
        self.left = self.right = -1
        self.right_role = -1
        self.members = 0
        self.reached = 0  # robots known to have reached the loop (asked for a slot)
        self.key = -1
        self._key_since = -math.inf  # when we took our current key
        self._key_at: tuple[float, float, float] | None = None  # where it was, relative; when
        self.seen: dict[int, _Seen] = {}
        self.heading = (1.0, 0.0)
        self.request: tuple[int, int, float] | None = None  # (key, right, sent at)
        self.pair: tuple[int, float] | None = None  # founder: (asked robot, sent at)
        self.refused: dict[int, float] = {}
        self.requests: dict[int, tuple[int, int]] = {}  # climber -> (role, expected right)
        self.inserted: dict[int, tuple[int, int]] = {}  # climber -> (its right, right role)
        # after our insertion: (right, the left it had) until the right acknowledges us
        self.set_left: tuple[int, int] | None = None
        self.relay = RingRelay("loop", self.params.rto)
        self._ticks = 0
        self._nb_since: dict[int, float] = {}  # when each robot last became our neighbour
        self._last_rel: dict[int, tuple[float, float]] = {}
        self.formed_at: float | None = None
        self._wave_out: float | None = None  # when the outstanding counting wave started
        self._seen_partner = 0.0  # last time both loop neighbours were sensed
        self._last_beacon = -math.inf
        self.walls = NO_WALLS  # when a loop robot last sensed each wall (see LoopBeacon)
        # the loop's growth as this robot sees it (its membership count), for the drift
        self._growth_mark: tuple[float, int] | None = None  # (when, how many members)
        self._growth_rate = 0.0  # robots joined per second over the last drift_hold
        self._wave_limit = 2.0 + 0.1 * robots
        # crash repair: robots presumed crashed (bitmask, grow-only), since when an
        # unanswered partner has been asked, and the founder's growth clock
        self.dead = 0
        self.bridging: int | None = None  # our crashed right neighbour, until bridged
        self._candidates: dict[int, tuple[int, float]] = {}  # answers: robot -> (role, when)
        self._bridge_set = False  # whether our pending SetLeft closes the loop around a crash
        self._in_range: dict[int, float] = {}  # silent neighbour -> sensed in range since
        self._asked: dict[int, float] = {}
        self._silence = self.params.silence + self._wave_limit
        self._grown: tuple[int, float] = (0, 0.0)
        self._absent = self.params.absent  # absent_wait(), set at the start
        #: what the ``done`` wave taught: the new role (position right of the founder) and
        #: the loop's size (N minus the robots presumed crashed)
        self.new_role = role
        self.size = robots
        self._founder = role == 0
        # dead reckoning: where home is, relative to this robot, and when that was updated
        self.home = (0.0, 0.0)
        self._odometry_at: float | None = None
        self._odometry_v = (0.0, 0.0)  # velocity right after the last look
        self._reach = self.params.home_leash * robots * self.params.spacing / (2.0 * math.pi)
        self._wander = self.params.wander  # (0: one arena crossing), set at the start
        # once a robot has sensed the loop it knows where to look: it searches round that
        # place even without home_leash, one complete loop's radius out at first
        self._contact_reach = max(self._reach, robots * self.params.spacing / (2.0 * math.pi))
        # the current excursion from home: (length, time to turn back); None: heading home
        self._excursion: tuple[float, float] | None = None
        self._trips = 0  # fruitless excursions since the last loop contact
        self._homing_until: float | None = None  # give up on a home not reached by then

    @property
    def hop_pending(self) -> bool:
        """Whether this robot's last wave hop still waits for its acknowledgement."""
        return self.relay.pending is not None

    @property
    def founder(self) -> bool:
        """Whether this robot founds and counts the loop (role 0, or it took over)."""
        return self._founder

    @property
    def finished(self) -> bool:
        """Whether this robot has stopped (the loop is complete)."""
        return self.state == "done"

    # -- state changes --------------------------------------------------------------------
    def _set(self, ctx: Context, state: str) -> None:
        self.state = state
        ctx.set_state(f"loop:{state}")
        if state in ("dormant", "free"):
            # Straight movers only look around now and then: polling instead of ticking
            # keeps a swarm of wanderers cheap (they move less than 0.2 between looks).
            ctx.pause_ticks()
            if not ctx.has_timer("loop:poll"):
                ctx.set_timer("loop:poll", self.params.poll)
        else:
            ctx.cancel_timer("loop:poll")
            ctx.resume_ticks()

    def _drive(self, ctx: Context, angle: float) -> None:
        self.heading = (math.cos(angle), math.sin(angle))
        ctx.set_velocity(ctx.config.speed * self.heading[0], ctx.config.speed * self.heading[1])

    def _join(self, ctx: Context, left: int, right: int, right_role: int, members: int) -> None:
        self.left, self.right, self.right_role = left, right, right_role
        self.members = members | (1 << ctx.id) | (1 << left) | (1 << right)
        self.request = self.pair = None
        self._seen_partner = self._nb_since[left] = self._nb_since[right] = ctx.now
        self._set(ctx, "on-loop")
        ctx.link(left)
        ctx.link(right)
        ctx.record("loop_join", role=self.role, left=left, right=right)
        self._beacon(ctx)

    # -- handlers -------------------------------------------------------------------------
    def start(self, ctx: Context) -> None:
        """Disperse: drive in a random direction for a random time."""
        lo, hi = self.params.disperse
        # the waits that depend on the arena (design data the robot is built with)
        cfg = ctx.config
        self._wander = self.params.wander or max(cfg.arena) / cfg.speed
        self._absent = absent_wait(self.params, cfg, self.n)
        self._odometry_at = ctx.now
        self._set(ctx, "dormant")
        self._drive(ctx, float(ctx.rng.uniform(-math.pi, math.pi)))
        self._odometry_v = ctx.velocity
        ctx.set_timer("loop:wake", float(ctx.rng.uniform(lo, hi)) if hi > 0 else 0.0)
        if self.founder:
            ctx.set_timer("loop:count", self.params.count_every)

    def tick(self, ctx: Context) -> None:
        """One control period: act according to the state."""
        self._ticks += 1
        self._odometry(ctx)
        state = self.state
        if state == "dormant":
            self._tick_dormant(ctx)
        elif state == "free":
            self._tick_free(ctx)
        elif state == "climbing":
            self._tick_climbing(ctx)
        elif state == "on-loop":
            self._tick_loop(ctx)
        self._odometry_v = ctx.velocity

    def timer(self, ctx: Context, name: str, data: Any) -> bool:
        """Handle this stage's timers; return whether ``name`` was one of them."""
        if name == "loop:rest":
            if self.state == "on-loop":
                self.tick(ctx)
            return True
        if name == "loop:poll":
            if self.state in ("dormant", "free"):
                self.tick(ctx)
                if self.state in ("dormant", "free"):
                    ctx.set_timer("loop:poll", self.params.poll)
            return True
        if name == "loop:wake":
            if self.state == "dormant":
                self._set(ctx, "free")
            return True
        if name == "loop:arbitrate":
            self._arbitrate(ctx)
            return True
        if name == "loop:setleft":
            if self.set_left is not None:
                right, old = self.set_left
                ctx.send(right, SetLeft(ctx.id, old, self._bridge_set))
                ctx.set_timer("loop:setleft", self.params.rto)
            return True
        if name == "loop:count":
            self._count(ctx)
            return True
        if name == "loop:bridge":
            if self.bridging is not None and self.state == "on-loop":
                ctx.broadcast(LoopBridge(self.bridging))
                ctx.set_timer("loop:bridge", self.params.rto)
                self._choose_bridge(ctx)
            return True
        if name == "loop:grace":
            # the done wave renumbers the loop: it carries the size, its hop count the role
            self.size = self.n - self.dead.bit_count()
            self.new_role = 0
            self._switch_done(ctx)
            self.relay.start(ctx, self.right, "done", float(self.size))
            return True
        if name == self.relay.timer_name:
            pending = self.relay.pending
            if (
                pending is not None
                and pending.kind == "done"
                and self.state == "done"
                and ctx.now - self.relay.sent_at >= self.params.done_patience
            ):
                self.relay.give_up(ctx)  # see LoopFormationParams.done_patience
                ctx.record("loop_done_hop_abandoned", right=self.right)
            else:
                self.relay.retransmit(ctx, self.right)
            return True
        return False

    def message(self, ctx: Context, sender: int, msg: Any) -> bool:
        """Handle a message of this stage; return whether it was one."""
        if not isinstance(msg, _MESSAGES):
            return False
        if isinstance(msg, LoopBeacon):
            self._on_beacon(ctx, sender, msg)
        elif isinstance(msg, RingToken | RingAck):
            if msg.channel == self.relay.channel:
                token = self.relay.receive(ctx, sender, msg)
                if token is not None:
                    self._on_token(ctx, sender, token)
            else:
                return False
        elif isinstance(msg, LoopBridge | LoopBridgeAck):
            self._on_bridge(ctx, sender, msg)
        elif isinstance(msg, PairReq):
            self._on_pair_req(ctx, sender, msg)
        elif isinstance(msg, PairAck):
            self._asked.pop(sender, None)
            if self.founder and self.state == "free":
                self._join(ctx, sender, sender, msg.role, 0)
            elif self.founder and sender not in (self.left, self.right):
                # asked two robots in turn and both said yes: we kept the first, cancel this one
                ctx.send(sender, PairCancel())
        elif isinstance(msg, PairCancel):
            self._unpair(ctx, sender)
        elif isinstance(msg, PairNack):
            self._asked.pop(sender, None)
            self.refused[sender] = ctx.now + 1.0
            if self.pair is not None and self.pair[0] == sender:
                self.pair = None
        elif isinstance(msg, InsertReq):
            self._on_insert_req(ctx, sender, msg)
        elif isinstance(msg, InsertAck):
            self._on_insert_ack(ctx, sender, msg)
        elif isinstance(msg, InsertNack):
            if self.state == "climbing" and self.request is not None and self.request[0] == sender:
                self.request = None
                self._note_right(sender, msg.right, msg.right_role, ctx.now)
        elif isinstance(msg, SetLeft):
            self._on_set_left(ctx, sender, msg)
        elif isinstance(msg, SetLeftAck):
            if self.set_left is not None and self.set_left[0] == sender and msg.left == ctx.id:
                self.set_left = None
                ctx.cancel_timer("loop:setleft")
        return True

    # -- dormant and free -----------------------------------------------------------------
    def _loop_robots_sensed(self, ctx: Context) -> list[Any]:
        fresh = ctx.now - self.params.fresh
        seen = self.seen
        return [nb for nb in ctx.sense() if nb.id in seen and seen[nb.id].time >= fresh]

    def _tick_dormant(self, ctx: Context) -> None:
        near = self._loop_robots_sensed(ctx)
        if near:  # head straight away from the closest loop robot (as in the reference)
            self._touch()
            nb = min(near, key=lambda b: b.dist)
            self._drive(ctx, math.atan2(-nb.dy, -nb.dx))
        else:
            self._keep_heading(ctx)

    def _odometry(self, ctx: Context) -> None:
        # Integrate the robot's own velocity since the last look: the mean of the velocity
        # it left with and the one it has now, which differ only by a wall bounce in
        # between (the mean errs by less than the distance of one look, and an estimate
        # that used only the reflected velocity would drift away for ever along a wall).
        now = ctx.now
        if self._odometry_at is not None:
            (ux, uy), (vx, vy) = self._odometry_v, ctx.velocity
            dt = 0.5 * (now - self._odometry_at)
            self.home = (self.home[0] - (ux + vx) * dt, self.home[1] - (uy + vy) * dt)
        self._odometry_at = now

    def _touch(self) -> None:
        # a loop robot sensed here: this is home now (the loop is near)
        self._reach = self._contact_reach
        self.home = (0.0, 0.0)
        self._excursion = None
        self._homing_until = None
        self._trips = 0

    def _search_home(self, ctx: Context) -> None:
        """Out-and-back excursions from home: out along a random heading for a random
        length up to the loop's radius, then back; at home, a new heading."""
        hx, hy = self.home
        dist = math.hypot(hx, hy)
        if self._excursion is not None and (
            dist >= self._excursion[0] or ctx.now >= self._excursion[1]
        ):
            self._excursion = None  # far enough (or out long enough, walls bent the path)
        if self._excursion is None:
            if self._homing_until is None:
                self._homing_until = ctx.now + dist / ctx.config.speed + 2.0
            if dist > 2.0 * self.params.spacing and ctx.now < self._homing_until:
                self._drive(ctx, math.atan2(hy, hx))
                return
            # home (or, with dead reckoning bent by walls, as near as it gets): start afresh
            self.home = (0.0, 0.0) if dist > 2.0 * self.params.spacing else self.home
            self._homing_until = None
            lo = 2.0 * self.params.spacing
            reach = self._reach * min(1.25**self._trips, 8.0)
            self._trips += 1
            length = float(ctx.rng.uniform(lo, max(lo, reach)))
            self._excursion = (length, ctx.now + length / ctx.config.speed)
            self._drive(ctx, float(ctx.rng.uniform(-math.pi, math.pi)))
            return
        self._keep_heading(ctx)

    def _keep_heading(self, ctx: Context) -> None:
        # walls reflect the actual velocity; adopt it so the heading follows the bounce
        vx, vy = ctx.velocity
        speed = math.hypot(vx, vy)
        if speed > 1e-9:
            self.heading = (vx / speed, vy / speed)
        ctx.set_velocity(ctx.config.speed * self.heading[0], ctx.config.speed * self.heading[1])

    def _tick_free(self, ctx: Context) -> None:
        near = self._loop_robots_sensed(ctx)
        if near:
            self._touch()
            closest = min(near, key=lambda b: b.dist)
            self.key, self._key_since = closest.id, ctx.now
            self._key_at = (closest.dx, closest.dy, ctx.now)
            self._set(ctx, "climbing")
            self._tick_climbing(ctx)
            return
        if self._reach > 0.0:
            self._search_home(ctx)
        elif ctx.rng.random() < self.params.poll / self._wander:
            # A new random heading now and then: between walls a straight run can settle on
            # a periodic path that never meets the loop (the reference's anti-perpendicular
            # wall deviation serves the same end).
            self._drive(ctx, float(ctx.rng.uniform(-math.pi, math.pi)))
        else:
            self._keep_heading(ctx)
        if self.founder:
            self._ask_pair(ctx)

    def _ask_pair(self, ctx: Context) -> None:
        now = ctx.now
        if self.pair is not None and now - self.pair[1] < self.params.retry:
            return
        options = [nb for nb in ctx.sense() if self.refused.get(nb.id, -math.inf) < now]
        if not options:
            self.pair = None
            return
        target = (
            self.pair[0]
            if self.pair is not None and any(nb.id == self.pair[0] for nb in options)
            else min(options, key=lambda b: b.dist).id
        )
        first = self._asked.setdefault(target, now)
        if now - first >= self.params.silence:
            # asked again and again and never answered: it crashed (a live robot answers
            # with an ack or a nack); ask the others from now on
            self.refused[target] = math.inf
            self.dead |= 1 << target
            self.pair = None
            ctx.record("loop_crash_presumed", robot=target, left=-1, right=-1)
            return
        self.pair = (target, now)
        ctx.send(target, PairReq(self.role))

    def _on_pair_req(self, ctx: Context, sender: int, msg: PairReq) -> None:
        if self.state == "free":
            self._join(ctx, sender, sender, msg.role, 0)
            ctx.send(sender, PairAck(self.role))
        elif self.state == "on-loop" and self.left == sender == self.right:
            ctx.send(sender, PairAck(self.role))  # our first ack was lost
        else:
            ctx.send(sender, PairNack())

    # -- climbing -------------------------------------------------------------------------
    def _note_right(self, robot: int, right: int, right_role: int, now: float) -> None:
        seen = self.seen.get(robot)
        if seen is not None:
            b = seen.beacon
            self.seen[robot] = _Seen(
                now, LoopBeacon(
                    b.role, b.left, right, right_role, b.members, b.dead, b.founder, b.reached
                )
            )

    def _tick_climbing(self, ctx: Context) -> None:
        sensed = {nb.id: nb for nb in ctx.sense()}
        key = sensed.get(self.key)
        if key is None:
            if self.request is None and not self._chase_key(ctx):  # lost it: wander again
                self.key = -1
                self._set(ctx, "free")
                self._keep_heading(ctx)
            return
        self._key_at = (key.dx, key.dy, ctx.now)
        seen = self.seen.get(self.key)
        if seen is not None and ctx.now - max(seen.time, self._key_since) >= self._silence:
            # its body is here but it has stopped beaconing (and answering): it crashed;
            # wander again. (Silent since we took it as our key: the beacon we hold may be
            # one heard long ago, further round the loop; at 100 robots a climber that took
            # such keys presumed one after another crashed at once and never joined.)
            ctx.record("loop_key_lost", key=self.key)
            self.key = -1
            self.request = None
            self._set(ctx, "free")
            self._keep_heading(ctx)
            return
        self._touch()
        vx, vy = orbit_velocity(key.dx, key.dy, self.params.spacing, ctx.config.speed)
        ctx.set_velocity(vx, vy)
        if self.request is not None:
            k, right, sent = self.request
            if ctx.now - sent >= self.params.retry:  # no answer yet: ask again, same slot
                self.request = (k, right, ctx.now)
                ctx.send(k, InsertReq(self.role, right))
            return
        if seen is None or seen.time < ctx.now - self.params.fresh:
            return
        b = seen.beacon
        nxt = sensed.get(b.right)
        if nxt is None:
            return
        if b.left == b.right:  # a 2-robot loop: insert only from the side a CCW orbit reaches
            if cross(-key.dx, -key.dy, nxt.dx - key.dx, nxt.dy - key.dy) <= self.params.side_margin:
                return
        if between(b.role, self.role, b.right_role, self.n):
            if self.params.insert_beside and not beside_gap(
                key.dx, key.dy, nxt.dx, nxt.dy, 0.0, 0.0, self.params.side_margin
            ):
                return  # our slot: orbit on until we are beside it, outside the loop
            # where both future neighbours are now, in case they are out of range at the join
            self._last_rel[self.key] = (0.5 * key.dx, 0.5 * key.dy)
            self._last_rel[b.right] = (0.5 * nxt.dx, 0.5 * nxt.dy)
            self.request = (self.key, b.right, ctx.now)
            ctx.send(self.key, InsertReq(self.role, b.right))
        elif b.right in self.seen:
            self.key = b.right  # climb on, at once
            self._key_since = ctx.now
            self._key_at = (nxt.dx, nxt.dy, ctx.now)
        else:
            return

    def _chase_key(self, ctx: Context) -> bool:
        """Our key drove out of sensing range (the robots of a growing loop move at full
        speed, as fast as a climber orbiting them): head for where we last sensed it, for
        up to ``lost_pair`` seconds; False once there (it is not) or out of time. At 100
        robots gathered in the middle of a mission's arena, climbers lost their keys every
        few seconds, wandered off and started their climb again from the closest robot."""
        if self._key_at is None:
            return False
        x, y, since = self._key_at
        if ctx.now - since > self.params.lost_pair:
            return False
        vx, vy, x, y = seek_remembered(x, y, ctx.config.speed, ctx.config.control_period)
        if vx == 0.0 and vy == 0.0:
            return False
        self._key_at = (x, y, since)
        ctx.set_velocity(vx, vy)
        return True

    def _on_insert_ack(self, ctx: Context, sender: int, msg: InsertAck) -> None:
        if self.state in ("climbing", "free", "dormant"):
            members = self.seen[sender].beacon.members if sender in self.seen else 0
            self._join(ctx, sender, msg.right, msg.right_role, members)
            # Our new right neighbour still has the key as its left. We tell it, not the key:
            # we sensed it a moment ago, while the key may already be out of its range.
            self.set_left, self._bridge_set = (msg.right, sender), False
            ctx.send(msg.right, SetLeft(ctx.id, sender))
            ctx.set_timer("loop:setleft", self.params.rto)

    def _unpair(self, ctx: Context, partner: int) -> None:
        """Leave a 2-robot loop with ``partner`` and wander again."""
        if self.state != "on-loop" or not (self.left == self.right == partner):
            return
        if self.inserted or self.set_left is not None:
            return  # someone already climbed in: the loop is real
        ctx.unlink(partner)
        ctx.record("loop_unpair", partner=partner)
        self.left = self.right = self.right_role = -1
        self.members = 0
        self._set(ctx, "free")
        self._drive(ctx, float(ctx.rng.uniform(-math.pi, math.pi)))

    # -- on the loop ----------------------------------------------------------------------
    def _beacon(self, ctx: Context) -> None:
        self._last_beacon = ctx.now
        ctx.broadcast(
            LoopBeacon(
                self.role,
                self.left,
                self.right,
                self.right_role,
                self.members,
                self.dead,
                self._founder,
                self.reached,
                self.walls,
            )
        )

    def _on_beacon(self, ctx: Context, sender: int, msg: LoopBeacon) -> None:
        self.seen[sender] = _Seen(ctx.now, msg)
        if self.founder and msg.left == msg.right == ctx.id:
            if self.state == "free":  # its beacon overtook its PairAck
                self._join(ctx, sender, sender, msg.role, 0)
            elif self.state == "on-loop" and sender not in (self.left, self.right):
                ctx.send(sender, PairCancel())  # it thinks it pairs with us: cancel was lost
        if self.state == "on-loop":
            self.members |= msg.members
            self.reached |= msg.reached
            if msg.walls != self.walls:
                self.walls = tuple(map(max, self.walls, msg.walls))  # type: ignore[assignment]
        if msg.dead & ~self.dead:
            self.dead |= msg.dead

    def _tick_loop(self, ctx: Context) -> None:
        if ctx.now - self._last_beacon >= self.params.beacon_period:
            self._beacon(ctx)
        if self._watch_neighbours(ctx) and self.state != "on-loop":
            return
        if self.bridging is not None:
            self._rest(ctx, False)
            if not self._seek_body(ctx, self.bridging, self.left):
                ctx.set_velocity(0.0, 0.0)
            return
        if self.dead >> self.left & 1 and self.left != self.right:
            # our left crashed and nobody has closed the gap yet: go to its body too, where
            # the robot that will take its place (bridging, or inserted before the crash and
            # still owing us its SetLeft) is heading; out of sight, steer as usual
            self._rest(ctx, False)
            if self._seek_body(ctx, self.left, self.right):
                return
        self._rest(ctx, self._steer_loop(ctx))

    # -- crash repair ---------------------------------------------------------------------
    def _watch_neighbours(self, ctx: Context) -> bool:
        """Presume a silent neighbour crashed and close the loop around it; True if one was."""
        now = ctx.now
        limit = self._silence
        for j in (self.right, self.left):
            if self.dead >> j & 1:
                if j == self.right and self.bridging is None and j != self.left:
                    # presumed crashed by its other neighbour (the beacons said so): it is
                    # ours to bridge, at once
                    self._presume_crashed(ctx, j, (0.0, 0.0))
                    return True
                continue  # ours to wait for: the left side bridges
            seen = self.seen.get(j)
            last = max(seen.time if seen is not None else -math.inf, self._nb_since.get(j, now))
            if now - last < limit:
                if self._in_range:
                    self._in_range.pop(j, None)
                continue
            # Silent: a crash only if its body has stayed right here, within radio range,
            # for ``silence`` seconds more (a live robot there would have been heard; one
            # that was out of range and has just come back may not have beaconed yet). An
            # out-of-range neighbour is being sought.
            reach = ctx.config.comm_range
            body = ctx.sense_robot(j)
            if body is None or body.dist > reach:
                self._in_range.pop(j, None)
                continue
            if now - self._in_range.setdefault(j, now) < self.params.silence:
                continue
            del self._in_range[j]
            self._presume_crashed(ctx, j, (body.dx, body.dy))
            return True
        return False

    def _presume_crashed(self, ctx: Context, j: int, rel: tuple[float, float]) -> None:
        self.dead |= 1 << j
        self.refused[j] = math.inf
        ctx.record("loop_crash_presumed", robot=j, left=self.left, right=self.right)
        if self.left == self.right == j:  # our pair partner: the pair is gone
            self.inserted.clear()
            self.set_left = None
            ctx.cancel_timer("loop:setleft")
            self._unpair(ctx, j)
            return
        if j != self.right:
            return  # the left side of the gap closes it: we wait for its LoopBridge
        # We go to the crashed robot's body (its right neighbour is one spacing beyond it,
        # so within radio range there) and ask whoever has it as its left to take us.
        self.bridging = j
        self._candidates = {}
        self.set_left = None
        ctx.cancel_timer("loop:setleft")
        self.inserted = {c: v for c, v in self.inserted.items() if v[0] != j}
        ctx.broadcast(LoopBridge(j))
        ctx.set_timer("loop:bridge", self.params.rto)

    def _take_over(self, ctx: Context, dead: int) -> None:
        """Our left neighbour ``dead`` crashed: if it was the founder, count the loop."""
        seen = self.seen.get(dead)
        if self._founder or seen is None or not seen.beacon.founder:
            return
        # the done wave's renumbering then starts here, so the roles stay in loop order
        self._founder = True
        ctx.record("loop_founder_takeover", dead=dead)
        if not ctx.has_timer("loop:count"):
            ctx.set_timer("loop:count", self.params.count_every)

    def _on_bridge(self, ctx: Context, sender: int, msg: LoopBridge | LoopBridgeAck) -> None:
        if isinstance(msg, LoopBridgeAck):
            if self.bridging == msg.dead and self.state == "on-loop":
                self._candidates.setdefault(sender, (msg.role, ctx.now))
                self._choose_bridge(ctx)
            return
        self.dead |= 1 << msg.dead
        if self.state in ("on-loop", "done") and self.left == msg.dead:
            ctx.send(sender, LoopBridgeAck(msg.dead, self.role))

    def _choose_bridge(self, ctx: Context) -> None:
        """Pick the robot right of the gap among those that answered our LoopBridge.

        Two robots may both still have the crashed one as their left (one of them waits for
        a ``SetLeft`` of a robot inserted in between): the one the crashed robot last
        beaconed as its right is taken at once; otherwise the first to answer, after a
        second for others to answer.
        """
        dead, cands = self.bridging, self._candidates
        if dead is None or not cands:
            return
        seen = self.seen.get(dead)
        named = seen.beacon.right if seen is not None else -1
        if named in cands:
            chosen = named
        else:
            chosen = min(cands, key=lambda c: (cands[c][1], c))
            if ctx.now - cands[chosen][1] < 1.0:
                return
        ctx.cancel_timer("loop:bridge")
        ctx.unlink(dead)
        self.bridging = None
        self._candidates = {}
        self.right, self.right_role = chosen, cands[chosen][0]
        ctx.link(chosen)
        self.members |= 1 << chosen
        self._nb_since[chosen] = ctx.now
        self.set_left, self._bridge_set = (chosen, dead), True
        ctx.send(chosen, SetLeft(ctx.id, dead, True))
        ctx.set_timer("loop:setleft", self.params.rto)
        ctx.record("loop_bridge", dead=dead, right=chosen)

    def _seek_body(self, ctx: Context, dead: int, other: int) -> bool:
        """Drive to the crashed neighbour's body (dead-reckoning our other neighbour);
        False if the body is out of sight."""
        body = next((nb for nb in ctx.sense() if nb.id == dead), None)
        if body is None:
            return False
        if body.dist < 0.1 * self.params.spacing:
            ctx.set_velocity(0.0, 0.0)
            return True
        s = ctx.config.speed / body.dist
        vx, vy = s * body.dx, s * body.dy
        ctx.set_velocity(vx, vy)
        # dead reckoning: the midpoint last shared with the other neighbour moves the other
        # way, so that it is sought where it is once out of range
        if other in self._last_rel:
            dt = ctx.config.control_period
            x, y = self._last_rel[other]
            self._last_rel[other] = (x - vx * dt, y - vy * dt)
        return True

    def _rest(self, ctx: Context, resting: bool) -> None:
        # A loop robot at rest looks around every rest_poll seconds instead of every tick:
        # most of a growing loop is at rest at any time, and ticks are most of the cost.
        if resting:
            ctx.pause_ticks()
            if not ctx.has_timer("loop:rest"):
                ctx.set_timer("loop:rest", self.params.rest_poll)
        else:
            ctx.cancel_timer("loop:rest")
            ctx.resume_ticks()

    def _steer_loop(self, ctx: Context) -> bool:
        """Keep the spacing (SMA); return whether the robot stands still in the dead zone."""
        sensed = {}  # only the two neighbours matter: asked for by id, not searched for
        for j in (self.left, self.right):
            nb = ctx.sense_robot(j)
            if nb is not None:
                sensed[j] = (nb.dx, nb.dy)
                # remember the midpoint: a lost neighbour (sensing is symmetric) heads for
                # the same point, so the two meet again
                self._last_rel[j] = (0.5 * nb.dx, 0.5 * nb.dy)
        p = self.params
        if self.left not in sensed or self.right not in sensed:
            # a neighbour out of range: head for the midpoint last shared with it
            missing = self.left if self.left not in sensed else self.right
            if self.left == self.right and ctx.now - self._seen_partner > p.lost_pair:
                self._unpair(ctx, missing)  # a lone pair member: the pair is gone
                return False
            x, y = self._last_rel.get(missing, (0.0, 0.0))
            vx, vy, x, y = seek_remembered(x, y, ctx.config.speed, ctx.config.control_period)
            self._last_rel[missing] = (x, y)
            ctx.set_velocity(vx, vy)
            return False
        lx, ly = sensed[self.left]
        self._seen_partner = ctx.now
        if self.left == self.right:  # 2-robot loop: hold the spacing, dead zone 0.1
            d = math.hypot(lx, ly)
            if abs(d - p.spacing) < p.dead_zone:
                ctx.set_velocity(0.0, 0.0)
                return True
            s = math.copysign(ctx.config.speed, d - p.spacing) / d
            ctx.set_velocity(s * lx, s * ly)
            return False
        rx, ry = sensed[self.right]
        size = max(3, self.members.bit_count())
        fb = sma_feedback(lx, ly, rx, ry, circle_angle(size), p.spacing, p.k_lin, p.k_bend)
        fx, fy = fb.fx, fb.fy
        crowded = min(math.hypot(lx, ly), math.hypot(rx, ry)) <= p.crowd * p.spacing
        if crowded and p.expand > 0.0:  # make room (see ``LoopFormationParams.expand``)
            ox, oy = crowding_push(lx, ly, rx, ry, p.spacing, p.expand)
            fx, fy = fx + ox, fy + oy
        # Keep the loop off the walls: a climber orbits a loop robot at the spacing, and a
        # wall closer than that would pin it (the reference lets robots leave the world).
        walls = ctx.sense_walls()
        for wall in walls:
            push = p.wall_gain * (ctx.config.sensing_range - wall.dist)
            fx, fy = fx + push * wall.nx, fy + push * wall.ny
        dx = dy = 0.0
        if p.drift > 0.0 and not self.dead:
            # (not while a crash is known: its repair drives to the crashed body, which a
            # drifting loop would leave behind)
            dx, dy = self._drift(ctx.now, walls if crowded else ())
        mag = math.hypot(fx, fy)
        if (0.5 * mag < p.dead_zone and not crowded) or mag < 1e-12:
            ctx.set_velocity(dx, dy)
            return True
        # the fixed step of the reference, as a speed (plus the drift, within the speed)
        speed = ctx.config.speed
        vx, vy = speed * fx / mag + dx, speed * fy / mag + dy
        v = math.hypot(vx, vy)
        if v > speed:
            vx, vy = vx * speed / v, vy * speed / v
        ctx.set_velocity(vx, vy)
        return False

    def _drift(self, now: float, walls: Any) -> tuple[float, float]:
        """Stamp the walls we are pressed against; the drift away from those touched lately."""
        if walls:
            stamps = list(self.walls)
            for wall in walls:
                stamps[_wall_index(wall.nx, wall.ny)] = now
            self.walls = tuple(stamps)  # type: ignore[assignment]
        p = self.params
        since = now - p.drift_hold
        drift = max(p.drift, self._growth_drift(now))
        dx = dy = 0.0
        for k, stamp in enumerate(self.walls):
            if stamp >= since:
                nx, ny = _WALL_NORMALS[k]
                dx, dy = dx + drift * nx, dy + drift * ny
        return dx, dy

    def _growth_drift(self, now: float) -> float:
        """The drift that keeps up with the loop's growth (see ``drift_follow``): the rate at
        which a round loop's radius grows, from our membership count over the last
        ``drift_hold`` seconds, times ``drift_follow``."""
        p = self.params
        if p.drift_follow <= 0.0:
            return 0.0
        mark = self._growth_mark
        if mark is None or now - mark[0] >= p.drift_hold:
            count = self.members.bit_count()
            if mark is not None:
                self._growth_rate = (count - mark[1]) / (now - mark[0])
            self._growth_mark = (now, count)
        return p.drift_follow * self._growth_rate * p.spacing / (2.0 * math.pi)

    def _on_insert_req(self, ctx: Context, sender: int, msg: InsertReq) -> None:
        self.reached |= 1 << sender
        if sender in self.inserted:  # our ack was lost: repeat it
            right, right_role = self.inserted[sender]
            ctx.send(sender, InsertAck(right, right_role))
            return
        if self.state != "on-loop" or self.finished:
            return
        if msg.right != self.right or self.set_left is not None or self.bridging is not None:
            ctx.send(sender, InsertNack(self.right, self.right_role))
            return
        self.requests[sender] = (msg.role, msg.right)
        if not ctx.has_timer("loop:arbitrate"):
            ctx.set_timer("loop:arbitrate", ctx.config.control_period)

    def _arbitrate(self, ctx: Context) -> None:
        requests, self.requests = self.requests, {}
        valid = {
            c: r
            for c, (r, right) in requests.items()
            if right == self.right
            and between(self.role, r, self.right_role, self.n)
            and self._beside(ctx, c)
        }
        winner = None
        if valid and self.set_left is None and self.state == "on-loop":
            winner = min(valid, key=lambda c: (slot_offset(valid[c], self.role, self.n), c))
            old, old_role = self.right, self.right_role
            self.inserted[winner] = (old, old_role)
            if old != self.left:
                ctx.unlink(old)
            self.right, self.right_role = winner, valid[winner]
            self._nb_since[winner] = ctx.now
            self.members |= 1 << winner
            ctx.link(winner)
            ctx.send(winner, InsertAck(old, old_role))
            ctx.record("loop_insert", climber=winner, role=valid[winner], right=old)
        for c in requests:
            if c != winner:
                ctx.send(c, InsertNack(self.right, self.right_role))

    def _beside(self, ctx: Context, climber: int) -> bool:
        """Whether a climber asking for our right slot is still beside it, as we sense it now
        (it asked from there, but orbits on while the request travels and waits for our
        arbitration). A right neighbour out of our sensing range leaves the climber's own
        test standing: the climber sensed both of us, and the wide gap is what it fills."""
        if not self.params.insert_beside:
            return True
        c = ctx.sense_robot(climber)
        if c is None:
            return False
        nx = ctx.sense_robot(self.right)
        if nx is None:
            return True
        return beside_gap(0.0, 0.0, nx.dx, nx.dy, c.dx, c.dy, self.params.side_margin)

    def _on_set_left(self, ctx: Context, sender: int, msg: SetLeft) -> None:
        if self.left == msg.left:
            ctx.send(sender, SetLeftAck(msg.left))
        elif self.left == msg.old and self.state in ("on-loop", "done"):
            if self.left != self.right:
                ctx.unlink(self.left)
            # the newcomer climbed in next to the old left: until we sense it, look for it
            # where we last saw the old left
            if msg.left not in self._last_rel and msg.old in self._last_rel:
                self._last_rel[msg.left] = self._last_rel[msg.old]
            self.left = msg.left
            self._nb_since[msg.left] = ctx.now
            self.members |= 1 << msg.left
            ctx.link(msg.left)
            ctx.send(sender, SetLeftAck(msg.left))
            if msg.bridge:
                # the loop is closed around our crashed left: if it founded the loop, we
                # take over (only the one robot bridged to does, so there is one founder)
                self.dead |= 1 << msg.old
                self._take_over(ctx, msg.old)
        # otherwise an earlier SetLeft has not arrived yet: no ack, the sender repeats

    # -- ending ---------------------------------------------------------------------------
    def _count(self, ctx: Context) -> None:
        if self.formed_at is not None or self.finished:
            return
        # One counting wave at a time: a new wave would make the founder ignore the old one
        # when it comes back, and around a long loop no wave would ever be read. A wave
        # that has not come back after a generous time is given up for a new one.
        outstanding = self._wave_out is not None and ctx.now - self._wave_out < self._wave_limit
        if self.state == "on-loop":
            self._presume_absent(ctx)
        if (
            self.state == "on-loop"
            and (self.members | self.dead).bit_count() >= self.n
            and self.relay.pending is None
            and not outstanding
        ):
            self._wave_out = ctx.now
            self.relay.start(ctx, self.right, "count")
        ctx.set_timer("loop:count", self.params.count_every)

    def _presume_absent(self, ctx: Context) -> None:
        # The founder's growth clock: the robots it has counted (members or presumed
        # crashed). A robot that crashed before it joined is never heard by the loop; once
        # the loop has not grown for ``absent`` seconds, the founder presumes the robots it
        # never counted crashed, and its next counting wave can close the loop without them.
        counted = self.members | self.dead
        # a robot that has just reached the loop (a climber asking for its slot, told in
        # the beacons) is alive: the wait starts again (at 100 robots one was presumed
        # crashed 0.1 s before it joined, and the loop closed without it)
        clock = counted | self.reached
        if clock != self._grown[0]:
            self._grown = (clock, ctx.now)
            return
        if counted.bit_count() >= self.n or ctx.now - self._grown[1] < self._absent:
            return
        missing = ((1 << self.n) - 1) & ~counted
        self.dead |= missing
        ids = [i for i in range(self.n) if missing >> i & 1]
        ctx.record("loop_absent_presumed", robots=ids)

    def _consistent(self, sender: int) -> bool:
        return (
            sender == self.left
            and self.set_left is None
            and not self.requests
            and self.bridging is None
        )

    def _on_token(self, ctx: Context, sender: int, token: RingToken) -> None:
        if token.origin == ctx.id:
            self._wave_out = None
            if (
                token.kind == "count"
                and token.ok
                and self._consistent(sender)
                and token.hops + 1 == self.n - self.dead.bit_count()
                and self.formed_at is None
            ):
                self.formed_at = ctx.now
                ctx.record("loop_formed_detected", hops=token.hops)
                ctx.set_timer("loop:grace", self.params.grace)
            return
        if token.kind == "count":
            ok = token.ok and self._consistent(sender) and self.state == "on-loop"
            self.relay.forward(
                ctx,
                self.right,
                RingToken(token.channel, token.origin, token.wave, token.kind, token.hops, 0.0, ok),
            )
        elif token.kind == "done":
            if self.state != "done" and token.value >= 1:
                self.new_role, self.size = token.hops, int(token.value)
            # The initiator has stopped (in a mission it has moved on and no longer acks this
            # stage's tokens), so the wave ends at its left neighbour.
            if self.right != token.origin:
                self.relay.forward(ctx, self.right, token)
            self._switch_done(ctx)

    def _switch_done(self, ctx: Context) -> None:
        if self.state == "done":
            return
        self._set(ctx, "done")
        ctx.set_velocity(0.0, 0.0)
        ctx.record("loop_done", role=self.role, left=self.left, right=self.right)
        if self.on_done is not None:
            self.on_done(ctx, self.left, self.right)


class LoopFormationProtocol(StageProtocol):
    """Loop formation as a whole protocol (the robot's role is given at start).

    Parameters
    ----------
    role : int
    robots : int
    params : LoopFormationParams, optional
    """

    def __init__(self, role: int, robots: int, params: LoopFormationParams | None = None) -> None:
        self.stage = LoopFormer(role, robots, params, on_done=self._done)

    def _done(self, ctx: Context, left: int, right: int) -> None:
        ctx.pause_ticks()


def absent_wait(params: LoopFormationParams, config: SwarmConfig, robots: int) -> float:
    """How long a loop that has not grown is waited for before its founder presumes the
    robots it never counted crashed: ``absent`` or, if longer, ``absent_factor`` times what
    the last robot may legitimately need, finding the loop (a robot moving straight sweeps
    a swath as wide as the loop's circle plus twice the sensing range, so it covers the
    arena in ``area / (speed * width)``) and climbing round all of it (``length / speed``).
    Every term is a design parameter the robots are built with."""
    length = robots * params.spacing
    width = 2.0 * config.sensing_range + length / math.pi
    area = config.arena[0] * config.arena[1]
    need = area / (config.speed * width) + length / config.speed
    return max(params.absent, params.absent_factor * need)
