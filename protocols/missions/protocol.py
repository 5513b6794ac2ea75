"""Missions: the five formation stages chained in one robot, with robot-detected transitions.

A :class:`MissionRobot` runs one stage at a time, each through a :class:`StageContext` that
namespaces the stage's timers and wraps its messages in a per-stage envelope, so stages that
share message types (the reliable links and echo waves of consensus and role assignment)
never read each other's traffic, and a message that arrives for a later stage is kept until
the robot gets there.

``full`` (demo 1 order)
    1. ``aggregate``: :class:`~protocols.aggregation.protocol.AggregationProtocol` (network);
       done when the robot's own held predicate fires (its group size estimate equalled N for the
       grace period: ``detected_at``).
    2. ``decide``: :class:`~protocols.consensus.protocol.ConsensusRobot` over the shape
       options, on the network the robot senses once everyone has stopped; done at its commit.
    3. ``roles``: :class:`~protocols.roles.protocol.RolesRobot`; done when it learns the
       assignment is final.
    4. ``loop``: :class:`~protocols.loop_formation.protocol.LoopFormer` (climbing); done on the
       wave that ends loop formation.
    5. ``reshape``: :class:`~protocols.reshape.protocol.LoopReshaper` to the decided shape;
       done on its ``done`` wave.

``loop-first`` (demo 2 order; the decision is used, not thrown away as in the reference)
    1. ``aggregate-loop``: :class:`~protocols.aggregation.chain.ChainAggregation` into one
       loop (its left / right keys become the loop neighbours).
    2. ``decide-loop``: :class:`~protocols.consensus.loop.LoopRobot` decision making with the two
       loop neighbours; done at its commit.
    3. ``order``: a wave from robot 0 gives every robot its loop order
       (:class:`~protocols.roles.ring.RingRoles`).
    4. ``roles-loop``: :class:`~protocols.consensus.loop.LoopRobot` shifted role consensus; role
       = (common offset + order) mod N.
    5. ``reshape`` as above, to the decided shape.

    ``loop-first-wave`` replaces 2-4 by the network decision and roles straight from the
    order wave.

Transitions spread like a termination wave: a robot that finishes stage k broadcasts
``Advance(k + 1, decision)``; a robot still in an earlier stage that hears it (or that hears
from a robot already further on, which answers with ``Advance``) finishes its stage with the
information carried (the decision) and follows. This is sound because each stage's own
completion rule implies that the stage is complete for everyone (aggregation: the grow-only
size estimate cannot exceed the true size; consensus and roles: echo waves in which every
robot voted).

Every transition is recorded (``stage_start`` / ``stage_end`` with the robot's time); the
observer records when each stage's global predicate first held (:mod:`protocols.missions.run`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field, make_dataclass
from typing import Any

import numpy as np

from protocols.aggregation.protocol import AggregationParams
from protocols.aggregation.stage import AGGREGATE, AGGREGATE_LOOP
from protocols.base import Context, Protocol, StageSpec
from protocols.blocks.ring import RingAck
from protocols.consensus.protocol import ConsensusParams
from protocols.consensus.stage import DECIDE, DECIDE_LOOP, ROLES_LOOP
from protocols.loop_formation.protocol import LoopFormationParams
from protocols.loop_formation.stage import LOOP
from protocols.reshape.protocol import ReshapeParams
from protocols.reshape.stage import RESHAPE
from protocols.roles.protocol import RolesParams
from protocols.roles.stage import ORDER, RING_ROLES, ROLES, TREE_ROLES
from protocols.roles.tree import TreeRolesParams
from swarm_des.errors import ConfigError
from swarm_des.shapes import interior_angles, resample

__all__ = [
    "FULL",
    "FULL_TREE",
    "LOOP_FIRST",
    "LOOP_FIRST_WAVE",
    "Advance",
    "MissionPlan",
    "MissionRobot",
    "STAGES",
    "StageContext",
    "cycle_stages",
]

#: Stage names of the ``full`` mission, in order.
FULL = ("aggregate", "decide", "roles", "loop", "reshape")
#: The same with the tree role assignment (no N x N views; no crashes).
FULL_TREE = ("aggregate", "decide", "tree-roles", "loop", "reshape")
#: Stage names of the ``loop-first`` mission (demo 2 order), in order: decision making and
#: role assignment on the loop by its two neighbours (the reference's demo_2 loop rules); the
#: ``order`` wave gives every robot its loop order, which the shifted role consensus needs.
LOOP_FIRST = ("aggregate-loop", "decide-loop", "order", "roles-loop", "reshape")
#: The same with the decision on the sensed network and roles straight from the order wave.
LOOP_FIRST_WAVE = ("aggregate-loop", "decide", "ring-roles", "reshape")
#: The registry: every stage a mission plan may name. A new stage is one package with its
#: ``stage.py`` and one entry here.
STAGES: dict[str, StageSpec] = {
    spec.name: spec
    for spec in (
        AGGREGATE,
        AGGREGATE_LOOP,
        DECIDE,
        DECIDE_LOOP,
        ROLES,
        TREE_ROLES,
        ORDER,
        ROLES_LOOP,
        RING_ROLES,
        LOOP,
        RESHAPE,
    )
}


def stage_spec(name: str) -> StageSpec:
    """The registered spec of stage ``name`` (``NAME@k`` for cycle k)."""
    spec = STAGES.get(name.partition("@")[0])
    if spec is None:
        raise ConfigError(
            f"MissionPlan.stages: must name registered stages ({', '.join(STAGES)}); got {name!r}"
        )
    return spec


def cycle_stages(stages: Sequence[str], cycles: int) -> tuple[str, ...]:
    """The stages repeated ``cycles`` times; cycle k > 1 names them ``NAME@k``.

    Examples
    --------
    >>> cycle_stages(("aggregate", "decide"), 2)
    ('aggregate', 'decide', 'aggregate@2', 'decide@2')
    """
    if cycles < 1:
        raise ValueError(f"cycles: must be >= 1; got {cycles}")
    return tuple(stages) + tuple(f"{s}@{c}" for c in range(2, cycles + 1) for s in stages)


@dataclass(frozen=True, slots=True)
class Advance:
    """Stage ``stage`` has begun; ``decision`` is the decided option (-1 before it exists)."""

    stage: int
    decision: int
    offset: int = -1  # the loop role consensus's common offset, once committed


def _envelope(name: str) -> type:
    # One envelope class per stage, so the radio's per-kind counters still say which stage
    # the traffic belongs to.
    label = "".join(part.capitalize() for part in name.replace("@", "-").split("-"))
    return make_dataclass(f"{label}Msg", [("msg", Any)], frozen=True, slots=True)


@dataclass(frozen=True)
class MissionPlan:
    """What every robot is built with: the stages, their parameters, the shape options.

    Attributes
    ----------
    stages : tuple of str
        Stage names in order (:data:`FULL`).
    targets : tuple of tuple of float
        For each shape option, the target interior angle of every role.
    names : tuple of str
        Shape option names (for records).
    seeds : frozenset of int
        Seed robots of aggregation (design parameter, as in the reference).
    settle : float
        Seconds a robot stands still after aggregation before sensing its network.
    outlines : tuple of tuple of (float, float)
        The shape options' nodes (design knowledge, as the targets): a loop that lost
        robots to crashes resamples the decided shape to its size (:meth:`targets_for`).
    """

    targets: tuple[tuple[float, ...], ...]
    names: tuple[str, ...]
    seeds: frozenset[int] = frozenset()
    stages: tuple[str, ...] = FULL
    aggregation: AggregationParams = field(default_factory=AggregationParams)
    consensus: ConsensusParams | None = None
    roles: RolesParams = field(default_factory=RolesParams)
    tree_roles: TreeRolesParams = field(default_factory=TreeRolesParams)
    # the loop stage starts from the gathered network: free robots search around it
    loop: LoopFormationParams = field(default_factory=lambda: LoopFormationParams(home_leash=1.0))
    reshape: ReshapeParams = field(default_factory=ReshapeParams)
    settle: float = 1.0
    outlines: tuple[tuple[tuple[float, float], ...], ...] = field(default=(), compare=False)

    def targets_for(self, option: int, size: int) -> tuple[float, ...]:
        """Target angle of every role of shape ``option`` for a loop of ``size`` robots.

        ``size`` below N (robots crashed) resamples the option's outline to that many nodes,
        which every robot computes alike from the same design data; -1 or N: ``targets``.
        """
        targets = self.targets[option]
        if size < 0 or size == len(targets):
            return targets
        if not self.outlines:
            raise ConfigError(
                f"MissionPlan.outlines: needed to reshape a loop of {size} robots "
                f"(not {len(targets)}); got none"
            )
        return _resampled_angles(self.outlines[option], size)

    def envelopes(self) -> tuple[type, ...]:
        """The envelope class of every stage."""
        return _ENVELOPES.setdefault(self.stages, tuple(_envelope(s) for s in self.stages))


_ENVELOPES: dict[tuple[str, ...], tuple[type, ...]] = {}


@functools.lru_cache(maxsize=64)
def _resampled_angles(outline: tuple[tuple[float, float], ...], size: int) -> tuple[float, ...]:
    # A pure function of design data, cached because every robot of the loop asks it.
    points = resample(np.array(outline, dtype=float), size)
    return tuple(float(a) for a in interior_angles(points))


class StageContext:
    """A robot's context as one stage sees it: own timers, own message envelope.

    Everything else is passed through to the robot's real context. Once :meth:`close` is
    called the stage can no longer move the robot, send, or set timers.
    """

    __slots__ = ("_ctx", "_wrap", "_prefix", "timers", "links", "active", "acks_only")

    def __init__(self, ctx: Context, index: int, wrap: type) -> None:
        self._ctx = ctx
        self._wrap = wrap
        self._prefix = f"{index}:"
        self.timers: set[str] = set()
        self.links: set[int] = set()
        self.active = True
        self.acks_only = False

    id = property(lambda self: self._ctx.id)
    rng = property(lambda self: self._ctx.rng)
    config = property(lambda self: self._ctx.config)
    now = property(lambda self: self._ctx.now)
    period = property(lambda self: self._ctx.period)
    velocity = property(lambda self: self._ctx.velocity)
    state = property(lambda self: self._ctx.state)

    def sense(self) -> Any:
        return self._ctx.sense()

    def sense_robot(self, j: int) -> Any:
        return self._ctx.sense_robot(j)

    def sense_walls(self) -> Any:
        return self._ctx.sense_walls()

    def set_velocity(self, vx: float, vy: float) -> None:
        if self.active:
            self._ctx.set_velocity(vx, vy)

    def send(self, to: int, msg: Any) -> bool:
        if self.active or (self.acks_only and isinstance(msg, RingAck)):
            return self._ctx.send(to, self._wrap(msg))
        return False

    def broadcast(self, msg: Any) -> int:
        return self._ctx.broadcast(self._wrap(msg)) if self.active else 0

    def set_timer(self, name: str, delay: float, data: Any = None) -> Any:
        if self.active:
            self.timers.add(name)
            return self._ctx.set_timer(self._prefix + name, delay, data)
        return None

    def cancel_timer(self, name: str) -> bool:
        self.timers.discard(name)
        return self._ctx.cancel_timer(self._prefix + name)

    def has_timer(self, name: str) -> bool:
        return self._ctx.has_timer(self._prefix + name)

    def record(self, kind: str, **data: Any) -> None:
        self._ctx.record(kind, **data)

    def set_state(self, label: str) -> None:
        if self.active:
            self._ctx.set_state(label)

    def link(self, other: int) -> None:
        if self.active:
            self.links.add(other)
            self._ctx.link(other)

    def unlink(self, other: int) -> None:
        self.links.discard(other)
        self._ctx.unlink(other)

    def pause_ticks(self) -> None:
        if self.active:
            self._ctx.pause_ticks()

    def resume_ticks(self) -> None:
        if self.active:
            self._ctx.resume_ticks()

    def close(self, *, acks_only: bool = False) -> None:
        """Cancel the stage's timers, withdraw its links, and cut it off from the robot.

        With ``acks_only`` the stage may still acknowledge wave tokens: a neighbour whose
        acknowledgement was lost repeats its last token, and must get an answer although
        this robot has moved on.
        """
        self.acks_only = acks_only
        for name in sorted(self.timers):
            self._ctx.cancel_timer(self._prefix + name)
        for j in sorted(self.links):
            self._ctx.unlink(j)
        self.timers.clear()
        self.links.clear()
        self.active = False


class MissionRobot(Protocol):
    """One robot of a mission.

    Parameters
    ----------
    plan : MissionPlan
    robot : int
        This robot's id (only to know whether it is an aggregation seed).
    shared : dict, optional
        The run's store of immutable message contents that robots share by reference
        rather than copy, one dict for every robot of the run (:func:`mission_factory`
        makes it): the ``roles`` stage keeps its :class:`~protocols.roles.messages.ClaimLedger`
        there. A robot reads from it only what it was sent.

    Attributes (observer-readable)
    ----------
    index : int
        Current stage index; ``len(plan.stages)`` once the mission is over.
    inner : object
        The current stage's protocol object.
    decision, role, left, right : int
        What the robot has learnt so far (-1 = not yet).
    """

    def __init__(self, plan: MissionPlan, robot: int, shared: dict[str, Any] | None = None) -> None:
        self.plan = plan
        self.shared: dict[str, Any] = {} if shared is None else shared
        self.wraps = plan.envelopes()
        self._stage_of = {w: k for k, w in enumerate(self.wraps)}
        self.seed_robot = robot in plan.seeds
        self.robot_id = robot
        self.specs = tuple(stage_spec(name) for name in plan.stages)
        self.index = -1
        self.inner: Any = None
        self.sctx: StageContext | None = None
        self.decision = -1
        self.role = -1
        self.order = -1
        self.offset = -1
        self.left = self.right = -1
        self.size = -1  # robots on the loop, once loop formation has counted them
        self.started = False  # the current stage's on_start has run
        self.finished = False
        self.buffer: list[tuple[int, int, Any]] = []
        self._told: dict[int, float] = {}
        self.history: list[tuple[str, float, float]] = []  # (stage, start, end)
        self.prev: tuple[int, Any, StageContext] | None = None  # last wave-ended stage
        self._began = 0.0

    # -- stage objects --------------------------------------------------------------------
    @property
    def stage(self) -> str:
        """Name of the current stage (``"over"`` at the end); ``NAME@k`` in cycle k > 1."""
        return self.plan.stages[self.index] if 0 <= self.index < len(self.plan.stages) else "over"

    @property
    def kind(self) -> str:
        """The current stage without its cycle suffix."""
        return self.stage.partition("@")[0]

    @property
    def spec(self) -> StageSpec:
        """The registry entry of the current stage."""
        return self.specs[self.index]

    def finish(self, **learnt: int) -> None:
        """End a wave-ended stage, keeping what it taught (``left``, ``right``, ``order``,
        ``role``); the mission moves on once the stage's last wave hop is acknowledged."""
        for key, value in learnt.items():
            setattr(self, key, value)
        self._pending_ctx_finish = True

    def _complete(self) -> bool:
        """The current stage's own completion rule (what the robot itself knows)."""
        done = self.spec.done
        return done is not None and done(self.inner)

    def _harvest(self, ctx: Context) -> None:
        """Take what the finished stage taught the robot."""
        harvest = self.spec.harvest
        if harvest is not None:
            harvest(self.inner, self, ctx.id)

    # -- transitions ----------------------------------------------------------------------
    def _enter(self, ctx: Context, index: int) -> None:
        if self.sctx is not None:
            waves = self.spec.spread == "wave"
            self.sctx.close(acks_only=waves)
            self.prev = (self.index, self.inner, self.sctx) if waves else None
            ctx.set_velocity(0.0, 0.0)
            self.history.append((self.stage, self._began, ctx.now))
            ctx.record("stage_end", stage=self.stage, index=self.index)
        self.index = index
        self._began = ctx.now
        self.started = False
        if index >= len(self.plan.stages):
            self.finished = True
            self.inner = self.sctx = None
            ctx.record("mission_done", decision=self.decision, role=self.role)
            ctx.pause_ticks()
            return
        ctx.record("stage_start", stage=self.stage, index=index, decision=self.decision)
        spec = self.spec
        if spec.new_cycle:
            # a new cycle: the swarm restarts from where it is, knowing nothing yet
            self.decision = self.role = self.left = self.right = -1
            self.order = self.offset = self.size = -1
        self.inner = spec.make(self)
        self.sctx = StageContext(ctx, index, self.wraps[index])
        ctx.resume_ticks()
        if spec.begin == "wake":
            # as at the start: a random heading while dormant for a random time
            self.inner.on_init(self.sctx)
            lo, hi = ctx.config.dormant
            ctx.set_timer("mission:wake", float(ctx.rng.uniform(lo, hi)) if hi > lo else lo)
        elif spec.begin == "settle":
            # stand still until the whole swarm has stopped, then sense the network once
            ctx.set_timer("mission:settle", self.plan.settle)
        else:
            self._start_inner(ctx)

    def _start_inner(self, ctx: Context) -> None:
        self.started = True
        self.inner.on_start(self.sctx)
        pending = [b for b in self.buffer if b[0] == self.index]
        self.buffer = [b for b in self.buffer if b[0] > self.index]
        for _k, sender, msg in pending:
            self._deliver(ctx, sender, msg)
        self._check(ctx)

    def _finish_stage(self, ctx: Context) -> None:
        self._harvest(ctx)
        nxt = self.index + 1
        if self.spec.spread == "advance":
            ctx.broadcast(Advance(nxt, self.decision, self.offset))
        self._enter(ctx, nxt)

    def _check(self, ctx: Context) -> None:
        if self.started and self.inner is not None and self._complete():
            self._finish_stage(ctx)

    _pending_ctx_finish = False

    def _after(self, ctx: Context) -> None:
        if self._pending_ctx_finish:
            # the stage's last wave hop must be acknowledged before the stage is closed
            # (closing cancels its retransmission timer)
            if not self.inner.hop_pending:
                self._pending_ctx_finish = False
                self._finish_stage(ctx)
        else:
            self._check(ctx)

    # -- handlers -------------------------------------------------------------------------
    def on_init(self, ctx: Context) -> None:
        self.index = 0
        ctx.record("stage_start", stage=self.stage, index=0, decision=-1)
        self.inner = self.spec.make(self)
        self.sctx = StageContext(ctx, 0, self.wraps[0])
        init = getattr(self.inner, "on_init", None)
        if init is not None:
            init(self.sctx)

    def on_start(self, ctx: Context) -> None:
        if self.index == 0 and not self.started:
            self._start_inner(ctx)

    def on_tick(self, ctx: Context) -> None:
        if self.inner is None or not self.started:
            return
        self.inner.on_tick(self.sctx)
        self._after(ctx)

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        if name in ("mission:settle", "mission:wake"):
            begins = "settle" if name == "mission:settle" else "wake"
            if not self.finished and self.spec.begin == begins and not self.started:
                self._start_inner(ctx)
            return
        head, _, rest = name.partition(":")
        if self.inner is None or not head.isdigit() or int(head) != self.index:
            return
        assert self.sctx is not None
        self.sctx.timers.discard(rest)
        if self.started:
            self.inner.on_timer(self.sctx, rest, data)
            self._after(ctx)

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        if isinstance(msg, Advance):
            self._on_advance(ctx, msg)
            return
        k = self._stage_of.get(type(msg))
        if k is None:
            return
        if k > self.index or (k == self.index and not self.started):
            self.buffer.append((k, sender, msg.msg))
        elif k == self.index:
            self._deliver(ctx, sender, msg.msg)
        elif self.prev is not None and k == self.prev[0]:
            _k, inner, sctx = self.prev
            inner.on_message(sctx, sender, msg.msg)  # only acknowledges repeated tokens
        elif k < self._last_advance_stage():
            self._tell(ctx, sender)

    def _deliver(self, ctx: Context, sender: int, msg: Any) -> None:
        self.inner.on_message(self.sctx, sender, msg)
        self._after(ctx)

    def _tell(self, ctx: Context, sender: int) -> None:
        # a neighbour still in an earlier stage: tell it the swarm has moved on (rate-limited)
        if self.index > len(self.plan.stages) or ctx.now - self._told.get(sender, -1.0) < 0.5:
            return
        self._told[sender] = ctx.now
        latest = min(self.index, self._last_advance_stage())
        ctx.send(sender, Advance(latest, self.decision, self.offset))

    def _last_advance_stage(self) -> int:
        # only the first transitions travel by Advance; later stages have their own waves
        return max(
            (k + 1 for k, spec in enumerate(self.specs) if spec.spread == "advance"), default=0
        )

    def _on_advance(self, ctx: Context, msg: Advance) -> None:
        while self.index < msg.stage and not self.finished:
            spec = self.spec
            if spec.spread != "advance":
                return  # loop and reshape transitions come with their own waves
            if spec.adopt is not None and spec.adopt(self, msg.decision, msg.offset):
                self._enter(ctx, self.index + 1)
                ctx.broadcast(Advance(self.index, self.decision, self.offset))
                continue
            self._harvest(ctx)
            if spec.needs_role and self.role < 0:
                return  # cannot follow without a role (not expected: views are final)
            nxt = self.index + 1
            self._enter(ctx, nxt)
            ctx.broadcast(Advance(nxt, self.decision, self.offset))


def mission_factory(plan: MissionPlan) -> Any:
    """``factory(robot_id)`` for :class:`~swarm_des.simulation.Simulation`."""

    shared: dict[str, Any] = {}  # one per run: see MissionRobot

    def factory(i: int) -> MissionRobot:
        return MissionRobot(plan, i, shared)

    return factory


def shape_outlines(shapes: Sequence[Any]) -> tuple[tuple[tuple[float, float], ...], ...]:
    """``MissionPlan.outlines`` from :class:`~swarm_des.shapes.Shape` options."""
    return tuple(tuple((float(x), float(y)) for x, y in s.points) for s in shapes)


def shape_targets(shapes: Sequence[Any]) -> tuple[tuple[tuple[float, ...], ...], tuple[str, ...]]:
    """(targets, names) of a MissionPlan from :class:`~swarm_des.shapes.Shape` options."""
    return (tuple(tuple(float(a) for a in s.angles) for s in shapes), tuple(s.name for s in shapes))
