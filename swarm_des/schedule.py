"""Message schedules: the fate of chosen message copies, decided outside the radio's RNG.

A *schedule source* is asked by the radio, for every message copy, whether that copy is
perturbed: lost, delayed or duplicated. The radio first decides the copy as it always
does (partition, then the loss and duplication draws, then the latency draw) and then asks
the source, which may override it. Because the radio draws the same random numbers for
every copy whatever the source answers, perturbing copy ``k`` leaves the random streams of
all other copies where they were: a schedule is a small edit of a run, not a new run.

Copies are numbered in the order the radio decides them (``copy`` is a run-wide counter),
so the same config, seed and schedule give the same run, byte for byte, and a schedule can
be replayed from a small JSON file (:func:`save_schedule`, :func:`load_schedule`,
``Simulation(schedule=...)`` or ``swarm-des replay-schedule``).

With no schedule source the radio never calls any of this: the fault-free fast path is the
same code as before.

Examples
--------
>>> s = Schedule((Perturbation(copy=3, action="lose"),))
>>> print(s.source().fate(CopyInfo(3, "Ping", 0, 1, 0.5, 0.01)).describe())
t=0.500000  copy 3  Ping 0->1  lost
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from swarm_des.errors import ConfigError
from swarm_des.trace import atomic_write_text

__all__ = [
    "ACTIONS",
    "CopyInfo",
    "Perturbation",
    "ReplaySource",
    "Schedule",
    "ScheduleSource",
    "format_schedule",
    "load_schedule",
    "save_schedule",
]

#: What a perturbation does to its copy: lose it, deliver it ``delay`` seconds later than
#: the radio model said, or deliver it a second time ``delay`` seconds after the first.
ACTIONS = ("lose", "delay", "duplicate")

FORMAT = "swarm-des-schedule"


@dataclass(frozen=True, slots=True)
class CopyInfo:
    """One message copy, as the radio shows it to a schedule source.

    Attributes
    ----------
    copy : int
        Run-wide index of the copy, in the order the radio decides copies.
    kind : str
        The message's class name.
    sender, receiver : int
    sent_at : float
        Send time (simulated seconds).
    latency : float
        The latency the radio model drew for it.
    """

    copy: int
    kind: str
    sender: int
    receiver: int
    sent_at: float
    latency: float


@dataclass(frozen=True, slots=True)
class Perturbation:
    """What happens to one copy. ``time, kind, sender, receiver`` describe the copy it hit
    (filled in when it is applied; a replay checks them, so a schedule that no longer fits
    its run says so instead of perturbing other copies)."""

    copy: int
    action: str
    delay: float = 0.0
    time: float | None = None
    kind: str | None = None
    sender: int | None = None
    receiver: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.copy, bool) or not isinstance(self.copy, int) or self.copy < 0:
            raise ConfigError(f"Perturbation.copy: must be an integer >= 0; got {self.copy!r}")
        if self.action not in ACTIONS:
            raise ConfigError(
                f"Perturbation.action: must be one of {', '.join(ACTIONS)}; got {self.action!r}"
            )
        d = self.delay
        if isinstance(d, bool) or not isinstance(d, int | float) or not math.isfinite(d) or d < 0:
            raise ConfigError(f"Perturbation.delay: must be a number >= 0; got {d!r}")
        object.__setattr__(self, "delay", float(d))

    def applied_to(self, info: CopyInfo) -> Perturbation:
        """This perturbation with the description of the copy it hit."""
        return replace(
            self, time=info.sent_at, kind=info.kind, sender=info.sender, receiver=info.receiver
        )

    def describe(self) -> str:
        """One line: ``t=0.1234  copy 17  State 3->4  delayed by 0.25 s``."""
        what = {
            "lose": "lost",
            "delay": f"delayed by {self.delay:g} s",
            "duplicate": f"duplicated, again {self.delay:g} s later",
        }[self.action]
        where = "" if self.sender is None else f"  {self.kind} {self.sender}->{self.receiver}"
        when = "t=?" if self.time is None else f"t={self.time:.6f}"
        return f"{when}  copy {self.copy}{where}  {what}"


@runtime_checkable
class ScheduleSource(Protocol):
    """What the radio asks about every copy. ``fate`` returns a perturbation or None
    (None: the copy goes as the radio model decided).

    A source may also have an ``after_run()`` method: :meth:`Simulation.run` calls it when
    the run ends, so a source can raise there what it could not raise inside the event
    loop (simpy re-raises a copy of an exception from a process, not the exception)."""

    def fate(self, info: CopyInfo) -> Perturbation | None: ...


@dataclass(frozen=True)
class Schedule:
    """A fixed list of perturbations (by copy index) and, optionally, the run they belong to.

    Attributes
    ----------
    perturbations : tuple of Perturbation
    run : dict
        What a replay needs besides the schedule: ``seed``, ``config`` (a
        :meth:`~swarm_des.config.SwarmConfig.to_dict`), ``positions``, ``until`` and
        ``protocol`` (``"module:Class"``, built as ``Class()`` per robot) or ``factory``
        (``"module:function"``, called as ``function(robot_id)``). Free-form, JSON-ready.
    """

    perturbations: tuple[Perturbation, ...] = ()
    run: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        seen = [p.copy for p in self.perturbations]
        if len(seen) != len(set(seen)):
            raise ConfigError(f"Schedule.perturbations: one per copy at most; got copies {seen}")
        object.__setattr__(
            self, "perturbations", tuple(sorted(self.perturbations, key=lambda p: p.copy))
        )

    def __len__(self) -> int:
        return len(self.perturbations)

    @property
    def robots(self) -> tuple[int, ...]:
        """The robots that send or receive a perturbed copy."""
        found = {p.sender for p in self.perturbations} | {p.receiver for p in self.perturbations}
        return tuple(sorted(r for r in found if r is not None))

    def source(self) -> ReplaySource:
        """A schedule source that applies exactly these perturbations."""
        return ReplaySource(self)

    def format(self) -> str:
        """The readable schedule (see :func:`format_schedule`)."""
        return format_schedule(self.perturbations)


class ReplaySource:
    """Applies a :class:`Schedule`; checks each perturbed copy is the one recorded.

    Attributes
    ----------
    applied : list of Perturbation
        The perturbations applied so far, with the copies they hit.
    """

    def __init__(self, schedule: Schedule) -> None:
        self.schedule = schedule
        self._by_copy = {p.copy: p for p in schedule.perturbations}
        self.applied: list[Perturbation] = []
        self.mismatch: str | None = None  # the first copy that was not the recorded one

    def fate(self, info: CopyInfo) -> Perturbation | None:
        p = self._by_copy.get(info.copy)
        if p is None or self.mismatch is not None:
            return None
        recorded = (p.kind, p.sender, p.receiver)
        actual = (info.kind, info.sender, info.receiver)
        if p.kind is not None and recorded != actual:
            # raised after the run (after_run): inside it, it would look like the fault of
            # the robot whose send reached the radio
            self.mismatch = (
                f"schedule: copy {info.copy} was {p.kind} {p.sender}->{p.receiver} when "
                f"recorded but is {info.kind} {info.sender}->{info.receiver} in this run "
                "(another config, seed or protocol?)"
            )
            return None
        applied = p.applied_to(info)
        self.applied.append(applied)
        return applied

    def after_run(self) -> None:
        """Raise :class:`ConfigError` if the schedule did not fit the run."""
        if self.mismatch is not None:
            raise ConfigError(self.mismatch)


def format_schedule(perturbations: Iterable[Perturbation]) -> str:
    """The perturbations as lines in time order (then by copy), or ``(no perturbed copies)``."""
    items = sorted(perturbations, key=lambda p: (math.inf if p.time is None else p.time, p.copy))
    if not items:
        return "(no perturbed copies)"
    robots = sorted({r for p in items for r in (p.sender, p.receiver) if r is not None})
    head = f"{len(items)} perturbed message copies on robots {robots}:"
    return "\n".join([head, *("  " + p.describe() for p in items)])


def save_schedule(path: str | os.PathLike[str], schedule: Schedule) -> Path:
    """Write ``schedule`` as JSON, atomically; return the path."""
    doc = {
        "format": FORMAT,
        "version": 1,
        "run": dict(schedule.run),
        "perturbations": [
            {k: v for k, v in asdict(p).items() if v is not None} for p in schedule.perturbations
        ],
    }
    out = Path(path)
    atomic_write_text(out, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return out


def load_schedule(path: str | os.PathLike[str]) -> Schedule:
    """Read a schedule written by :func:`save_schedule`; errors name the path."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read schedule: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p}:{exc.lineno}: not JSON: {exc.msg}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ConfigError(f'{p}: not a swarm-des schedule (no "format": "{FORMAT}")')
    items = doc.get("perturbations", [])
    if not isinstance(items, list):
        raise ConfigError(f"{p}: perturbations: must be a list; got {type(items).__name__}")
    try:
        perts = tuple(Perturbation(**item) for item in items)
    except TypeError as exc:
        raise ConfigError(f"{p}: perturbations: {exc}") from None
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    run = doc.get("run", {})
    if not isinstance(run, dict):
        raise ConfigError(f"{p}: run: must be a table; got {type(run).__name__}")
    return Schedule(perts, run)
