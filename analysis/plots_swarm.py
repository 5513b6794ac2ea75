"""Figures of swarm runs (final networks, lines, loops); see :mod:`analysis.plots` for more.

Plot functions take data and an optional ``ax`` and return the ``Axes``; they never call
``plt.show()`` and never run a simulation.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

__all__ = ["plot_final_network", "save_axes"]


def plot_final_network(
    graph: nx.Graph,
    *,
    ax: Axes | None = None,
    arena: tuple[float, float] | None = None,
    title: str = "",
    node_colours: Mapping[int, str] | None = None,
) -> Axes:
    """Draw a link graph at its robots' positions (node attribute ``pos``).

    Parameters
    ----------
    graph : networkx.Graph
        Nodes with a ``pos`` attribute (as from ``CommGraph.link_graph``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    arena : (width, height), optional
        Axis limits (the arena); by default fitted to the nodes.
    title : str
        Axes title.
    node_colours : mapping, optional
        Node -> colour; default one colour.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if ax is None:
        _fig, ax = plt.subplots(figsize=(5, 5))
    pos = nx.get_node_attributes(graph, "pos")
    missing = [n for n in graph.nodes if n not in pos]
    if missing:
        raise ValueError(f"plot_final_network: nodes without 'pos': {missing[:5]}")
    for a, b in graph.edges:
        ax.plot([pos[a][0], pos[b][0]], [pos[a][1], pos[b][1]], color="#555555", lw=0.8)
    nodes = list(graph.nodes)
    colours = [(node_colours or {}).get(n, "#d62728") for n in nodes]
    ax.scatter([pos[n][0] for n in nodes], [pos[n][1] for n in nodes], s=20, c=colours, zorder=3)
    if arena is not None:
        ax.set_xlim(0.0, arena[0])
        ax.set_ylim(0.0, arena[1])
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    return ax


def save_axes(ax: Axes, path: str | Path, dpi: int = 100) -> None:
    """Save the figure of ``ax`` to ``path`` and close it."""
    fig = ax.figure
    fig.savefig(str(path), dpi=dpi, bbox_inches="tight")
    plt.close(fig)
