"""Loop reshaping (the reference's demo_1 and demo_2 last stage): steer a loop to a target shape.

Every loop robot knows its left and right neighbours (ids), its role and the target shape's
interior angles (design knowledge: the shape catalogue). Each control tick it senses its two
neighbours' relative positions and moves along the proportional SMA feedback
(:func:`protocols.rules.loop_geometry.sma_feedback`), ``v = gain * fb`` (0.5 = the reference's
0.05 per 0.1 s), capped at the robot's speed.

Phases, all switched by waves around the loop (:mod:`protocols.blocks.ring`) started by the robot
holding role 0:

1. ``stretch`` (optional; demo_2's guard against tangles): every robot steers to the circle
   angle pi - 2*pi/N. A wave gathers the largest error seen by any robot since the previous
   wave; once it is below ``stretch_tolerance * (pi - 2*pi/N)`` the next wave announces
   ``reshape``.
2. ``reshape``: every robot steers to its role's target angle. Once a wave reports that
   every robot's error stayed below ``detect`` since its previous visit, the next wave
   announces ``done``.
3. ``done``: on the ``done`` token each robot stops, records ``reshape_done`` and pauses
   its ticks.

The gathered error is the *maximum since the last visit*, not a single sample, so a robot
that moved out of tolerance between two waves is never missed.

Crash repair (crash-stop faults). A robot whose wave hop to its right neighbour has gone
unacknowledged for ``silence`` seconds while it senses that neighbour's body within radio
range presumes it crashed. It moves to the body and broadcasts :class:`Bridge` until the
robot that had the crashed one as its left answers (:class:`BridgeAck`); the two are then
neighbours, and the held token goes on. When a wave comes back having visited fewer robots
than the initiator's loop size, the initiator sends a ``resize`` wave carrying the new size:
every robot takes its position right of the initiator as its role and the shape for that many
robots as its targets (``resize``). If the crashed robot was the initiator, its right
neighbour (which learns it from its role) takes over and counts the loop first (``size``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from protocols.base import Context
from protocols.blocks.ring import RingAck, RingRelay, RingToken
from protocols.blocks.stage import StageProtocol
from protocols.reshape.messages import Bridge, BridgeAck
from protocols.rules.loop_geometry import circle_angle, seek_remembered, sma_feedback, wrap
from swarm_des.validate import check_fields, fail, pair

__all__ = ["LoopReshaper", "ReshapeParams", "ReshapeProtocol", "PHASES"]

#: Phases in order; a wave of a later phase switches every robot it reaches.
PHASES = ("stretch", "reshape", "done")


@dataclass(frozen=True, kw_only=True)
class ReshapeParams:
    """Parameters of loop reshaping.

    The reference's demos use k_lin 1.0, k_bend 0.8 and ``c / T`` = 0.5, with
    global positions. Here a robot senses its neighbours only within 0.65, and with the
    reference constants the sides stretch to 0.87 while a circle folds into K or a hand, so
    the defaults are stiffer springs, a side guard and a higher gain; in lock-step trials
    (11 shapes x 4 random loops, N=30) they kept every side below 0.63 and converged in a
    median of 27 s (max 51 s) of simulated time.

    Attributes
    ----------
    spacing : float
        Desired side D (0.52).
    gain : float
        Velocity per unit of feedback (the reference's ``c / T`` is 0.5).
    k_lin, k_bend : float
        SMA spring constants (reference 1.0, 0.8).
    guard : (float, float) or None
        Side guard of :func:`protocols.rules.loop_geometry.sma_feedback` (None: off).
    threshold : float
        The stage's goal: largest angle error below this (0.1 rad).
    detect : float
        Error below which robots declare the goal reached; below ``threshold`` so that the
        small motion while the ``done`` wave travels cannot push an angle over it.
    stretch : bool
        Run the stretch phase first.
    stretch_tolerance : float
        Stretch ends when every error to the circle angle is below this fraction of it.
    wave_gap : float
        Pause of the initiator between two waves (seconds).
    rto : float
        Retransmission time-out of one wave hop (seconds).
    wall_gain, wall_margin : float
        Robots closer to a wall than ``wall_margin`` are pushed off it with this gain (0:
        off), so that the walls do not hold a loop formed in a corner. The margin is small:
        a strong push over a wide band would squeeze the loop instead.
    side_tolerance : float
        The stage also waits until every side is within this fraction of the spacing (0:
        angles only, as the reference), so the shape has its size as well as its angles.
    silence : float
        A right neighbour that has not acknowledged a wave hop for this long, while its
        body is sensed within radio range, is presumed crashed.
    """

    spacing: float = 0.52
    gain: float = 1.5
    k_lin: float = 3.0
    k_bend: float = 1.6
    guard: tuple[float, float] | None = (0.55, 0.62)
    threshold: float = 0.1
    detect: float = 0.08
    stretch: bool = True
    stretch_tolerance: float = 0.1
    wave_gap: float = 0.25
    rto: float = 0.1
    wall_gain: float = 2.0
    wall_margin: float = 0.25
    side_tolerance: float = 0.1
    silence: float = 2.0

    def __post_init__(self) -> None:
        check_fields(
            self,
            positive=(
                "spacing", "gain", "threshold", "detect", "stretch_tolerance", "wave_gap", "rto",
                "side_tolerance", "silence",
            ),
            non_negative=("k_lin", "k_bend", "wall_gain", "wall_margin"),
            flags=("stretch",),
            custom=("guard",),
        )  # fmt: skip
        if self.guard is not None:
            start, end = pair("ReshapeParams", "guard", self.guard)
            if not 0.0 < start < end:
                rule = "None or (start, end) with 0 < start < end"
                raise fail("ReshapeParams", "guard", rule, self.guard)


class LoopReshaper:
    """One robot's reshaping stage; usable alone or inside a mission.

    Parameters
    ----------
    left, right : int
        Ids of the loop neighbours.
    role : int
        This robot's role (its node of the target shape).
    targets : sequence of float
        The target interior angle of every role.
    params : ReshapeParams
    on_done : callable, optional
        ``on_done(ctx)`` when this robot has learnt that reshaping is over (after it
        stopped); a mission starts its next stage here.
    channel : str
        Wave channel name (distinct per stage in a mission).
    resize : callable, optional
        ``resize(m)``: the target angles for a loop of ``m`` robots (after crashes); without
        it a loop that lost robots keeps its targets.
    """

    def __init__(
        self,
        left: int,
        right: int,
        role: int,
        targets: Sequence[float],
        params: ReshapeParams | None = None,
        *,
        on_done: Callable[[Context], None] | None = None,
        channel: str = "reshape",
        resize: Callable[[int], Sequence[float]] | None = None,
    ) -> None:
        self.left, self.right, self.role = left, right, role
        self.targets = tuple(float(t) for t in targets)
        self.n = len(self.targets)
        self.params = params or ReshapeParams()
        self.on_done = on_done
        self.relay = RingRelay(channel, self.params.rto)
        self.phase = "stretch" if self.params.stretch else "reshape"
        self.error = math.inf
        self.window: float | None = None  # largest error since the last wave visit
        self.angle = math.nan
        self._last = ((0.0, 0.0), (0.0, 0.0))
        self._wave_due = False
        self.initiator = role == 0
        self.resize = resize
        # crash repair: the crashed right neighbour being bridged, the unacknowledged hop
        # (origin, wave) and since when
        self.bridging: int | None = None
        self._hop: tuple[tuple[int, int], float] | None = None
        self._in_range: float | None = None  # the silent right sensed in range since

    # -- the stage's own state ------------------------------------------------------------
    @property
    def hop_pending(self) -> bool:
        """Whether this robot's last wave hop still waits for its acknowledgement."""
        return self.relay.pending is not None

    @property
    def target(self) -> float:
        """The angle this robot steers to in the current phase."""
        if self.phase == "stretch":
            return circle_angle(self.n)
        return self.targets[self.role]

    @property
    def finished(self) -> bool:
        """Whether this robot has stopped."""
        return self.phase == "done"

    def _phase_tolerance(self, phase: str) -> float:
        if phase == "stretch":
            return self.params.stretch_tolerance * circle_angle(self.n)
        return self.params.detect

    # -- handlers -------------------------------------------------------------------------
    def start(self, ctx: Context) -> None:
        """Begin reshaping: the initiator schedules the first wave."""
        ctx.set_state(f"reshape:{self.phase}")
        ctx.link(self.left)
        ctx.link(self.right)
        if self.initiator:
            ctx.set_timer("reshape:wave", self.params.wave_gap)

    def tick(self, ctx: Context) -> None:
        """Sense both neighbours and move along the SMA feedback."""
        if self.phase == "done":
            return
        if self.bridging is not None:
            self._seek_body(ctx)
            return
        # only the two neighbours matter: asked for by id, not found in a search
        nb_l, nb_r = ctx.sense_robot(self.left), ctx.sense_robot(self.right)
        rel_l = None if nb_l is None else (nb_l.dx, nb_l.dy)
        # (a loop of two has one neighbour on both sides: it counts as the left, as ever)
        rel_r = None if nb_r is None or self.right == self.left else (nb_r.dx, nb_r.dy)
        if rel_l is None or rel_r is None:
            self._lost(ctx, rel_l, rel_r)
            return
        # remember the midpoints: a lost neighbour (sensing is symmetric) heads for the same
        # point, so the two meet again
        self._last = ((0.5 * rel_l[0], 0.5 * rel_l[1]), (0.5 * rel_r[0], 0.5 * rel_r[1]))
        p = self.params
        fb = sma_feedback(*rel_l, *rel_r, self.target, p.spacing, p.k_lin, p.k_bend, p.guard)
        self.angle = fb.angle
        self.error = abs(wrap(fb.angle - self.target))
        gauge = self.error
        if self.phase == "reshape" and p.side_tolerance > 0:
            # the sides count too, scaled so that side_tolerance weighs like detect
            side = max(abs(math.hypot(*rel_l) - p.spacing), abs(math.hypot(*rel_r) - p.spacing))
            gauge = max(gauge, p.detect * side / (p.side_tolerance * p.spacing))
        self.window = gauge if self.window is None else max(self.window, gauge)
        fx, fy = fb.fx, fb.fy
        if p.wall_gain:
            # walls would squeeze a loop formed in a corner; push it off them instead
            for wall in ctx.sense_walls():
                if wall.dist < p.wall_margin:
                    push = p.wall_gain * (p.wall_margin - wall.dist)
                    fx, fy = fx + push * wall.nx, fy + push * wall.ny
        ctx.set_velocity(p.gain * fx, p.gain * fy)

    def _lost(self, ctx: Context, rel_l: Any, rel_r: Any) -> None:
        # A neighbour out of sensing range: go to the midpoint last shared with it (dead
        # reckoning)
        # and count the robot as unconverged, so that no wave can end the stage meanwhile.
        self.error = math.inf
        self.window = math.inf
        last_l, last_r = self._last
        if rel_l is None:
            vx, vy, *last_l = seek_remembered(*last_l, ctx.config.speed, ctx.config.control_period)
        else:
            vx, vy, *last_r = seek_remembered(*last_r, ctx.config.speed, ctx.config.control_period)
        self._last = (tuple(last_l), tuple(last_r))
        ctx.set_velocity(vx, vy)

    def message(self, ctx: Context, sender: int, msg: Any) -> bool:
        """Handle a wave token or ack; return whether the message belonged to this stage."""
        if isinstance(msg, Bridge | BridgeAck):
            self._on_bridge(ctx, sender, msg)
            return True
        if not isinstance(msg, RingToken | RingAck) or msg.channel != self.relay.channel:
            return False
        token = self.relay.receive(ctx, sender, msg)
        if token is None:
            return True
        if token.origin == ctx.id:
            self._wave_back(ctx, token)
        else:
            self._visit(ctx, token)
        return True

    def timer(self, ctx: Context, name: str, data: Any) -> bool:
        """Handle this stage's timers; return whether ``name`` was one of them."""
        if name == self.relay.timer_name:
            if self.bridging is None and not self._right_crashed(ctx):
                self.relay.retransmit(ctx, self.right)
            return True
        if name == "reshape:bridge":
            if self.bridging is not None and self.phase != "done":
                ctx.broadcast(Bridge(self.bridging))
                ctx.set_timer("reshape:bridge", self.params.rto)
            return True
        if name == "reshape:wave":
            self._start_wave(ctx)
            return True
        return False

    # -- crash repair ---------------------------------------------------------------------
    def _right_crashed(self, ctx: Context) -> bool:
        """Presume the right neighbour crashed if it has not acknowledged our hop for long."""
        pending = self.relay.pending
        if pending is None:
            self._hop = None
            return False
        key = (pending.origin, pending.wave)
        if self._hop is None or self._hop[0] != key:
            self._hop = (key, ctx.now - self.params.rto)  # first sent one time-out ago
            self._in_range = None
            return False
        if ctx.now - self._hop[1] < self.params.silence:
            return False
        reach = ctx.config.comm_range
        nb = ctx.sense_robot(self.right)
        if nb is None or nb.dist > reach:
            self._in_range = None
            return False  # out of range, not silent: it is being sought
        # in range: give it one more second (ten retransmissions) to answer, in case it has
        # only just come back into range
        if self._in_range is None:
            self._in_range = ctx.now
        if ctx.now - self._in_range < 1.0:
            return False
        self._in_range = None
        dead = self.right
        ctx.record("reshape_crash_presumed", robot=dead, role=self.role)
        self.bridging = dead
        self._hop = None
        ctx.broadcast(Bridge(dead))
        ctx.set_timer("reshape:bridge", self.params.rto)
        return True

    def _seek_body(self, ctx: Context) -> None:
        # Go to the crashed robot's body: the robot right of it is one spacing beyond, so
        # within radio range of it; our Bridge broadcasts reach it there.
        self.error = self.window = math.inf  # no wave may end the stage meanwhile
        body = ctx.sense_robot(self.bridging)
        if body is None or body.dist < 0.1 * self.params.spacing:
            ctx.set_velocity(0.0, 0.0)
            return
        s = ctx.config.speed / body.dist
        vx, vy = s * body.dx, s * body.dy
        ctx.set_velocity(vx, vy)
        # dead reckoning: the midpoint last shared with the left neighbour moves the other
        # way, so that a left neighbour out of range is sought where it is
        dt = ctx.config.control_period
        (lx, ly), last_r = self._last
        self._last = ((lx - vx * dt, ly - vy * dt), last_r)

    def _on_bridge(self, ctx: Context, sender: int, msg: Bridge | BridgeAck) -> None:
        if isinstance(msg, BridgeAck):
            if self.bridging != msg.dead:
                return
            ctx.cancel_timer("reshape:bridge")
            ctx.unlink(msg.dead)
            self.bridging = None
            self.right = sender
            ctx.link(sender)
            ctx.record("reshape_bridged", dead=msg.dead, right=sender)
            if self.relay.pending is not None:
                self.relay.retransmit(ctx, self.right)  # the held token goes on
            return
        if self.left == sender:
            ctx.send(sender, BridgeAck(msg.dead))  # our first ack was lost
            return
        if self.left != msg.dead or self.phase == "done":
            return
        ctx.unlink(msg.dead)
        self.left = sender
        ctx.link(sender)
        ctx.send(sender, BridgeAck(msg.dead))
        ctx.record("reshape_bridged", dead=msg.dead, left=sender)
        if (self.role - 1) % self.n == 0 and not self.initiator:
            # the crashed robot was the initiator (role 0): take over and count the loop
            self.initiator = True
            self.role = 0
            ctx.record("reshape_takeover", dead=msg.dead)
            self.relay.start(ctx, self.right, "size", 0.0)

    def _resized(self, ctx: Context, role: int, size: int) -> None:
        if self.resize is None or size < 3:
            return
        self.role, self.n = role, size
        self.targets = tuple(float(t) for t in self.resize(size))
        self.window = None
        ctx.record("reshape_resized", role=role, size=size)

    # -- waves ----------------------------------------------------------------------------
    def _fold(self) -> float:
        value = math.inf if self.window is None else self.window
        self.window = None if math.isinf(self.error) else self.error
        return value

    def _switch(self, ctx: Context, phase: str) -> None:
        if PHASES.index(phase) <= PHASES.index(self.phase):
            return
        self.phase = phase
        self.window = None
        ctx.set_state(f"reshape:{phase}")
        ctx.record("reshape_phase", phase=phase, role=self.role)
        if phase == "done":
            ctx.set_velocity(0.0, 0.0)
            ctx.record("reshape_done", role=self.role, error=self.error)

    def _visit(self, ctx: Context, token: RingToken) -> None:
        if self.initiator:
            return  # a token of the initiator we took over from: it ends here
        if token.kind in ("size", "resize"):
            if token.kind == "resize":
                self._resized(ctx, token.hops, int(token.value))
            self.relay.forward(ctx, self.right, token)
            return
        self._switch(ctx, token.kind)
        value = max(token.value, self._fold())
        # The initiator does not wait for its done wave (it has stopped, and in a mission
        # moved on), so that wave ends at the initiator's left neighbour.
        if not (token.kind == "done" and self.right == token.origin):
            self.relay.forward(
                ctx,
                self.right,
                RingToken(
                    token.channel,
                    token.origin,
                    token.wave,
                    token.kind,
                    token.hops,
                    value,
                    token.ok,
                ),
            )
        if self.phase == "done":
            self._finish(ctx)

    def _start_wave(self, ctx: Context) -> None:
        self.relay.start(ctx, self.right, self.phase, self._fold())

    def _wave_back(self, ctx: Context, token: RingToken) -> None:
        if token.kind == "done":
            return
        size = token.hops + 1
        if token.kind == "resize":
            ctx.set_timer("reshape:wave", self.params.wave_gap)
            return
        if self.resize is not None and (token.kind == "size" or size != self.n):
            # the loop lost robots (or we took over and counted it): renumber it, and every
            # robot takes the shape for its new size
            self._resized(ctx, 0, size)
            self.relay.start(ctx, self.right, "resize", float(size))
            return
        if token.kind != self.phase:  # pragma: no cover - only the initiator switches phases
            return
        value = max(token.value, self._fold())  # the initiator's own window since the start
        if value < self._phase_tolerance(token.kind):
            nxt = PHASES[PHASES.index(token.kind) + 1]
            ctx.record("reshape_detected", phase=token.kind, value=value, hops=token.hops)
            self._switch(ctx, nxt)
            self.relay.start(ctx, self.right, nxt, 0.0)
            if nxt == "done":
                self._finish(ctx)
                return
        ctx.set_timer("reshape:wave", self.params.wave_gap)

    def _finish(self, ctx: Context) -> None:
        if self.on_done is not None:
            self.on_done(ctx)


class ReshapeProtocol(StageProtocol):
    """Reshaping as a whole protocol (the ``reshape`` scenario): loop given at start.

    Parameters
    ----------
    left, right, role, targets, params
        As :class:`LoopReshaper`.
    """

    def __init__(
        self,
        left: int,
        right: int,
        role: int,
        targets: Sequence[float],
        params: ReshapeParams | None = None,
    ) -> None:
        self.stage = LoopReshaper(left, right, role, targets, params, on_done=self._done)

    def _done(self, ctx: Context) -> None:
        ctx.pause_ticks()
