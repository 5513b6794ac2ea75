""":class:`FakeContext`: a protocol's handlers unit-tested with no simulator.

It records what the protocol sent, which timers it set and what it recorded, and returns
whatever neighbours the test puts in it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm_des.config import SwarmConfig
from swarm_des.world import Neighbour, Wall

__all__ = ["FakeContext", "FakeTimer"]


@dataclass(eq=False)
class FakeTimer:
    """What :meth:`FakeContext.set_timer` returns: the kernel ``Timer``'s surface.

    ``cancel`` stops it, as the real handle does: the fake context forgets the timer.
    """

    name: str
    data: Any
    due: float
    cancelled: bool = False
    owner: FakeContext | None = field(default=None, repr=False)

    def cancel(self) -> None:
        """Stop the timer from firing (idempotent)."""
        self.cancelled = True
        if self.owner is not None and self.owner.handles.get(self.name) is self:
            self.owner.cancel_timer(self.name)


@dataclass
class FakeContext:
    """A stand-in for :class:`~swarm_des.robot.RobotContext` in unit tests.

    Attributes
    ----------
    sent : list of (to, msg)
        Unicasts, in order.
    broadcasts : list
        Broadcast messages, in order.
    timers : dict
        Pending timers: name -> (due time, data).
    records : list of (kind, data)
    neighbours : tuple of Neighbour
        What :meth:`sense` returns; set it in the test.
    """

    id: int = 0
    now: float = 0.0
    config: SwarmConfig = field(default_factory=lambda: SwarmConfig(robots=2))
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    neighbours: tuple[Neighbour, ...] = ()
    walls: tuple[Wall, ...] = ()
    velocity: tuple[float, float] = (0.0, 0.0)
    state: str = ""
    paused: bool = False
    sent: list[tuple[int, Any]] = field(default_factory=list)
    broadcasts: list[Any] = field(default_factory=list)
    timers: dict[str, tuple[float, Any]] = field(default_factory=dict)
    records: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    links: set[int] = field(default_factory=set)
    handles: dict[str, FakeTimer] = field(default_factory=dict)

    @property
    def period(self) -> float:
        return self.config.control_period

    def sense(self) -> tuple[Neighbour, ...]:
        return self.neighbours

    def sense_robot(self, j: int) -> Neighbour | None:
        return next((nb for nb in self.neighbours if nb.id == j), None)

    def sense_walls(self) -> tuple[Wall, ...]:
        return self.walls

    def set_velocity(self, vx: float, vy: float) -> None:
        self.velocity = (float(vx), float(vy))

    def send(self, to: int, msg: Any) -> bool:
        self.sent.append((to, msg))
        return True

    def broadcast(self, msg: Any) -> int:
        self.broadcasts.append(msg)
        return len(self.neighbours)

    def set_timer(self, name: str, delay: float, data: Any = None) -> FakeTimer:
        if not delay >= 0:
            raise ValueError(f"robot {self.id}: timer {name!r} delay must be >= 0; got {delay!r}")
        old = self.handles.get(name)
        if old is not None:
            old.cancelled = True  # a timer set again replaces the pending one, as in the kernel
        self.timers[name] = (self.now + delay, data)
        handle = self.handles[name] = FakeTimer(name, data, self.now + delay, owner=self)
        return handle

    def cancel_timer(self, name: str) -> bool:
        handle = self.handles.pop(name, None)
        if handle is not None:
            handle.cancelled = True
        return self.timers.pop(name, None) is not None

    def has_timer(self, name: str) -> bool:
        return name in self.timers

    def record(self, kind: str, **data: Any) -> None:
        self.records.append((kind, data))

    def set_state(self, label: str) -> None:
        self.state = label

    def link(self, other: int) -> None:
        self.links.add(other)

    def unlink(self, other: int) -> None:
        self.links.discard(other)

    def pause_ticks(self) -> None:
        self.paused = True

    def resume_ticks(self) -> None:
        self.paused = False

    def clear(self) -> None:
        """Forget what was sent and recorded (keeps timers and state)."""
        self.sent.clear()
        self.broadcasts.clear()
        self.records.clear()
