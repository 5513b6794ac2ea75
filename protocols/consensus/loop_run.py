"""Set-up and runner of decision making and role assignment on a closed loop."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import networkx as nx
import numpy as np

from protocols.consensus.loop import LoopRobot
from protocols.consensus.protocol import ConsensusParams
from swarm_des.config import SwarmConfig
from swarm_des.networks import place_graph

__all__ = ["place_loop", "run_loop_sim"]


def place_loop(n: int, spacing: float = 0.52, comm_range: float = 0.65) -> Any:
    """Robots on a circle with neighbour spacing ``spacing``: only loop neighbours in range."""
    radius = spacing / (2 * math.sin(math.pi / n))
    ring = nx.cycle_graph(n)
    for i in range(n):
        a = 2 * math.pi * i / n
        ring.nodes[i]["pos"] = (radius * math.cos(a), radius * math.sin(a))
    return place_graph(ring, comm_range=comm_range)


def run_loop_sim(
    n: int,
    *,
    roles: bool = True,
    decisions: int = 11,
    seed: int = 0,
    ring: Sequence[int] | None = None,
    params: ConsensusParams | None = None,
    config: SwarmConfig | None = None,
    initial: np.ndarray | None = None,
    until: float = 600.0,
) -> tuple[dict[str, Any], Any, Any]:
    """Run loop decision making or role assignment.

    Parameters
    ----------
    n : int
        Robots on the loop (>= 3).
    ring : sequence of int, optional
        Robot ids in loop order (default 0..n-1); position k of the circle holds ``ring[k]``.
    """
    from swarm_des.simulation import Simulation

    if n < 3:
        raise ValueError(f"n: a loop needs at least 3 robots, got {n}")
    order = list(range(n)) if ring is None else [int(x) for x in ring]
    if sorted(order) != list(range(n)):
        raise ValueError("ring: must be a permutation of 0..n-1")
    d = n if roles else decisions
    prm = replace(params or ConsensusParams(decisions=d), decisions=d)
    placement = place_loop(n)
    positions = np.empty((n, 2))
    position_of = {rid: k for k, rid in enumerate(order)}
    for rid, k in position_of.items():
        positions[rid] = placement.positions[k]
    cfg = config if config is not None else placement.swarm_config(awake=True)

    def factory(i: int) -> LoopRobot:
        k = position_of[i]
        row = None if initial is None else initial[i]
        return LoopRobot(prm, order[(k - 1) % n], order[(k + 1) % n], k, roles, row)

    sim = Simulation(cfg, factory, seed=seed, positions=positions)
    start = time.perf_counter()
    result = sim.run(until=until, stop_when=lambda s: all(r.committed >= 0 for r in _live(s)))
    wall = time.perf_counter() - start
    robots = _live(sim)  # a crashed robot never commits: agreement is among the live ones
    done = all(r.committed >= 0 for r in robots)
    values = {r.committed for r in robots}
    final = [r.role for r in robots] if roles else [r.committed for r in robots]
    commit_time = max(r.commit_time for r in robots) if done else math.nan
    summary = {
        "robots": n,
        "roles": roles,
        "seed": seed,
        "agreement": bool(done and len(values) == 1),
        "bijection": bool(done and sorted(final) == list(range(n))) if roles else None,
        "final": final,
        "commit_time": None if math.isnan(commit_time) else float(commit_time),
        "periods": None if math.isnan(commit_time) else float(commit_time / cfg.control_period),
        "messages_sent": result.metrics["messages_sent"],
        "stop_reason": result.stop_reason,
        "crashed": n - len(robots),
        "wall_s": round(wall, 6),
    }
    return summary, sim, result


def _live(sim: Any) -> list[LoopRobot]:
    """The protocols of the robots that have not crashed (observer side)."""
    return [p for p, ctx in zip(sim.protocols, sim.robots, strict=True) if not ctx.crashed]
