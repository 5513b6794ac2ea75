"""Matplotlib figures of networks (this module and animation.py alone import matplotlib).

Every function draws on a given (or new) Axes and returns it; none calls ``plt.show()``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # headless: figures are written to files, never shown

import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from analysis.topology import gradient_map  # noqa: E402


def _positions(graph: nx.Graph) -> dict[int, tuple[float, float]]:
    pos = nx.get_node_attributes(graph, "pos")
    if len(pos) != graph.number_of_nodes():
        pos = nx.spring_layout(graph, seed=0)  # a layout only for graphs without positions
    return pos


def _decisions(
    graph: nx.Graph, decisions: Sequence[int] | Mapping[int, int] | None
) -> dict[int, int]:
    if decisions is None:
        found = nx.get_node_attributes(graph, "decision")
        if len(found) != graph.number_of_nodes():
            raise ValueError("color_by='group' needs decisions=... or a 'decision' node attribute")
        return dict(found)
    if isinstance(decisions, Mapping):
        return {int(k): int(v) for k, v in decisions.items()}
    return {i: int(v) for i, v in enumerate(decisions)}


def plot_network(
    graph: nx.Graph,
    *,
    color_by: str = "gradient",
    source: int = 0,
    decisions: Sequence[int] | Mapping[int, int] | None = None,
    labels: bool = False,
    ax: Axes | None = None,
) -> Axes:
    """Draw a network coloured by gradient (hops from ``source``) or by decision group.

    Parameters
    ----------
    graph : networkx.Graph
        Network with ``pos`` node attributes (a spring layout is used otherwise).
    color_by : {"gradient", "group", "none"}
        ``"gradient"``: hop distance from ``source``; ``"group"``: each node's decision, with
        edges inside a same-decision group drawn thick.
    source : int
        Source of the gradient.
    decisions : sequence or mapping of int, optional
        Decision of every node for ``"group"`` (default: the ``decision`` node attribute).
    labels : bool
        Draw node ids.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new figure).

    Returns
    -------
    matplotlib.axes.Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    pos = _positions(graph)
    nodes = sorted(graph.nodes)
    widths = [1.0] * graph.number_of_edges()
    if color_by == "gradient":
        values = gradient_map(graph, [source])[0]
        colors: list[float] | str = [float(values[v]) for v in nodes]
        cmap, title = "viridis", f"hops from node {source}"
    elif color_by == "group":
        dec = _decisions(graph, decisions)
        colors = [float(dec[v]) for v in nodes]
        widths = [3.0 if dec[a] == dec[b] else 0.8 for a, b in graph.edges]
        cmap, title = "tab20", f"{len(set(dec.values()))} decisions"
    elif color_by == "none":
        colors, cmap, title = "tab:blue", None, ""
    else:
        raise ValueError(f"color_by: must be 'gradient', 'group' or 'none', got {color_by!r}")
    nx.draw_networkx_edges(graph, pos, ax=ax, width=widths, edge_color="0.5")
    art = nx.draw_networkx_nodes(
        graph, pos, nodelist=nodes, node_color=colors, cmap=cmap, node_size=60, ax=ax
    )
    if color_by == "gradient":
        ax.figure.colorbar(art, ax=ax, shrink=0.7, label="hops")
    if labels:
        nx.draw_networkx_labels(graph, pos, ax=ax, font_size=6)
    ax.set_aspect("equal")
    ax.set_title(f"{graph.name or 'network'}: {title}".rstrip(": "))
    ax.set_axis_off()
    return ax


def save_figure(ax: Axes, path: str) -> None:
    """Write the figure of ``ax`` to ``path`` and release it."""
    fig = ax.figure
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


__all__ = ["plot_network", "save_figure"]
