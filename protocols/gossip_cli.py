"""``swarm-des run gossip``: max-gossip on static (echo election) or moving robots."""

from __future__ import annotations

import argparse
import math
import time

import networkx as nx

from protocols.gossip import EchoMax, GossipMax
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun
from swarm_des.simulation import Simulation

__all__ = ["GossipScenario", "gossip_arena_side"]


def gossip_arena_side(robots: int, comm_range: float, degree: float = 8.0) -> float:
    """Side of a square arena in which uniform robots have about ``degree`` neighbours."""
    return math.sqrt(robots * math.pi * comm_range**2 / degree)


class GossipScenario(Scenario):
    """Every robot learns the largest id in its component (and, static, knows it is done)."""

    name = "gossip"
    help = "max-id gossip: echo election with termination detection, or moving gossip"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--moving", action="store_true", help="robots move at random (no termination to detect)"
        )
        parser.add_argument(
            "--until",
            type=float,
            default=None,
            help="simulated-time cap (default 60 s static, 30 s moving)",
        )
        parser.add_argument(
            "--degree",
            type=float,
            default=8.0,
            help="target mean degree that sets the arena size (default 8)",
        )
        parser.add_argument(
            "--rto",
            type=float,
            default=0.2,
            help="retransmission time-out of the reliable links (s)",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        robots = args.robots if args.robots is not None else 100
        side = gossip_arena_side(robots, 0.65, args.degree)
        config = env.swarm_config(robots=robots, arena=(side, side), dormant=(0.0, 1.0))
        if args.moving:
            factory = lambda i: GossipMax()  # noqa: E731
        else:
            factory = lambda i: EchoMax(rto=args.rto)  # noqa: E731
        sim = Simulation(config, factory, seed=env.seed)
        graph0 = sim.graph.range_graph(0.0)
        until = args.until if args.until is not None else (30.0 if args.moving else 60.0)
        top = robots - 1

        def all_know(s: Simulation) -> bool:
            return all(p.best == top for p in s.protocols)

        start = time.perf_counter()
        if args.moving:
            result = sim.run(until=until, stop_when=all_know, progress=env.progress)
            converged = all_know(sim)
            detected = False
            done_time = math.nan
        else:
            result = sim.run(until=until, progress=env.progress)
            converged = _component_max_known(graph0, sim)
            detected = all(p.done for p in sim.protocols)
            done_time = max(p.done_at for p in sim.protocols) if detected else math.nan
        wall = time.perf_counter() - start
        m = result.metrics
        summary = {
            "scenario": "gossip",
            "mode": "moving" if args.moving else "static",
            "robots": robots,
            "seed": env.seed,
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
        }
        return ScenarioRun(
            summary=summary,
            config=config,
            result=result,
            extra_config={
                "protocol": {
                    "name": "gossip",
                    "moving": args.moving,
                    "rto": args.rto,
                    "until": until,
                }
            },
        )


def _component_max_known(graph: nx.Graph, sim: Simulation) -> bool:
    """Observer check: every robot's answer is the largest id of its (static) component."""
    for comp in nx.connected_components(graph):
        top = max(comp)
        if any(sim.protocols[i].best != top for i in comp):
            return False
    return True
