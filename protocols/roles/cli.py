"""``swarm-des run roles``: one-to-one role assignment on a fixed network."""

from __future__ import annotations

import argparse

from protocols.roles.protocol import RolesParams
from protocols.roles.run import run_roles_sim, run_tree_roles
from protocols.roles.tree import TreeRolesParams
from swarm_des.fixed_network import network_arguments, network_config, protocol_table
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun

__all__ = ["RolesScenario"]


class RolesScenario(Scenario):
    """One-to-one role assignment on a fixed network."""

    name = "roles"
    help = "one-to-one role assignment on a fixed network"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        network_arguments(parser)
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
        parser.add_argument(
            "--method",
            choices=("claims", "tree"),
            default="claims",
            help="claims: every robot holds every claim (survives crashes); tree: tickets "
            "travel to role homes on a labelled tree (no N x N views; no crashes)",
        )
        parser.add_argument(
            "--patience",
            type=int,
            default=TreeRolesParams.patience,
            help="tree: roles a ticket ranks, minus one, before it claims any free role",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        placement, cfg = network_config(args, env)
        params: RolesParams | TreeRolesParams
        if args.method == "tree":
            params = TreeRolesParams(patience=args.patience)
            summary, _, result = run_tree_roles(
                placement, params, seed=env.seed, config=cfg, until=args.until,
                progress=env.progress,
            )  # fmt: skip
        else:
            params = RolesParams(reference=args.reference, relay=args.relay, gossip=args.gossip)
            summary, _, result = run_roles_sim(
                placement, params, seed=env.seed, config=cfg, until=args.until,
                progress=env.progress,
            )  # fmt: skip
        summary = {"scenario": "roles", "network": args.network, **summary}
        summary.pop("messages_by_kind", None)
        return ScenarioRun(
            summary=summary,
            config=cfg,
            result=result,
            extra_config=protocol_table("roles", args),
            params=params,
        )
