"""``swarm-des run aggregate``: stage 1 of the mission, into a network, a line or a loop."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocols.aggregation.observe import group_graph
from protocols.aggregation.protocol import FORMATIONS, AggregationParams
from protocols.aggregation.run import arena_side, run_aggregation
from swarm_des.errors import ConfigError
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun

__all__ = ["AggregateScenario"]


class AggregateScenario(Scenario):
    """Dormant / active / in-group robots gather into one group (network, line or loop)."""

    name = "aggregate"
    help = "aggregation into one network, line or loop (fully distributed)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--formation", choices=FORMATIONS, default="network")
        parser.add_argument(
            "--seed-fraction",
            type=float,
            default=0.1,
            help="fraction of seed robots (default 0.1, at least one; 0 = no seed mechanism)",
        )
        parser.add_argument(
            "--until", type=float, default=600.0, help="simulated-time cap (default 600 s)"
        )
        parser.add_argument(
            "--snapshot-interval",
            type=float,
            default=None,
            help="seconds between snapshots (default 0.5 with --out, else none)",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        robots = args.robots if args.robots is not None else 30
        if robots < 2:
            raise ConfigError(f"--robots: must be >= 2 for aggregation; got {robots}")
        if not 0.0 <= args.seed_fraction <= 1.0:
            raise ConfigError(f"--seed-fraction: must be in [0, 1]; got {args.seed_fraction}")
        side = arena_side(robots)
        snap = args.snapshot_interval
        if snap is None and env.out is not None:
            snap = 0.5
        config = env.swarm_config(robots=robots, arena=(side, side), snapshot_interval=snap)
        params = AggregationParams(formation=args.formation)
        run = run_aggregation(
            config,
            params,
            seed=env.seed,
            seed_fraction=args.seed_fraction,
            until=args.until,
            progress=env.progress,
        )
        final = group_graph(run.sim)
        arena = config.arena

        def write_artifacts(out: Path) -> None:
            from analysis.plots_swarm import plot_final_network, save_axes

            # the animation is an output plug-in of --out (analysis.animation)
            ax = plot_final_network(
                final, arena=arena, title=f"{args.formation}, N = {robots}, seed {env.seed}"
            )
            save_axes(ax, out / "final_network.png")

        return ScenarioRun(
            summary=run.summary,
            params=params,
            config=config,
            result=run.result,
            write_artifacts=write_artifacts,
            extra_config={
                "protocol": {"formation": args.formation, "seed_fraction": args.seed_fraction}
            },
        )
