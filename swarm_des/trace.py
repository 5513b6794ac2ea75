"""Trace events, snapshots, observers, run results, and atomic streaming writers.

A trace is a sequence of frozen :class:`TraceEvent` records (state changes, wake-ups,
crashes, anything a protocol records) plus periodic :class:`Snapshot` records of all
positions and states. Both serialise to canonical JSON lines, so the same config and seed
give the same bytes, and :func:`trace_digest` hashes them.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from swarm_des.atomic import atomic_write_text

if TYPE_CHECKING:
    from swarm_des.config import SwarmConfig
    from swarm_des.simulation import Simulation

__all__ = [
    "JsonlWriter",
    "Observer",
    "RunResult",
    "Snapshot",
    "TraceEvent",
    "atomic_write_text",
    "event_to_json",
    "trace_digest",
]


@dataclass(frozen=True, slots=True)
class TraceEvent:
    """One thing that happened.

    Attributes
    ----------
    time : float
        Simulated time.
    robot : int
        The robot it happened to, or -1 for the simulation itself.
    kind : str
        ``"wake"``, ``"state"``, ``"crash"``, or a protocol's own kind.
    data : tuple of (str, value) pairs
        Sorted by key; values are JSON-able scalars or tuples.
    """

    time: float
    robot: int
    kind: str
    data: tuple[tuple[str, Any], ...] = ()

    def get(self, key: str, default: Any = None) -> Any:
        """Value of ``key`` in :attr:`data`."""
        for k, v in self.data:
            if k == key:
                return v
        return default


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Positions and state labels of all robots at one instant."""

    time: float
    positions: tuple[tuple[float, float], ...]
    states: tuple[str, ...]


class Observer:
    """Hooks called by the simulation; no-op defaults. Observers read, never inform robots."""

    def on_event(self, sim: Simulation, event: TraceEvent) -> None:
        """Called for every trace event as it is recorded."""

    def on_snapshot(self, sim: Simulation, snapshot: Snapshot) -> None:
        """Called for every periodic snapshot."""

    def on_end(self, sim: Simulation, result: RunResult) -> None:
        """Called once when the run ends."""


@dataclass(frozen=True, kw_only=True)
class RunResult:
    """The record of one run: always carries its config, seed and version.

    Attributes
    ----------
    stop_reason : str
        ``"until"`` (time limit), ``"stop_when"`` (the predicate held) or ``"quiescent"``
        (no event left: every robot has stopped).
    links : tuple of (t, u, v, change)
        Every appearance (+1) and disappearance (-1) of a declared link edge, ``u < v``.
    messages : tuple of DeliveryRecord
        Every message copy's fate, when the run kept a message log; else empty.

    Links and messages are records beside the trace, not in it: :meth:`digest` covers the
    events and snapshots only, so adding them changed no existing run's digest.
    """

    config: SwarmConfig
    seed: int
    version: str
    stop_reason: str
    sim_time: float
    wall_s: float
    events: int
    metrics: dict[str, Any] = field(default_factory=dict)
    trace: tuple[TraceEvent, ...] = ()
    snapshots: tuple[Snapshot, ...] = ()
    links: tuple[tuple[float, int, int, int], ...] = ()
    messages: tuple[Any, ...] = ()

    def digest(self) -> str:
        """SHA-256 of the canonical trace (events and snapshots)."""
        return trace_digest(self.trace, self.snapshots)


def event_to_json(item: TraceEvent | Snapshot) -> str:
    """Canonical one-line JSON of an event or snapshot (keys sorted, shortest floats)."""
    if isinstance(item, Snapshot):
        obj: dict[str, Any] = {
            "t": item.time,
            "kind": "snapshot",
            "pos": item.positions,
            "state": item.states,
        }
    else:
        obj = {"t": item.time, "robot": item.robot, "kind": item.kind, "data": dict(item.data)}
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def trace_lines(events: Iterable[TraceEvent], snapshots: Iterable[Snapshot] = ()) -> Iterator[str]:
    """Events and snapshots merged in time order (events first at equal times)."""
    merged = sorted(
        [(e.time, 0, i, e) for i, e in enumerate(events)]
        + [(s.time, 1, i, s) for i, s in enumerate(snapshots)],
        key=lambda x: x[:3],
    )
    for *_, item in merged:
        yield event_to_json(item)


def trace_digest(events: Iterable[TraceEvent], snapshots: Iterable[Snapshot] = ()) -> str:
    """SHA-256 hex digest of the canonical JSON lines of a trace."""
    h = hashlib.sha256()
    for line in trace_lines(events, snapshots):
        h.update(line.encode())
        h.update(b"\n")
    return h.hexdigest()


class JsonlWriter:
    """Stream trace records to a JSON Lines file, published atomically on :meth:`close`.

    Lines go to a temporary file beside ``path`` as they come, so long runs need not keep
    their trace in memory; ``close`` renames it into place, ``abort`` discards it. Use it
    as a context manager: an exception aborts.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(
            dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp"
        )
        os.fchmod(fd, 0o644)
        self._fh: IO[str] | None = os.fdopen(fd, "w", encoding="utf-8")
        self.lines = 0

    def write(self, item: TraceEvent | Snapshot) -> None:
        """Append one record."""
        self.write_line(event_to_json(item))

    def write_line(self, line: str) -> None:
        """Append one pre-serialised JSON line."""
        assert self._fh is not None, "writer is closed"
        self._fh.write(line)
        self._fh.write("\n")
        self.lines += 1

    def close(self) -> None:
        """Flush, fsync and move the file into place."""
        if self._fh is None:
            return
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        self._fh = None
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """Discard the partial file."""
        if self._fh is None:
            return
        self._fh.close()
        self._fh = None
        os.unlink(self._tmp)

    def __enter__(self) -> JsonlWriter:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def read_jsonl(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read a trace file written by :class:`JsonlWriter` back as dicts."""
    from swarm_des.errors import DataFileError

    out = []
    with open(path, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise DataFileError(f"{path}:{n}: not a JSON line: {exc}") from None
    return out
