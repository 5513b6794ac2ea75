"""``swarm-des run gossip``: max-gossip on static (echo election) or moving robots."""

from __future__ import annotations

import argparse
import math

from protocols.gossip.run import gossip_arena_side, run_gossip
from swarm_des.config import positive_flag
from swarm_des.errors import ConfigError
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun

__all__ = ["GossipScenario"]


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
            type=positive_flag,
            default=8.0,
            help="target mean degree that sets the arena size (default 8)",
        )
        parser.add_argument(
            "--rto",
            type=positive_flag,
            default=0.2,
            help="retransmission time-out of the reliable links (s)",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        robots = args.robots if args.robots is not None else 100
        if robots < 1:
            raise ConfigError(f"--robots: must be >= 1; got {robots}")
        if not (math.isfinite(args.degree) and args.degree > 0):
            raise ConfigError(f"--degree: must be a finite number > 0; got {args.degree}")
        side = gossip_arena_side(robots, 0.65, args.degree)
        config = env.swarm_config(robots=robots, arena=(side, side), dormant=(0.0, 1.0))
        summary, _, result = run_gossip(
            config,
            moving=args.moving,
            rto=args.rto,
            seed=env.seed,
            until=args.until,
            progress=env.progress,
        )
        until = summary.pop("until")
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
