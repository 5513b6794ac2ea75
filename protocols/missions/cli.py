"""``swarm-des run full | loop-first``: the five-stage missions."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from protocols.reshape.cli import run_flags, shape_arg
from swarm_des.errors import ConfigError
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun
from swarm_des.shapes import Shape, catalogue_names, resample

__all__ = ["FullScenario", "LoopFirstScenario"]


def _shape_options(spec: str, robots: int, resample: bool) -> list[Shape]:
    names = [x.strip() for x in spec.split(",") if x.strip()]
    if not names:
        raise ConfigError(f"--shapes: expected catalogue names or CSV paths; got {spec!r}")
    shapes = [shape_arg(x, robots, resample) for x in names]
    seen = [s.name for s in shapes]
    if len(set(seen)) != len(seen):
        raise ConfigError(f"--shapes: the options must differ; got {', '.join(seen)}")
    return shapes


class FullScenario(Scenario):
    """The five stages of demo 1: aggregate, decide the shape, roles, ordered loop, reshape."""

    name = "full"
    help = "full mission: aggregate, decide the shape, assign roles, form the loop, reshape"
    mission = "full"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--shapes",
            default=",".join(catalogue_names()),
            help="comma-separated options: catalogue names or CSV files "
            "(default: the 11 catalogue shapes)",
        )
        parser.add_argument(
            "--seed-fraction",
            type=float,
            default=0.1,
            help="fraction of aggregation seed robots (default 0.1)",
        )
        parser.add_argument(
            "--cycles", type=int, default=1, help="repeat the mission this many times (default 1)"
        )
        if self.mission == "full":  # (loop-first assigns its roles on the loop)
            parser.add_argument(
                "--roles-method",
                choices=("claims", "tree"),
                default="claims",
                help="role stage: claims (every robot holds every claim; survives crashes) or "
                "tree (tickets to role homes on a labelled tree; no crashes)",
            )
        run_flags(parser, until=3000.0, snapshot=1.0)
        parser.add_argument(
            "--stall",
            type=float,
            default=300.0,
            help="end the run as stalled after this many simulated seconds without progress "
            "of any live robot (default 300 s); with it --until inf is accepted",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        from protocols.missions.run import mission_config, run_mission

        robots = args.robots if args.robots is not None else 30
        if robots < 3:
            raise ConfigError(f"--robots: a loop needs >= 3 robots; got {robots}")
        if not 0.0 <= args.seed_fraction <= 1.0:
            raise ConfigError(f"--seed-fraction: must be in [0, 1]; got {args.seed_fraction}")
        if args.cycles < 1:
            raise ConfigError(f"--cycles: must be >= 1; got {args.cycles}")
        shapes = _shape_options(args.shapes, robots, args.resample)
        snap = args.snapshot_interval
        if snap is None and env.out is not None:
            snap = 1.0
        base = mission_config(robots, shapes)
        config = env.swarm_config(robots=robots, arena=base.arena, snapshot_interval=snap)
        mission = self.mission
        if getattr(args, "roles_method", "claims") == "tree":
            mission = "full-tree"
        out = run_mission(
            shapes,
            seed=env.seed,
            config=config,
            seed_fraction=args.seed_fraction,
            until=args.until,
            progress=env.progress,
            mission=mission,
            cycles=args.cycles,
            stall=args.stall,
        )
        m = out.result.metrics
        summary = {
            "robots": robots,
            "seed": env.seed,
            "mission": mission,
            "completed": out.completed,
            "robots_live": out.live,
            "shape": out.shape,
            "options": [s.name for s in shapes],
            "stage_times": out.stage_times,
            "final_angle_error": None
            if out.final_angle_error is None
            else round(out.final_angle_error, 6),
            "roles_in_order": out.roles_in_order,
            "loop_simple": out.simple,
            "loop_turning": out.turning,
            "sim_time": out.result.sim_time,
            "stop_reason": out.result.stop_reason,
            **out.stall,
            "messages_sent": m["messages_sent"],
            "messages_lost": m["messages_lost"],
            "wall_s": round(out.result.wall_s, 3),
        }
        return ScenarioRun(
            summary=summary,
            config=config,
            result=out.result,
            write_artifacts=_mission_artifacts(out, shapes, config.arena),
            extra_config={
                "protocol": {
                    "mission": mission,
                    "shapes": [s.source for s in shapes],
                    "seed_fraction": args.seed_fraction,
                }
            },
        )


class LoopFirstScenario(FullScenario):
    """demo 2's order: aggregate into a loop, decide the shape, roles on the loop, reshape."""

    name = "loop-first"
    help = "loop-first mission: aggregate into a loop, decide, assign roles on it, reshape"
    mission = "loop-first"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        super().add_arguments(parser)
        parser.add_argument(
            "--loop-roles",
            choices=("consensus", "wave"),
            default="consensus",
            help="consensus: decision and shifted role consensus on the loop (demo 2); "
            "wave: decision on the sensed network, roles in loop order by one wave",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        self.mission = "loop-first" if args.loop_roles == "consensus" else "loop-first-wave"
        return super().run(args, env)


def _mission_artifacts(out: Any, shapes: list[Shape], arena: tuple[float, float]) -> Any:
    def write(folder: Path) -> None:
        from analysis.shape_image import write_shape_over_target

        # the animation and the replay are --out's output plug-ins (analysis.animation,
        # analysis.replay), the same for every scenario
        snaps = out.result.snapshots
        if not snaps:
            return
        if out.shape is not None and out.order:
            shape = shapes[out.decided]
            if len(out.by_role) != shape.n:  # robots crashed: the shape for the live ones
                shape = Shape(shape.name, resample(shape.points, len(out.by_role)), shape.source)
            final = np.asarray(snaps[-1].positions)[out.by_role]
            err = out.final_angle_error
            write_shape_over_target(
                final,
                shape.scaled(0.52),
                folder / "final_shape.png",
                title=f"{out.shape}: max angle error {err:.3f} rad",
            )

    return write
