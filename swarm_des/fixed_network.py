"""Command-line set-up shared by the scenarios that run on a fixed network.

``--network NAME|FILE`` places the robots of a shipped or user network; every robot is awake
from t = 0 and does not move, as the decision and role stages assume.
"""

from __future__ import annotations

import argparse
from typing import Any

from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.graph_files import is_graph_file, read_graph_file
from swarm_des.networks import Placement, load_network, place_graph, place_network
from swarm_des.scenario import ScenarioEnv

__all__ = ["network_arguments", "network_config", "protocol_table"]


def network_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--network",
        default="30-1",
        help="a shipped network name (e.g. 100-1), a network file, or a graph file: "
        ".graphml (x, y node attributes), .edges/.edgelist/.csv edge list (default 30-1)",
    )
    parser.add_argument(
        "--until", type=float, default=600.0, help="simulated-time cap in seconds (default 600)"
    )


def network_config(args: argparse.Namespace, env: ScenarioEnv) -> tuple[Placement, SwarmConfig]:
    """Place the robots of ``--network`` and build the run's config from the common flags."""
    if is_graph_file(args.network):  # GraphML or an edge list
        placement = place_graph(read_graph_file(args.network))
    else:
        placement = place_network(load_network(args.network))
    size = len(placement.positions)
    robots = getattr(args, "robots", None)
    if robots is not None and robots != size:
        raise ConfigError(
            f"--robots: network {args.network} has {size} robots; got {robots} "
            f"(leave --robots out with --network)"
        )
    args.robots = size
    cfg = env.swarm_config(
        robots=size,
        arena=placement.arena,
        comm_range=placement.comm_range,
        sensing_range=placement.comm_range,
        dormant=(0.0, 0.0),
    )
    return placement, cfg


def protocol_table(name: str, args: argparse.Namespace) -> dict[str, Any]:
    """The ``[protocol]`` table of ``config.toml``: the scenario name and its flags."""
    keys = (
        "network", "decisions", "mode", "forced", "stubborn", "leader", "relay", "reference",
        "gossip", "method", "patience", "until",
    )  # fmt: skip
    table: dict[str, Any] = {"name": name}
    for k in keys:
        if hasattr(args, k):
            table[k] = getattr(args, k)
    return {"protocol": table}
