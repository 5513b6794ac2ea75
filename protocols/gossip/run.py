"""Set-up and runner of the gossip scenario: static echo election or moving gossip."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import networkx as nx

from protocols.gossip.protocol import EchoMax, GossipMax
from swarm_des.config import SwarmConfig
from swarm_des.simulation import Simulation
from swarm_des.trace import RunResult

__all__ = ["gossip_arena_side", "run_gossip"]


def gossip_arena_side(robots: int, comm_range: float, degree: float = 8.0) -> float:
    """Side of a square arena in which uniform robots have about ``degree`` neighbours."""
    return math.sqrt(robots * math.pi * comm_range**2 / degree)


def run_gossip(
    config: SwarmConfig,
    *,
    moving: bool = False,
    rto: float = 0.1,
    seed: int = 0,
    until: float | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> tuple[dict[str, Any], Simulation, RunResult]:
    """Run max-id gossip and summarise it.

    Parameters
    ----------
    config : SwarmConfig
        The swarm (robots, arena, radio, faults).
    moving : bool
        Moving gossip (:class:`GossipMax`) instead of the static echo election
        (:class:`EchoMax`, with termination detection).
    rto : float
        Retransmission time-out of the echo election's reliable links, in seconds.
    seed : int
        Root seed.
    until : float, optional
        Simulated-time cap (default 30 s moving, 60 s static).
    progress : callable, optional
        Progress reporter for :meth:`Simulation.run`.

    Returns
    -------
    summary : dict
        JSON-ready figures: convergence, detection, messages, components.
    sim : Simulation
        The finished simulation.
    result : RunResult
        Its result (trace, metrics).
    """
    robots = config.robots
    if moving:
        factory = lambda i: GossipMax()  # noqa: E731
    else:
        factory = lambda i: EchoMax(rto=rto)  # noqa: E731
    sim = Simulation(config, factory, seed=seed)
    graph0 = sim.graph.range_graph(0.0)
    until = until if until is not None else (30.0 if moving else 60.0)
    top = robots - 1

    def all_know(s: Simulation) -> bool:
        return all(p.best == top for p in s.protocols)

    start = time.perf_counter()
    if moving:
        result = sim.run(until=until, stop_when=all_know, progress=progress)
        converged = all_know(sim)
        detected = False
        done_time = math.nan
    else:
        result = sim.run(until=until, progress=progress)
        converged = _component_max_known(graph0, sim)
        detected = all(p.done for p in sim.protocols)
        done_time = max(p.done_at for p in sim.protocols) if detected else math.nan
    wall = time.perf_counter() - start
    m = result.metrics
    summary = {
        "scenario": "gossip",
        "mode": "moving" if moving else "static",
        "robots": robots,
        "seed": seed,
        "sim_time": result.sim_time,
        "wall_s": round(wall, 6),
        "events": result.events,
        "messages_sent": m["messages_sent"],
        "messages_delivered": m["messages_delivered"],
        "messages_lost": m["messages_lost"],
        "converged": converged,
        "detected": detected,
        "done_time": None if math.isnan(done_time) else done_time,
        "components": nx.number_connected_components(graph0),
        "stop_reason": result.stop_reason,
        "until": until,
    }
    return summary, sim, result


def _component_max_known(graph: nx.Graph, sim: Simulation) -> bool:
    """Observer check: every robot's answer is the largest id of its (static) component."""
    for comp in nx.connected_components(graph):
        top = max(comp)
        if any(sim.protocols[i].best != top for i in comp):
            return False
    return True
