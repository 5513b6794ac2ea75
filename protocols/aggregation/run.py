"""One aggregation run, end to end: build the swarm, run it, measure it.

Shared by the ``swarm-des run aggregate`` scenario, the tests and the benchmarks, so that all
three mean the same run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np

from protocols.aggregation.observe import (
    AggregationWatch,
    belief_conflicts,
    group_graph,
    is_aggregated,
    shape_ok,
    spacing_stats,
)
from protocols.aggregation.protocol import AggregationParams, AggregationProtocol
from swarm_des.config import SwarmConfig
from swarm_des.rng import RngTree
from swarm_des.simulation import Simulation
from swarm_des.trace import RunResult

__all__ = [
    "AggregationRun",
    "arena_side",
    "choose_seeds",
    "make_factory",
    "run_aggregation",
    "topology_record",
]


def arena_side(robots: int) -> float:
    """The reference demos' arena side ``8 (N / 30) ** (1 / 1.3)``."""
    return 8.0 * (robots / 30.0) ** (1.0 / 1.3)


def choose_seeds(robots: int, fraction: float, seed: int) -> frozenset[int]:
    """The seed robots: ``min(max(int(f N), 1), N)`` of them, drawn once from the run's seed.

    A fraction of 0 turns the seed mechanism off (every pair may found a group); the
    protocol is then built with every robot a seed.
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"seed_fraction: must be in [0, 1]; got {fraction!r}")
    if fraction == 0.0:
        return frozenset(range(robots))
    count = min(max(int(fraction * robots), 1), robots)
    rng = RngTree(seed).subsystem("aggregation/seeds")
    return frozenset(int(i) for i in rng.choice(robots, size=count, replace=False))


def make_factory(
    params: AggregationParams, seeds: frozenset[int]
) -> Callable[[int], AggregationProtocol]:
    """``factory(robot_id)`` for :class:`~swarm_des.simulation.Simulation`."""
    if params.formation == "network":
        cls: type[AggregationProtocol] = AggregationProtocol
    else:
        from protocols.aggregation.chain import ChainAggregation

        cls = ChainAggregation

    def factory(i: int) -> AggregationProtocol:
        return cls(params, seed=i in seeds)

    return factory


def topology_record(g: nx.Graph) -> dict[str, Any]:
    """Mean degree, cycle rank, diameter (and a few more) of the final link graph."""
    try:
        from analysis.topology import topology_stats
    except ImportError:  # the analysis package is optional for a run
        topology_stats = None
    if topology_stats is not None and g.number_of_nodes():
        s = topology_stats(g)
        return {
            "nodes": s.nodes,
            "edges": s.edges,
            "components": s.components,
            "mean_degree": s.mean_degree,
            "cycle_rank": s.cycle_rank,
            "diameter": s.diameter,
        }
    n = g.number_of_nodes()
    comps = nx.number_connected_components(g) if n else 0
    largest = g.subgraph(max(nx.connected_components(g), key=len)) if n else g
    return {
        "nodes": n,
        "edges": g.number_of_edges(),
        "components": comps,
        "mean_degree": 2.0 * g.number_of_edges() / n if n else 0.0,
        "cycle_rank": g.number_of_edges() - n + comps,
        "diameter": nx.diameter(largest) if n else -1,
    }


@dataclass
class AggregationRun:
    """The outcome of :func:`run_aggregation`: summary, the simulation and its result."""

    summary: dict[str, Any]
    sim: Simulation
    result: RunResult
    watch: AggregationWatch


def run_aggregation(
    config: SwarmConfig,
    params: AggregationParams,
    *,
    seed: int = 0,
    seed_fraction: float = 0.1,
    until: float = 600.0,
    hold: float = 10.0,
    progress: Callable[[float, float], None] | None = None,
    keep_trace: bool = True,
) -> AggregationRun:
    """Run aggregation until every robot detected the end (or ``until``) and measure it.

    Parameters
    ----------
    config : SwarmConfig
        The swarm (``snapshot_interval`` set for an animation).
    params : AggregationParams
        Protocol parameters, including the formation.
    seed : int
        Root seed of the run (also draws the seed robots).
    seed_fraction : float
        Fraction of seed robots; 0 turns the seed mechanism off.
    until : float
        Simulated-time cap.
    hold : float
        After the observer predicate first holds, stop at the latest this much later.

    Returns
    -------
    AggregationRun
        ``summary`` holds the JSON keys of the ``aggregate`` scenario.
    """
    seeds = choose_seeds(config.robots, seed_fraction, seed)
    sim = Simulation(config, make_factory(params, seeds), seed=seed, keep_trace=keep_trace)
    watch = AggregationWatch(formation=params.formation, hold=hold)
    result = sim.run(until=until, stop_when=watch, check_interval=0.1, progress=progress)
    g = group_graph(sim)
    final = is_aggregated(sim, params.formation)
    protos = sim.protocols
    sent = result.metrics.get("messages_sent", 0)
    summary: dict[str, Any] = {
        "robots": config.robots,
        "formation": params.formation,
        "seed": seed,
        "seed_robots": 0 if seed_fraction == 0.0 else len(seeds),
        "aggregated": watch.aggregated_at is not None,
        "aggregated_at_end": final,
        "aggregation_time": watch.aggregated_at,
        "detected_time": watch.detected_at,
        "all_detected_time": watch.all_detected_at,
        "groups_formed": int(sum(p.groups_founded for p in protos)),
        "disbands": len({g for p in protos for g in p.disbanded}),  # groups, not floods
        "messages_sent": int(sent),
        "shape_ok": shape_ok(g, params.formation) if g.number_of_nodes() else False,
        "belief_conflicts": belief_conflicts(sim),
        "inside_arena": watch.inside,
        "spacing": spacing_stats(g),
        "final_network": topology_record(g),
        "sim_time": result.sim_time,
        "wall_s": result.wall_s,
        "stop_reason": result.stop_reason,
    }
    for key in ("aggregation_time", "detected_time", "all_detected_time"):
        v = summary[key]
        summary[key] = None if v is None or not math.isfinite(v) else round(float(v), 6)
    summary["spacing"] = {k: (None if np.isnan(v) else v) for k, v in summary["spacing"].items()}
    return AggregationRun(summary=summary, sim=sim, result=result, watch=watch)
