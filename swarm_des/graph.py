"""CommGraph: who can hear whom (the range graph) and what links protocols declare.

The range graph is a networkx graph kept up to date incrementally: on each query only the
robots that moved since the last query have their neighbourhoods recomputed, and only the
edges that changed are added or removed. Static robots cost nothing. The link graph holds
the links protocols declare with ``ctx.link`` (group links, loop neighbours); an edge
stays while at least one of its ends declares it.

Both are for observers and analysis. Robots never see them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

if TYPE_CHECKING:
    from swarm_des.world import World

__all__ = ["CommGraph"]


class CommGraph:
    """The range graph and the declared link graph of one simulation.

    Parameters
    ----------
    world : World
    comm_range : float
    clock : callable, optional
        Simulated time now; with it, every appearance and disappearance of a link edge is
        kept in :attr:`link_log` as ``(t, u, v, +1 | -1)`` with ``u < v``, so the link
        graph at any past time can be rebuilt from the run's records.
    """

    def __init__(
        self, world: World, comm_range: float, clock: Callable[[], float] | None = None
    ) -> None:
        self._world = world
        self._range = comm_range
        self._range_graph = nx.Graph()
        self._range_graph.add_nodes_from(range(world.n))
        self._links = nx.Graph()
        self._links.add_nodes_from(range(world.n))
        self._fresh = False
        self._clock = clock
        self.link_log: list[tuple[float, int, int, int]] = []
        self.updates = 0
        self.recomputed = 0

    def update(self, t: float) -> None:
        """Bring the range graph up to time ``t``, touching only robots that moved."""
        world = self._world
        if self._fresh:
            dirty = np.flatnonzero(world.moved_since | world.moving)
        else:
            dirty = np.arange(world.n)
        world.moved_since[:] = False
        g = self._range_graph
        for i in dirty.tolist():
            new = {j for j, *_ in world.within(i, t, self._range)}
            old = set(g.adj[i])
            for j in old - new:
                g.remove_edge(i, j)
            for j in new - old:
                g.add_edge(i, j)
        self._fresh = True
        self.updates += 1
        self.recomputed += len(dirty)

    def range_graph(self, t: float) -> nx.Graph:
        """A snapshot copy of the range graph at ``t``, node attribute ``pos``."""
        self.update(t)
        g = nx.Graph()
        pos = self._world.positions(t)
        g.add_nodes_from((i, {"pos": (float(p[0]), float(p[1]))}) for i, p in enumerate(pos))
        g.add_edges_from(self._range_graph.edges)
        return g

    # -- declared links ----------------------------------------------------------------
    def declare(self, a: int, b: int) -> None:
        """Robot ``a`` declares a link to ``b``."""
        if a == b:
            return
        data = self._links.get_edge_data(a, b)
        if data is None:
            self._links.add_edge(a, b, by=frozenset((a,)))
            self._log_link(a, b, 1)
        else:
            data["by"] = data["by"] | {a}

    def withdraw(self, a: int, b: int) -> None:
        """Robot ``a`` withdraws its declaration of the link to ``b``."""
        data = self._links.get_edge_data(a, b)
        if data is None:
            return
        by = data["by"] - {a}
        if by:
            data["by"] = by
        else:
            self._links.remove_edge(a, b)
            self._log_link(a, b, -1)

    def _log_link(self, a: int, b: int, change: int) -> None:
        # Only edge changes are logged, not every redundant declaration: a link declared by
        # both ends is one edge, and the log stays as small as the graph's history.
        if self._clock is not None:
            self.link_log.append((self._clock(), min(a, b), max(a, b), change))

    def link_graph(self, t: float) -> nx.Graph:
        """A snapshot copy of the declared link graph, node attribute ``pos`` at ``t``."""
        g = nx.Graph()
        pos = self._world.positions(t)
        g.add_nodes_from((i, {"pos": (float(p[0]), float(p[1]))}) for i, p in enumerate(pos))
        g.add_edges_from(self._links.edges)
        return g
