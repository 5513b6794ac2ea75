"""``swarm-des run consensus`` and ``swarm-des run roles`` on a fixed network."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from protocols.consensus import ConsensusParams
from protocols.consensus_run import ConsensusMetrics, run_consensus_sim
from protocols.roles import RolesParams
from protocols.roles_run import run_roles_sim
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.networks import Placement, load_network, place_network
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun
from swarm_des.trace import atomic_write_text

__all__ = ["ConsensusScenario", "RolesScenario", "network_config"]


def _network_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--network",
        default="30-1",
        help="a shipped network name (e.g. 100-1) or a network file (default 30-1)",
    )
    parser.add_argument(
        "--until", type=float, default=600.0, help="simulated-time cap in seconds (default 600)"
    )


def network_config(args: argparse.Namespace, env: ScenarioEnv) -> tuple[Placement, SwarmConfig]:
    """Place the robots of ``--network`` and build the run's config from the common flags."""
    net = load_network(args.network)
    placement = place_network(net)
    robots = getattr(args, "robots", None)
    if robots is not None and robots != net.size:
        raise ConfigError(
            f"--robots: network {args.network} has {net.size} robots; got {robots} "
            f"(leave --robots out with --network)"
        )
    args.robots = net.size
    cfg = env.swarm_config(
        robots=net.size,
        arena=placement.arena,
        comm_range=placement.comm_range,
        sensing_range=placement.comm_range,
        dormant=(0.0, 0.0),
    )
    return placement, cfg


def _metrics_csv(metrics: ConsensusMetrics) -> str:
    rows = ["time,groups,entropy_sum,agreeing"]
    for t, g, h, a in zip(
        metrics.times, metrics.groups, metrics.entropy_sum, metrics.agreeing, strict=True
    ):
        rows.append(f"{t!r},{g},{h!r},{a!r}")
    return "\n".join(rows) + "\n"


class ConsensusScenario(Scenario):
    """Collective decision making on a fixed network (free-running or round-synchronised)."""

    name = "consensus"
    help = "probabilistic collective decision making on a fixed network"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        _network_arguments(parser)
        parser.add_argument("--decisions", type=int, default=30, help="options d (default 30)")
        parser.add_argument(
            "--mode",
            choices=("async", "rounds"),
            default="async",
            help="async: free-running (Mode B, default); rounds: round-synchronised (Mode A)",
        )
        parser.add_argument(
            "--no-tie-break", action="store_true", help="no deterministic group-weight tie-break"
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        if args.decisions < 2:
            raise ConfigError(f"--decisions: must be >= 2; got {args.decisions}")
        placement, cfg = network_config(args, env)
        if args.mode == "rounds":
            from protocols.consensus_rounds import run_rounds_sim

            summary, _, result = run_rounds_sim(
                placement, args.decisions, seed=env.seed, config=cfg, until=args.until
            )
            artifacts = None
        else:
            params = ConsensusParams(decisions=args.decisions, tie_break=not args.no_tie_break)
            summary, _, result, metrics = run_consensus_sim(
                placement,
                params,
                seed=env.seed,
                config=cfg,
                until=args.until,
                progress=env.progress,
            )

            def artifacts(out: Path) -> None:
                atomic_write_text(out / "metrics.csv", _metrics_csv(metrics))

        summary = {"scenario": "consensus", "network": args.network, **summary}
        summary.pop("messages_by_kind", None)
        return ScenarioRun(
            summary=summary,
            config=cfg,
            result=result,
            write_artifacts=artifacts,
            extra_config=_protocol_table("consensus", args),
        )


class RolesScenario(Scenario):
    """One-to-one role assignment on a fixed network."""

    name = "roles"
    help = "one-to-one role assignment on a fixed network"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        _network_arguments(parser)
        parser.add_argument(
            "--relay", choices=("gradient", "flood"), default="gradient", help="relay rule"
        )
        parser.add_argument(
            "--reference",
            action="store_true",
            help="reference-faithful relay: no retransmission, >= ties, sticky done",
        )
        parser.add_argument(
            "--gossip", type=int, default=4, help="anti-entropy period in ticks (0 = none)"
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        placement, cfg = network_config(args, env)
        params = RolesParams(reference=args.reference, relay=args.relay, gossip=args.gossip)
        summary, _, result = run_roles_sim(
            placement, params, seed=env.seed, config=cfg, until=args.until, progress=env.progress
        )
        summary = {"scenario": "roles", "network": args.network, **summary}
        summary.pop("messages_by_kind", None)
        return ScenarioRun(
            summary=summary, config=cfg, result=result, extra_config=_protocol_table("roles", args)
        )


def _protocol_table(name: str, args: argparse.Namespace) -> dict[str, Any]:
    keys = ("network", "decisions", "mode", "relay", "reference", "gossip", "until")
    table: dict[str, Any] = {"name": name}
    for k in keys:
        if hasattr(args, k):
            table[k] = getattr(args, k)
    return {"protocol": table}
