"""The final loop drawn over its target shape (PNG), and the state colours of loop stages.

Nothing here runs a simulation: the inputs are final positions in loop order and the target
shape's points.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from analysis.animation import STATE_COLOURS  # noqa: E402
from analysis.plots_swarm import save_axes  # noqa: E402
from analysis.shape_image import align_target  # noqa: E402

__all__ = ["LOOP_STATE_COLOURS", "align_target", "plot_shape_over_target", "save_axes"]

#: Colours of the state labels of loop formation, reshaping and the missions.
LOOP_STATE_COLOURS: dict[str, str] = {
    **STATE_COLOURS,
    "consensus": "#8c564b",
    "roles": "#e377c2",
    "ring-roles": "#e377c2",
    "loop:dormant": "#9e9e9e",
    "loop:free": "#1f77b4",
    "loop:climbing": "#ff7f0e",
    "loop:on-loop": "#2ca02c",
    "reshape:stretch": "#17becf",
    "reshape:reshape": "#9467bd",
    "reshape:done": "#000000",
}


def plot_shape_over_target(
    final: np.ndarray,
    target: np.ndarray,
    *,
    ax: Axes | None = None,
    title: str = "",
) -> Axes:
    """Draw the final loop (robots in loop order) over the aligned target polygon.

    Parameters
    ----------
    final : (N, 2) array
        Final positions, row k = the robot of role k.
    target : (N, 2) array
        Target nodes at the loop's scale, row k = role k.
    ax : Axes, optional
    title : str
    """
    if ax is None:
        _fig, ax = plt.subplots(figsize=(5, 5))
    f = np.asarray(final, dtype=float)
    t = align_target(f, target)
    tc, fc = np.vstack((t, t[:1])), np.vstack((f, f[:1]))
    ax.plot(tc[:, 0], tc[:, 1], "-", color="#bbbbbb", lw=4, label="target", zorder=1)
    ax.plot(fc[:, 0], fc[:, 1], "-", color="#1f77b4", lw=1, zorder=2)
    ax.scatter(f[:, 0], f[:, 1], s=16, color="#1f77b4", label="robots", zorder=3)
    ax.scatter(f[:1, 0], f[:1, 1], s=40, color="#d62728", label="role 0", zorder=4)
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    if title:
        ax.set_title(title)
    return ax
