"""The stall detector: ends a run whose observed progress has not changed for a stated time.

A run may stop making progress for good (a crashed robot that nobody replaces, a partition
that never heals) while its robots keep busy: wanderers wander, beacons beacon. A simulated
time cap ends such a run only at the cap, and ``--until inf`` not at all. The stall detector
is an observer: a scenario says what counts as progress (a ``key(sim)`` over what the robots
hold: stage indices, loop links, phases) and for how long it may stay the same; when the key
has not changed for ``after`` seconds of simulated time, the run stops with
``stop_reason: stalled``. It reads everything and tells the robots nothing.

Examples
--------
>>> w = StallWatch(lambda sim: sim, after=10.0, name=lambda sim: "stage")
>>> w.check(1, 0.0), w.check(1, 9.0), w.check(2, 15.0), w.check(2, 25.0)
(False, False, False, True)
>>> w.stalled_at, w.since, w.stage
(25.0, 15.0, 'stage')
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["StallWatch"]


@dataclass
class StallWatch:
    """Stop a run once ``key(sim)`` has stayed equal for ``after`` seconds of simulated time.

    Parameters
    ----------
    key : callable
        ``key(sim)``: a hashable summary of the run's progress (observer side).
    after : float
        Seconds of simulated time without a change of the key that count as a stall (> 0).
    name : callable, optional
        ``name(sim)``: what stalled (a stage name), recorded when the stall is declared.
    every : float, optional
        Look at the key at most this often (default ``after / 50``): the key reads every
        robot, and a stall is a matter of minutes, not of one control period.
    grace : callable, optional
        ``grace(sim)``: seconds the key may stay the same on top of ``after`` in the state
        the run is in, for a protocol whose own time-out is longer (a stage that legitimately
        waits that long unchanged is not stalled). Asked only once ``after`` has passed.

    Attributes
    ----------
    since : float
        When the key last changed.
    stalled_at : float or None
        When the stall was declared (None: it was not).
    stage : str or None
        ``name(sim)`` at that time.
    granted : float
        The last grace asked for (0 without ``grace``).
    """

    key: Callable[[Any], Hashable]
    after: float
    name: Callable[[Any], str | None] | None = None
    every: float | None = None
    grace: Callable[[Any], float] | None = None
    since: float = 0.0
    stalled_at: float | None = None
    stage: str | None = None
    granted: float = 0.0
    _last: Any = field(default=None, repr=False)
    _started: bool = field(default=False, repr=False)
    _next: float = field(default=-math.inf, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.after, bool) or not (
            isinstance(self.after, int | float) and self.after > 0 and math.isfinite(self.after)
        ):
            raise ValueError(f"StallWatch.after: must be a finite time > 0; got {self.after!r}")
        if self.every is None:
            self.every = self.after / 50.0

    def check(self, value: Hashable, now: float, sim: Any = None) -> bool:
        """Note the key ``value`` at ``now``; True once it has been the same for ``after``."""
        if not self._started or value != self._last:
            self._started, self._last, self.since = True, value, now
            return False
        quiet = now - self.since
        if quiet >= self.after:
            if self.grace is not None:
                self.granted = self.grace(sim)
                if quiet < self.after + self.granted:
                    return False
            self.stalled_at = now
            self.stage = self.name(sim) if self.name is not None else None
            return True
        return False

    def __call__(self, sim: Any) -> bool:
        """Check the simulation now (the kernel calls this with its predicate checks)."""
        now = sim.now
        if now < self._next:
            return False
        self._next = now + (self.every or 0.0)
        return self.check(self.key(sim), now, sim)

    def report(self) -> dict[str, Any]:
        """Summary fields: the limit, and where and when the run stalled (None: it did not)."""
        out = {
            "stall_limit": self.after,
            "stalled_stage": self.stage,
            "stalled_since": self.since if self.stalled_at is not None else None,
        }
        if self.grace is not None:
            out["stall_grace"] = self.granted  # (the last grace asked for)
        return out
