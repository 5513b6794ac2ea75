"""A run as arrays for drawing: positions, state and stage codes per snapshot, the link log.

The animation and the browser replay both draw from a :class:`RunFrames`, built from a live
:class:`~swarm_des.trace.RunResult` or from a run folder read back with ``load_run``, so
both show the same thing. Nothing here runs a simulation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from swarm_des.rundata import snapshot_table

__all__ = ["RunFrames"]


@dataclass(frozen=True)
class RunFrames:
    """Snapshots as dense arrays.

    Attributes
    ----------
    times : ndarray, shape (S,)
        Snapshot times, increasing.
    positions : ndarray, shape (S, N, 2)
    states : ndarray of int, shape (S, N)
        Codes into :attr:`state_labels`.
    stages : ndarray of int, shape (S, N)
        Codes into :attr:`stage_names` (in order of first appearance).
    state_labels, stage_names : list of str
    links : ndarray, shape (L, 4)
        The link log: rows ``(t, u, v, change)`` in time order.
    arena : (width, height)
    notes : list of (t, text)
        Captions that hold from ``t`` on (e.g. the decided shape, once it is decided).
    stage_marks : list of (t, name)
        When each stage began, for timeline markers.
    """

    times: np.ndarray
    positions: np.ndarray
    states: np.ndarray
    stages: np.ndarray
    state_labels: list[str]
    stage_names: list[str]
    links: np.ndarray
    arena: tuple[float, float]
    notes: list[tuple[float, str]] = field(default_factory=list)
    stage_marks: list[tuple[float, str]] = field(default_factory=list)

    @property
    def robots(self) -> int:
        """Number of robots."""
        return int(self.positions.shape[1])

    @classmethod
    def from_tables(
        cls,
        snapshots: pd.DataFrame,
        links: Any,
        arena: tuple[float, float] | None = None,
        notes: Sequence[tuple[float, str]] = (),
        stage_marks: Sequence[tuple[float, str]] | None = None,
    ) -> RunFrames:
        """Build from a long-form snapshot table and a link log (rows ``t, u, v, change``).

        ``arena`` defaults to the bounding box of every position; ``stage_marks`` to the
        first time each stage name appears in the table.
        """
        if not len(snapshots):
            raise ValueError("RunFrames: no snapshots (set SwarmConfig.snapshot_interval)")
        snaps = snapshots.sort_values(["t", "robot"], kind="stable")
        times = np.unique(snaps["t"].to_numpy(dtype=float))
        n = int(snaps["robot"].max()) + 1
        if len(snaps) != len(times) * n:
            raise ValueError("RunFrames: every snapshot must list every robot")
        pos = snaps[["x", "y"]].to_numpy(dtype=float).reshape(len(times), n, 2)
        state_codes, state_labels = pd.factorize(snaps["state"].astype(str), sort=False)
        stage_codes, stage_names = pd.factorize(snaps["stage"].astype(str), sort=False)
        stages = stage_codes.reshape(len(times), n)
        if arena is None:
            arena = (float(max(pos[..., 0].max(), 1e-9)), float(max(pos[..., 1].max(), 1e-9)))
        log = np.asarray(links, dtype=float).reshape(-1, 4)
        if stage_marks is None:
            stage_marks = []
            for code, name in enumerate(stage_names):
                if name:
                    first = int(np.flatnonzero((stages == code).any(axis=1))[0])
                    stage_marks.append((float(times[first]), str(name)))
        return cls(
            times=times,
            positions=pos,
            states=state_codes.reshape(len(times), n),
            stages=stages,
            state_labels=[str(s) for s in state_labels],
            stage_names=[str(s) for s in stage_names],
            links=log,
            arena=(float(arena[0]), float(arena[1])),
            notes=sorted(notes),
            stage_marks=sorted(stage_marks),
        )

    @classmethod
    def from_result(cls, result: Any, **kwargs: Any) -> RunFrames:
        """Build from a live :class:`~swarm_des.trace.RunResult` (its arena by default)."""
        kwargs.setdefault("arena", tuple(result.config.arena))
        return cls.from_tables(snapshot_table(result), list(result.links), **kwargs)

    @classmethod
    def from_run(cls, run: Any, **kwargs: Any) -> RunFrames:
        """Build from a run folder read with :func:`swarm_des.load_run`.

        The arena comes from its config; the notes say the decided shape from the time the
        swarm decided it, when the summary records both (missions do).
        """
        arena = run.config.get("swarm", {}).get("arena")
        kwargs.setdefault("arena", tuple(arena) if arena else None)
        kwargs.setdefault("notes", decision_notes(run.summary))
        g = run.graph
        log = g[g["layer"] == "link"][["t", "u", "v", "change"]].to_numpy(dtype=float)
        return cls.from_tables(run.snapshots, log, **kwargs)

    # -- what to draw at a time ----------------------------------------------------------------
    def index_at(self, t: float) -> int:
        """Index of the last snapshot at or before ``t`` (0 before the first)."""
        return max(int(np.searchsorted(self.times, t, side="right")) - 1, 0)

    def positions_at(self, t: float) -> np.ndarray:
        """Positions at ``t``, linear between the snapshots around it."""
        k = self.index_at(t)
        if k + 1 >= len(self.times) or t <= self.times[k]:
            return self.positions[k]
        w = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        return self.positions[k] + (self.positions[k + 1] - self.positions[k]) * w

    def frame_times(self, max_frames: int) -> np.ndarray:
        """At most ``max_frames`` evenly spaced times from the first snapshot to the last.

        Each snapshot is a frame when there are few enough; else the frames sample sim time
        evenly, so the video's pace is the run's pace whatever the snapshot interval.
        """
        if max_frames < 1:
            raise ValueError(f"max_frames: must be >= 1; got {max_frames!r}")
        if len(self.times) <= max_frames:
            return self.times.copy()
        return np.linspace(self.times[0], self.times[-1], max_frames)

    def notes_at(self, t: float) -> list[str]:
        """The notes whose time has come."""
        return [text for when, text in self.notes if when <= t]


class LinkCursor:
    """The link graph swept forward in time: ``at(t)`` for increasing ``t`` costs the changes."""

    def __init__(self, log: np.ndarray) -> None:
        self._log = log
        self._i = 0
        self.edges: set[tuple[int, int]] = set()

    def at(self, t: float) -> set[tuple[int, int]]:
        """The edges at ``t`` (``t`` must not decrease between calls)."""
        log, i = self._log, self._i
        while i < len(log) and log[i, 0] <= t:
            edge = (int(log[i, 1]), int(log[i, 2]))
            if log[i, 3] > 0:
                self.edges.add(edge)
            else:
                self.edges.discard(edge)
            i += 1
        self._i = i
        return self.edges


def decision_notes(summary: dict[str, Any]) -> list[tuple[float, str]]:
    """``[(t, "decided: SHAPE")]`` from a mission summary, at the time the swarm detected its
    decision; empty when the summary has no decision."""
    shape = summary.get("shape")
    decide = (summary.get("stage_times") or {}).get("decide") or {}
    t = decide.get("first_detected")
    if shape is None or t is None:
        return []
    return [(float(t), f"decided: {shape}")]
