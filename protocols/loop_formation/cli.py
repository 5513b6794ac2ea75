"""``swarm-des run loop-formation``: robots with given roles climb into an ordered loop."""

from __future__ import annotations

import argparse

from protocols.loop_formation.protocol import LoopFormationParams
from protocols.loop_formation.run import loop_arena_side, run_loop_formation
from swarm_des.errors import ConfigError
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun

__all__ = ["LoopFormationScenario"]


class LoopFormationScenario(Scenario):
    """Loop formation alone: random roles (from the seed), random start, measured outcome."""

    name = "loop-formation"
    help = "robots with random roles disperse and climb into a loop in role order"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--until", type=float, default=900.0, help="simulated-time cap (default 900 s)"
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        robots = args.robots if args.robots is not None else 30
        if robots < 3:
            raise ConfigError(f"--robots: a loop needs >= 3 robots; got {robots}")
        params = LoopFormationParams()
        side = loop_arena_side(robots, params.spacing)
        config = env.swarm_config(robots=robots, arena=(side, side), dormant=(0.0, 0.0))
        out = run_loop_formation(
            robots, seed=env.seed, config=config, params=params, until=args.until
        )
        m = out.result.metrics
        summary = {
            "scenario": "loop-formation",
            "robots": robots,
            "seed": env.seed,
            "completed": out.completed,
            "loop_simple": out.simple,
            "loop_turning": out.turning,
            "observer_formed_s": out.observer_time,
            "founder_detected_s": out.detect_time,
            "all_stopped_s": out.end_time,
            "side_min_mean_max": list(out.sides),
            "sim_time": out.result.sim_time,
            "stop_reason": out.result.stop_reason,
            "messages_sent": m["messages_sent"],
        }
        return ScenarioRun(
            summary=summary,
            params=params,
            config=config,
            result=out.result,
            extra_config={"protocol": {"name": "loop-formation", "until": args.until}},
        )
