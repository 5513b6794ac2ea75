"""The contracts of protocols: the :class:`Protocol` base, the :class:`Context` a handler gets,
the :class:`Stage` objects missions chain, and the :class:`StageSpec` that registers a stage.

A protocol owns its state and reacts; the kernel owns time, space, the radio and the
records. Every handler receives a context satisfying :class:`Context`, the only surface a
protocol may use: the kernel's :class:`~swarm_des.robot.RobotContext` in a simulation, a
:class:`~swarm_des.testing.FakeContext` in a unit test, or a mission's per-stage context.
A protocol can be unit-tested with a fake context and no simulator at all.

Robots that have not woken up yet
---------------------------------
Robots start dormant for a random time (``SwarmConfig.dormant``). A message that reaches a
robot before its ``on_start`` is **dropped** (outcome ``asleep`` in the message log), just as
a real radio is deaf while it is off. A fact sent once at t = 0 therefore reaches only the
robots already awake. Send what must arrive either reliably
(:class:`~protocols.blocks.reliable.ReliableLinks` retransmits until acknowledged) or with
:class:`~protocols.blocks.announce.Announce` (repeats until every neighbour has been heard
saying it too), or re-send it from ``on_tick`` or ``on_neighbours_changed``.
"""

from __future__ import annotations

import typing as t
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np

from swarm_des.config import SwarmConfig
from swarm_des.world import Neighbour, Wall

__all__ = ["Context", "MissionMemory", "Protocol", "Stage", "StageSpec"]

F = TypeVar("F", bound=Callable[..., Any])


@t.runtime_checkable
class Context(t.Protocol):
    """What a protocol's handlers may use: the robot's senses, radio, timers and records.

    :class:`~swarm_des.robot.RobotContext`, :class:`~swarm_des.testing.FakeContext` and the
    missions' :class:`~protocols.missions.protocol.StageContext` all satisfy it (a test
    checks that they do). ``now`` is the robot's clock reading, ``rng`` its own random
    stream and ``config`` the design parameters every robot is built with.
    """

    id: int
    rng: np.random.Generator
    config: SwarmConfig

    @property
    def now(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def velocity(self) -> tuple[float, float]: ...
    def sense(self) -> tuple[Neighbour, ...]: ...
    def sense_robot(self, j: int) -> Neighbour | None: ...
    def sense_walls(self) -> tuple[Wall, ...]: ...
    def set_velocity(self, vx: float, vy: float) -> None: ...
    def send(self, to: int, msg: Any) -> bool: ...
    def broadcast(self, msg: Any) -> int: ...
    def set_timer(self, name: str, delay: float, data: Any = None) -> Any: ...
    def cancel_timer(self, name: str) -> bool: ...
    def has_timer(self, name: str) -> bool: ...
    def record(self, kind: str, **data: Any) -> None: ...
    def set_state(self, label: str) -> None: ...
    def link(self, other: int) -> None: ...
    def unlink(self, other: int) -> None: ...
    def pause_ticks(self) -> None: ...
    def resume_ticks(self) -> None: ...


def _default(fn: F) -> F:
    # The kernel skips sensing for on_neighbours_changed unless a protocol overrides it.
    fn.__swarm_default__ = True  # type: ignore[attr-defined]
    return fn


class Protocol:
    """Base class of robot protocols; override the handlers you need."""

    def on_init(self, ctx: Context) -> None:
        """At t=0 while the robot still sleeps: may set its velocity and state."""

    def on_start(self, ctx: Context) -> None:
        """The robot wakes up; control ticks start after this."""

    def on_tick(self, ctx: Context) -> None:
        """One control period has passed (own phase, jittered)."""

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        """A copy of ``msg`` from ``sender`` arrived."""

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        """The timer ``name`` set with ``ctx.set_timer`` fired."""

    @_default
    def on_neighbours_changed(
        self, ctx: Context, added: tuple[int, ...], removed: tuple[int, ...]
    ) -> None:
        """The sensed set of neighbours changed since the last tick (checked before it)."""


@t.runtime_checkable
class Stage(t.Protocol):
    """A stage object that :class:`~protocols.blocks.stage.StageProtocol` runs as a robot.

    Loop formation, reshaping and the ring role wave are written this way, so a mission can
    hand them a context of their own. ``hop_pending`` says whether the stage's last wave hop
    still waits for its acknowledgement (a mission must not close the stage before then).
    """

    @property
    def hop_pending(self) -> bool: ...
    def start(self, ctx: Context) -> None: ...
    def tick(self, ctx: Context) -> None: ...
    def message(self, ctx: Context, sender: int, msg: Any) -> Any: ...
    def timer(self, ctx: Context, name: str, data: Any) -> Any: ...


class MissionMemory(t.Protocol):
    """What a mission robot remembers across stages, as a :class:`StageSpec` sees it.

    ``-1`` means "not learnt yet". ``plan`` is the mission's plan (stage parameters and the
    shape options' ``targets``); ``finish(**learnt)`` ends a stage that ends by its own wave,
    storing what it learnt (``left``, ``right``, ``order``, ``role``, ``size``). ``index``
    is the stage's index in the plan; ``shared`` the run's store of message contents that
    robots share by reference (one dict for the whole run; a robot reads from it only what
    it was sent).
    """

    plan: Any
    index: int
    shared: dict[str, Any]
    robot_id: int
    seed_robot: bool
    decision: int
    role: int
    order: int
    offset: int
    left: int
    right: int
    size: int  # robots on the loop (N minus the crashed ones; -1: N)

    def finish(self, **learnt: int) -> None: ...


@dataclass(frozen=True)
class StageSpec:
    """How a stage runs inside a mission: one registry entry of :mod:`protocols.missions`.

    Attributes
    ----------
    name : str
        The stage's name in a mission plan (``"decide"``).
    make : callable
        ``make(memory) -> protocol``: the stage's robot protocol, built from what the robot
        remembers (:class:`MissionMemory`).
    begin : {"now", "wake", "settle"}
        When it starts: at once; after ``on_init`` and a dormant timer drawn from
        ``SwarmConfig.dormant`` (a new aggregation); or after the plan's ``settle`` seconds
        of standing still, so that everyone has stopped before the network is sensed.
    done : callable, optional
        ``done(protocol) -> bool``, the robot's own completion rule; ``None`` for a stage
        that ends by calling ``memory.finish``.
    harvest : callable, optional
        ``harvest(protocol, memory, robot_id)``: store what the finished stage taught.
    spread : {"advance", "wave"}
        How its end spreads: by the mission's ``Advance`` broadcast, or by the stage's own
        wave around the loop (whose tokens the robot still acknowledges after moving on).
    adopt : callable, optional
        ``adopt(memory, decision, offset) -> bool``: take the result a neighbour further on
        carries in its ``Advance`` instead of finishing the stage oneself.
    needs_role : bool
        The robot cannot follow an ``Advance`` past this stage without a role.
    new_cycle : bool
        The stage starts a new cycle: everything learnt before is forgotten.
    crash_safe : bool
        The stage survives robot crashes; a mission with crash faults refuses a plan with a
        stage that does not.
    """

    name: str
    make: Callable[[MissionMemory], Any]
    begin: Literal["now", "wake", "settle"] = "now"
    done: Callable[[Any], bool] | None = None
    harvest: Callable[[Any, MissionMemory, int], None] | None = None
    spread: Literal["advance", "wave"] = "advance"
    adopt: Callable[[MissionMemory, int, int], bool] | None = None
    needs_role: bool = False
    new_cycle: bool = False
    crash_safe: bool = True
