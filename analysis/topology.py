"""Topology of communication networks: gradients, tree-likeness, dependency, connectivity.

Pure functions over :class:`networkx.Graph` objects; nothing here runs a simulation.

Examples
--------
>>> from swarm_des.networks import load_network
>>> stats = topology_stats(load_network("30-1").to_graph())
>>> round(stats.hd_absolute, 4), round(stats.hd_relative, 4)
(64.9869, 2.672)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import networkx as nx
import numpy as np


def gradient_map(graph: nx.Graph, sources: list[int] | None = None) -> np.ndarray:
    """Hop distances from every source to every node.

    Parameters
    ----------
    graph : networkx.Graph
        Graph with integer nodes ``0..N-1``.
    sources : list of int, optional
        Sources (default: every node).

    Returns
    -------
    numpy.ndarray
        ``G[a, k]`` = hops from ``sources[a]`` to node k, ``-1`` if unreachable.
    """
    n = graph.number_of_nodes()
    srcs = list(range(n)) if sources is None else list(sources)
    out = np.full((len(srcs), n), -1, dtype=np.int64)
    for a, s in enumerate(srcs):
        for k, h in nx.single_source_shortest_path_length(graph, s).items():
            out[a, k] = h
    return out


def cycle_rank(graph: nx.Graph) -> int:
    """Number of independent cycles, ``E - N + components`` (0 for a forest)."""
    comps = nx.number_connected_components(graph) if graph.number_of_nodes() else 0
    return graph.number_of_edges() - graph.number_of_nodes() + comps


def bridge_fraction(graph: nx.Graph) -> float:
    """Fraction of edges whose removal disconnects the graph (1 for a tree)."""
    e = graph.number_of_edges()
    return sum(1 for _ in nx.bridges(graph)) / e if e else 0.0


def leaf_fraction(graph: nx.Graph) -> float:
    """Fraction of nodes of degree 1."""
    n = graph.number_of_nodes()
    return sum(1 for _, d in graph.degree if d == 1) / n if n else 0.0


def holistic_dependency(graph: nx.Graph) -> tuple[float, float, int]:
    """Holistic dependency of the reference: unnormalised betweenness, max - mean and max / mean.

    Returns
    -------
    absolute : float
        ``max - mean`` of unnormalised betweenness.
    relative : float
        ``max / mean`` (``nan`` if every betweenness is 0).
    node : int
        The (lowest-id) node of maximum betweenness.
    """
    bc = nx.betweenness_centrality(graph, normalized=False)  # Brandes, no path enumeration
    values = np.array([bc[v] for v in sorted(bc)])
    mean = float(values.mean())
    top = float(values.max())
    node = sorted(bc)[int(values.argmax())]
    return top - mean, (top / mean if mean > 0 else float("nan")), node


def algebraic_connectivity(graph: nx.Graph) -> float:
    """Second smallest Laplacian eigenvalue (0 when disconnected), by a dense solver so the
    value is deterministic."""
    n = graph.number_of_nodes()
    if n < 2:
        return 0.0
    lap = nx.laplacian_matrix(graph, nodelist=sorted(graph.nodes)).toarray().astype(float)
    return float(max(np.linalg.eigvalsh(lap)[1], 0.0))


@dataclass(frozen=True)
class TopologyStats:
    """All topology figures of one network (see :func:`topology_stats`)."""

    nodes: int
    edges: int
    components: int
    mean_degree: float
    min_degree: int
    max_degree: int
    cycle_rank: int
    bridge_fraction: float
    leaf_fraction: float
    diameter: int
    hd_absolute: float
    hd_relative: float
    hd_node: int
    algebraic_connectivity: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the record (JSON-able)."""
        return asdict(self)


def topology_stats(graph: nx.Graph) -> TopologyStats:
    """Compute every topology figure of a graph.

    The diameter is of the largest component (``-1`` for an empty graph).
    """
    n = graph.number_of_nodes()
    degrees = [d for _, d in graph.degree]
    comps = nx.number_connected_components(graph) if n else 0
    if n:
        largest = graph.subgraph(max(nx.connected_components(graph), key=len))
        diameter = nx.diameter(largest)
    else:
        diameter = -1
    hd_abs, hd_rel, hd_node = holistic_dependency(graph) if n else (0.0, float("nan"), -1)
    return TopologyStats(
        nodes=n,
        edges=graph.number_of_edges(),
        components=comps,
        mean_degree=float(np.mean(degrees)) if n else 0.0,
        min_degree=min(degrees, default=0),
        max_degree=max(degrees, default=0),
        cycle_rank=cycle_rank(graph),
        bridge_fraction=bridge_fraction(graph),
        leaf_fraction=leaf_fraction(graph),
        diameter=int(diameter),
        hd_absolute=float(hd_abs),
        hd_relative=float(hd_rel),
        hd_node=int(hd_node),
        algebraic_connectivity=algebraic_connectivity(graph),
    )
