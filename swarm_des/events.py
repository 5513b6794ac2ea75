"""The one place the kernel builds simpy events by hand.

A delivery, a timer or a run's stop is an event that is already triggered and has exactly
one callback. Building it directly (as :class:`simpy.events.Timeout` builds itself) saves
a closure and a generic constructor per event on the hottest paths of a run. It relies on
simpy's ``Event`` fields ``callbacks``, ``_value`` and ``_ok`` (simpy >= 4.1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import simpy
from simpy.events import NORMAL, Event

__all__ = ["ScheduledEvent"]


class ScheduledEvent(Event):
    """A triggered event that calls ``callback(self)`` after ``delay``.

    Parameters
    ----------
    env : simpy.Environment
    delay : float
        Non-negative delay from now.
    callback : callable
        Called with the event when it is processed.
    priority : int
        simpy's ``NORMAL`` (default) or ``URGENT`` (before normal events at that time).
    """

    def __init__(
        self,
        env: simpy.Environment,
        delay: float,
        callback: Callable[[Any], None],
        priority: int = NORMAL,
    ) -> None:
        self.env = env
        self.callbacks = [callback]
        self._value = None
        self._ok = True
        env.schedule(self, priority, delay)
