"""The :class:`Protocol` base: one robot's brain, as event handlers with no-op defaults.

A protocol owns its state and reacts; the kernel owns time, space, the radio and the
records. Every handler receives the robot's :class:`~swarm_des.robot.RobotContext`, the
only surface a protocol may use. A protocol can be unit-tested with a fake context and no
simulator at all (see :mod:`swarm_des.testing`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from swarm_des.robot import RobotContext

__all__ = ["Protocol", "RobotContext"]

F = TypeVar("F", bound=Callable[..., Any])


def _default(fn: F) -> F:
    # The kernel skips sensing for on_neighbours_changed unless a protocol overrides it.
    fn.__swarm_default__ = True  # type: ignore[attr-defined]
    return fn


class Protocol:
    """Base class of robot protocols; override the handlers you need."""

    def on_init(self, ctx: RobotContext) -> None:
        """At t=0 while the robot still sleeps: may set its velocity and state."""

    def on_start(self, ctx: RobotContext) -> None:
        """The robot wakes up; control ticks start after this."""

    def on_tick(self, ctx: RobotContext) -> None:
        """One control period has passed (own phase, jittered)."""

    def on_message(self, ctx: RobotContext, sender: int, msg: Any) -> None:
        """A copy of ``msg`` from ``sender`` arrived."""

    def on_timer(self, ctx: RobotContext, name: str, data: Any) -> None:
        """The timer ``name`` set with ``ctx.set_timer`` fired."""

    @_default
    def on_neighbours_changed(
        self, ctx: RobotContext, added: tuple[int, ...], removed: tuple[int, ...]
    ) -> None:
        """The sensed set of neighbours changed since the last tick (checked before it)."""
