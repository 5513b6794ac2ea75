"""``swarm-des run reshape``: a random loop reshapes itself into a target shape."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from protocols.reshape.protocol import ReshapeParams
from protocols.reshape.run import ReshapeOutcome, default_arena, run_reshape
from swarm_des.errors import ConfigError
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun
from swarm_des.shapes import Shape, get_shape

__all__ = ["ReshapeScenario", "reshape_summary", "run_flags", "shape_arg", "snapshot_interval"]


def run_flags(parser: argparse.ArgumentParser, *, until: float, snapshot: float) -> None:
    """Flags every loop scenario has: CSV resampling, time cap, snapshot interval."""
    parser.add_argument(
        "--resample",
        action="store_true",
        help="resample CSV shapes whose node count differs from --robots",
    )
    parser.add_argument(
        "--until", type=float, default=until, help=f"simulated-time cap (default {until:g} s)"
    )
    parser.add_argument(
        "--snapshot-interval",
        type=float,
        default=None,
        help=f"seconds between snapshots (default {snapshot:g} with --out, else none)",
    )


def snapshot_interval(args: argparse.Namespace, env: ScenarioEnv) -> float | None:
    snap = getattr(args, "snapshot_interval", None)
    if snap is None and env.out is not None:
        return 0.5
    return snap


def shape_arg(spec: str, robots: int, resample: bool) -> Shape:
    return get_shape(spec, robots, resample_to_robots=resample)


class ReshapeScenario(Scenario):
    """A random loop of N robots reshapes itself into a target shape."""

    name = "reshape"
    help = "reshape a random loop into a catalogue shape or a CSV shape (fully distributed)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--shape",
            default="star",
            help="catalogue name (airplane ... wrench) or a CSV file (default star)",
        )
        parser.add_argument(
            "--no-stretch",
            action="store_true",
            help="skip the stretch phase (the anti-tangle guard)",
        )
        run_flags(parser, until=600.0, snapshot=0.5)

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        robots = args.robots if args.robots is not None else 30
        if robots < 3:
            raise ConfigError(f"--robots: a loop needs >= 3 robots; got {robots}")
        shape = shape_arg(args.shape, robots, args.resample)
        params = ReshapeParams(stretch=not args.no_stretch)
        probe = default_arena(shape, params, env.seed)
        config = env.swarm_config(
            robots=robots,
            arena=probe,
            dormant=(0.0, 0.0),
            snapshot_interval=snapshot_interval(args, env),
        )
        out = run_reshape(shape, seed=env.seed, config=config, params=params, until=args.until)
        summary = reshape_summary(out, shape, env.seed, robots)
        return ScenarioRun(
            summary=summary,
            params=params,
            config=config,
            result=out.result,
            write_artifacts=_reshape_artifacts(out, shape, params, config.arena),
            extra_config={
                "protocol": {
                    "shape": args.shape,
                    "stretch": params.stretch,
                    "spacing": params.spacing,
                    "gain": params.gain,
                    "k_lin": params.k_lin,
                    "k_bend": params.k_bend,
                }
            },
        )


def reshape_summary(out: ReshapeOutcome, shape: Shape, seed: int, robots: int) -> dict[str, Any]:
    """JSON summary of a reshaping run."""
    m = out.result.metrics
    return {
        "robots": robots,
        "seed": seed,
        "mission": "reshape",
        "shape": shape.name,
        "shape_source": shape.source,
        "completed": out.completed,
        "final_angle_error": round(out.final_angle_error, 6),
        "loop_simple": out.simple,
        "stretch_detected_s": out.stretch_time,
        "observer_goal_s": out.observer_time,
        "robots_detected_s": out.detect_time,
        "all_stopped_s": out.end_time,
        "sim_time": out.result.sim_time,
        "stop_reason": out.result.stop_reason,
        "messages_sent": m["messages_sent"],
        "wall_s": round(out.result.wall_s, 3),
    }


def _reshape_artifacts(
    out: ReshapeOutcome, shape: Shape, params: ReshapeParams, arena: tuple[float, float]
) -> Any:
    def write(folder: Path) -> None:
        from analysis.plots_shapes import plot_shape_over_target, save_axes

        snaps = out.result.snapshots  # the animation is an output plug-in of --out
        if snaps:
            final = np.asarray(snaps[-1].positions)[out.order]
            ax = plot_shape_over_target(
                final,
                shape.scaled(params.spacing),
                title=f"{shape.name}: max angle error {out.final_angle_error:.3f} rad",
            )
            save_axes(ax, folder / "final_shape.png")

    return write
