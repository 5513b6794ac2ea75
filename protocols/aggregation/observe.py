"""Observer-side predicates and measurements of aggregation (never used by robots).

The observer may read every robot's protocol and the link graph, but only to measure:
these functions decide when the reference's global stop test first held (one group
of all robots, connected) and check the acceptance invariants at the end of a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from protocols.aggregation.messages import CHAIN, MEMBER

__all__ = [
    "AggregationWatch",
    "alive_ids",
    "group_graph",
    "is_aggregated",
    "belief_conflicts",
    "shape_ok",
    "spacing_stats",
]


def alive_ids(sim: Any) -> list[int]:
    """Ids of the robots that have not crashed."""
    return [r.id for r in sim.robots if not r.crashed]


def group_graph(sim: Any) -> nx.Graph:
    """The declared link graph restricted to the live robots (positions as ``pos``)."""
    g = sim.graph.link_graph(sim.now)
    return g.subgraph(alive_ids(sim)).copy()


def _one_group(sim: Any, chained: bool) -> bool:
    ids = alive_ids(sim)
    if not ids:
        return False
    protos = sim.protocols
    gid = protos[ids[0]].gid
    if gid < 0:
        return False
    ok_states = (CHAIN,) if chained else (MEMBER, CHAIN)
    return all(protos[i].gid == gid and protos[i].state in ok_states for i in ids)


def shape_ok(g: nx.Graph, formation: str) -> bool:
    """Whether the link graph has the formation's topology.

    ``network``: connected; ``line``: one simple path; ``loop``: one simple cycle.
    """
    n = g.number_of_nodes()
    if n == 0 or not nx.is_connected(g):
        return False
    if formation == "network":
        return True
    degrees = [d for _, d in g.degree()]
    if formation == "line":
        return g.number_of_edges() == n - 1 and max(degrees) <= 2
    if formation == "loop":
        return n >= 3 and g.number_of_edges() == n and all(d == 2 for d in degrees)
    raise ValueError(f"shape_ok.formation: unknown formation {formation!r}")


def is_aggregated(sim: Any, formation: str = "network") -> bool:
    """The global predicate: every live robot in one group, with the formation's topology."""
    chained = formation != "network"
    if not _one_group(sim, chained):
        return False
    return shape_ok(group_graph(sim), formation)


def belief_conflicts(sim: Any) -> int:
    """Number of distinct group ids believed by in-group robots, minus one (0 is good)."""
    gids = {
        p.gid
        for r, p in zip(sim.robots, sim.protocols, strict=True)
        if not r.crashed and p.state in (MEMBER, CHAIN) and p.gid >= 0
    }
    return max(0, len(gids) - 1)


def spacing_stats(g: nx.Graph) -> dict[str, float]:
    """Minimum, mean and maximum link length of a graph with ``pos`` node attributes."""
    if g.number_of_edges() == 0:
        return {"min": math.nan, "mean": math.nan, "max": math.nan}
    pos = nx.get_node_attributes(g, "pos")
    d = np.array([math.dist(pos[a], pos[b]) for a, b in g.edges])
    return {"min": float(d.min()), "mean": float(d.mean()), "max": float(d.max())}


@dataclass
class AggregationWatch:
    """A ``stop_when`` predicate that also remembers when things first happened.

    Parameters
    ----------
    formation : str
        Which topology counts as aggregated.
    hold : float
        After the global predicate first holds, stop once every live robot has detected the
        stage end itself, or ``hold`` seconds later, whichever comes first.
    """

    formation: str = "network"
    hold: float = 10.0
    aggregated_at: float | None = None
    detected_at: float | None = None
    all_detected_at: float | None = None
    inside: bool = True
    _checks: int = field(default=0, repr=False)

    def __call__(self, sim: Any) -> bool:
        now = sim.now
        self._checks += 1
        if self._checks % 20 == 0:  # robots never leave the arena (measured, not assumed)
            self.inside = self.inside and _inside(sim)
        protos = [sim.protocols[i] for i in alive_ids(sim)]
        if self.detected_at is None:
            times = [p.detected_at for p in protos if p.detected_at is not None]
            if times:
                self.detected_at = min(times)
        if self.aggregated_at is None and is_aggregated(sim, self.formation):
            self.aggregated_at = now
        if self.aggregated_at is None:
            return False
        if all(p.detected_at is not None for p in protos):
            self.all_detected_at = max(p.detected_at for p in protos)
            return True
        return now - self.aggregated_at >= self.hold


def _inside(sim: Any) -> bool:
    pos = sim.world.positions(sim.now)
    w, h = sim.config.arena
    eps = 1e-9
    return bool(
        np.all(pos[:, 0] >= -eps)
        and np.all(pos[:, 0] <= w + eps)
        and np.all(pos[:, 1] >= -eps)
        and np.all(pos[:, 1] <= h + eps)
    )
