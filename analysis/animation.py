"""Animations of a run from its snapshots (GIF through matplotlib's PillowWriter).

Only this module and :mod:`analysis.plots` import matplotlib. Nothing here runs a
simulation: the input is the run's snapshots (``RunResult.snapshots``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

__all__ = ["STATE_COLOURS", "animate_run"]

#: Colours of the protocol state labels; unknown labels are grey.
STATE_COLOURS: dict[str, str] = {
    "dormant": "#9e9e9e",
    "active": "#1f77b4",
    "joining": "#ff7f0e",
    "in-group": "#d62728",
    "merging": "#ff7f0e",
    "line": "#2ca02c",
    "loop": "#2ca02c",
}


def animate_run(
    snapshots: Sequence[Any],
    path: str | Path,
    *,
    arena: tuple[float, float] | None = None,
    fps: int = 10,
    max_frames: int = 300,
    colours: Mapping[str, str] | None = None,
    title: str = "",
    dpi: int = 80,
) -> int:
    """Write a GIF of a run: one frame per snapshot (thinned to ``max_frames``).

    Parameters
    ----------
    snapshots : sequence of Snapshot
        Records with ``time``, ``positions`` (N pairs) and ``states`` (N labels).
    path : str or Path
        Output file (``.gif``).
    arena : (width, height), optional
        Axis limits; by default the bounding box of all snapshots.
    fps : int
        Frames per second of the GIF.
    max_frames : int
        At most this many frames (evenly spaced snapshots, the last one always kept).
    colours : mapping, optional
        State label -> colour; defaults to :data:`STATE_COLOURS`.
    title : str
        Prefix of each frame's title (the simulated time follows it).
    dpi : int
        Resolution.

    Returns
    -------
    int
        Number of frames written.

    Raises
    ------
    ValueError
        If there are no snapshots or ``max_frames < 1``.
    """
    if not snapshots:
        raise ValueError("animate_run: no snapshots (set SwarmConfig.snapshot_interval)")
    if max_frames < 1:
        raise ValueError(f"animate_run.max_frames: must be >= 1; got {max_frames!r}")
    pal = dict(STATE_COLOURS if colours is None else colours)
    frames = _thin(list(snapshots), max_frames)
    if arena is None:
        xs = [p[0] for s in frames for p in s.positions]
        ys = [p[1] for s in frames for p in s.positions]
        arena = (max(xs, default=1.0), max(ys, default=1.0))
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.set_xlim(0.0, arena[0])
    ax.set_ylim(0.0, arena[1])
    ax.set_aspect("equal")
    first = frames[0]
    scat = ax.scatter(
        [p[0] for p in first.positions],
        [p[1] for p in first.positions],
        s=18,
        c=[pal.get(st, "#7f7f7f") for st in first.states],
    )
    label = ax.set_title("")

    def draw(k: int) -> tuple[Any, ...]:
        snap = frames[k]
        scat.set_offsets([tuple(p) for p in snap.positions])
        scat.set_color([pal.get(st, "#7f7f7f") for st in snap.states])
        label.set_text(f"{title} t = {snap.time:.1f} s".strip())
        return scat, label

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    try:
        anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    finally:
        plt.close(fig)
    return len(frames)


def _thin(items: list[Any], limit: int) -> list[Any]:
    if len(items) <= limit:
        return items
    step = (len(items) - 1) / (limit - 1) if limit > 1 else 0
    idx = sorted({round(i * step) for i in range(limit)} | {len(items) - 1})
    return [items[i] for i in idx]
