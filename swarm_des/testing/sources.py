"""Schedule sources for property tests: Hypothesis-chosen copies and bursts of loss.

:class:`HypothesisSchedule` is the radio's schedule source backed by Hypothesis' data
(``st.data()``): it draws *how many* copies to perturb, then, lazily as the run goes, how
many copies to let pass before the next perturbed one and what happens to it. Every draw
shrinks: fewer perturbations, milder ones (a delay of 0 s before a loss), so a failing
example shrinks to the few late, lost or duplicated copies that matter, and prints as a
readable schedule that replays exactly (:meth:`HypothesisSchedule.schedule`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm_des.errors import ConfigError
from swarm_des.schedule import (
    ACTIONS,
    CopyInfo,
    Perturbation,
    Schedule,
    ScheduleSource,
    format_schedule,
)

__all__ = ["BurstSource", "ChainSource", "HypothesisSchedule", "LossBurst"]


class HypothesisSchedule:
    """A schedule source whose perturbations Hypothesis chooses and shrinks.

    Parameters
    ----------
    data : hypothesis.strategies.DataObject
        From ``st.data()`` in the test.
    max_perturbations : int
        At most this many copies are perturbed in the run.
    max_gap : int
        Copies (of the kinds considered) let through between two perturbed ones are drawn
        from ``[0, max_gap]``: about the number of copies of the part of the run to look at.
    max_delay : float
        Largest extra latency (seconds) of a delayed copy or a duplicate.
    actions : sequence of str
        What may be done to a copy; shrinks towards the first.
    kinds : sequence of str, optional
        Only copies of these message classes are perturbed (all by default).

    Attributes
    ----------
    applied : list of Perturbation
        What was done, with the copies it hit (in the radio's order).
    """

    def __init__(
        self,
        data: Any,
        *,
        max_perturbations: int = 10,
        max_gap: int = 200,
        max_delay: float = 0.5,
        actions: Sequence[str] = ("delay", "lose", "duplicate"),
        kinds: Sequence[str] | None = None,
    ) -> None:
        from hypothesis import strategies as st

        bad = [a for a in actions if a not in ACTIONS]
        if bad or not actions:
            raise ValueError(f"actions: each one of {', '.join(ACTIONS)}; got {list(actions)}")
        self._data = data
        self._st = st
        self._actions = tuple(actions)
        self._gap = st.integers(0, max_gap)
        self._delay = st.floats(0.0, max_delay)
        self._kinds = None if kinds is None else frozenset(kinds)
        self.left = data.draw(st.integers(0, max_perturbations), label="perturbed copies")
        self.applied: list[Perturbation] = []
        self._seen = 0
        self._stopped: BaseException | None = None
        self._next = self._draw_gap() if self.left else math.inf

    def _draw_gap(self) -> float:
        return self._seen + self._data.draw(self._gap, label="copies before the next")

    def fate(self, info: CopyInfo) -> Perturbation | None:
        if self._kinds is not None and info.kind not in self._kinds:
            return None
        index = self._seen
        self._seen += 1
        if index < self._next:
            return None
        draw, st = self._data.draw, self._st
        try:
            action = draw(st.sampled_from(self._actions), label="action")
            delay = 0.0 if action == "lose" else draw(self._delay, label="delay")
            self.left -= 1
            self._next = self._draw_gap() if self.left else math.inf
        except BaseException as exc:  # noqa: BLE001 - Hypothesis' StopTest, re-raised below
            # Hypothesis ends an example whose data ran out by raising StopTest from the
            # draw. Raised in a robot's process, simpy would re-raise a copy Hypothesis no
            # longer recognises: keep it, perturb nothing more, raise it after the run.
            self._stopped = exc
            self.left, self._next = 0, math.inf
            return None
        p = Perturbation(info.copy, action, delay).applied_to(info)
        self.applied.append(p)
        return p

    def after_run(self) -> None:
        """Called by :meth:`Simulation.run` at its end: re-raise what a draw raised."""
        if self._stopped is not None:
            exc, self._stopped = self._stopped, None
            raise exc

    def schedule(self, run: Mapping[str, Any] | None = None) -> Schedule:
        """What was applied, as a :class:`~swarm_des.schedule.Schedule` to save and replay."""
        return Schedule(tuple(self.applied), dict(run or {}))

    def format(self) -> str:
        """The applied perturbations, readable, in time order."""
        return format_schedule(self.applied)


@dataclass(frozen=True, kw_only=True, slots=True)
class LossBurst:
    """Every copy sent in ``[start, end)`` (by one of ``robots``, all if empty) is lost with
    probability ``loss``, decided by a stream of its own (``seed``)."""

    start: float
    end: float
    loss: float
    seed: int = 0
    robots: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not (0 <= self.start < self.end and math.isfinite(self.end)):
            raise ConfigError(
                f"LossBurst: needs 0 <= start < end; got start={self.start!r}, end={self.end!r}"
            )
        if not 0.0 <= self.loss <= 1.0:
            raise ConfigError(f"LossBurst.loss: must be in [0, 1]; got {self.loss!r}")

    def describe(self) -> str:
        who = f"robots {list(self.robots)}" if self.robots else "all robots"
        return (
            f"t={self.start:.6f}  loss {self.loss:.3g} on copies sent by {who} "
            f"until t={self.end:.6f}"
        )


@dataclass
class BurstSource:
    """The schedule source of a set of :class:`LossBurst` windows."""

    bursts: tuple[LossBurst, ...]
    applied: list[Perturbation] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._rngs = [np.random.default_rng(b.seed) for b in self.bursts]

    def fate(self, info: CopyInfo) -> Perturbation | None:
        for burst, rng in zip(self.bursts, self._rngs, strict=True):
            if not burst.start <= info.sent_at < burst.end:
                continue
            if burst.robots and info.sender not in burst.robots:
                continue
            if rng.random() < burst.loss:
                p = Perturbation(info.copy, "lose").applied_to(info)
                self.applied.append(p)
                return p
        return None


class ChainSource:
    """Asks the sources in order; the first that perturbs a copy decides it (put the
    fixed faults, such as loss bursts, first: what the Hypothesis source sees then does
    not depend on what it draws)."""

    def __init__(self, sources: Iterable[ScheduleSource | None]) -> None:
        self.sources = tuple(s for s in sources if s is not None)

    def fate(self, info: CopyInfo) -> Perturbation | None:
        for source in self.sources:
            p = source.fate(info)
            if p is not None:
                return p
        return None
