"""Render cost of the README demo, measured side by side with its simulation in one run.

Runs ``swarm-des run full --robots 30 --seed 1`` in-process (the CLI's own config), then
times each thing ``--out`` writes from that run: the run data tables, the animation (MP4
when the video extra is installed, and GIF), the replay page. Then it runs the whole demo
command with ``--out`` as a separate process and compares its wall time with the
simulation wall time that the process reports in its summary. Prints ratios:

- render wall / simulation wall (goal <= 1.0, for the animation the demo writes);
- demo command wall / its simulation wall (goal < 2.0).

Usage: ``python3 bench/render.py [--robots 30] [--seed 1]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.animation import animate_frames, video_available  # noqa: E402
from analysis.frames import RunFrames, decision_notes  # noqa: E402
from analysis.replay import NAMES, write_replay  # noqa: E402
from protocols.missions.run import mission_config, run_mission  # noqa: E402
from swarm_des.config import SwarmConfig  # noqa: E402
from swarm_des.rundata import message_table, write_run_data  # noqa: E402
from swarm_des.shapes import catalogue_names, get_shape  # noqa: E402
from swarm_des.simulation import logging_messages  # noqa: E402


def timed(fn):  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    value = fn()
    return time.perf_counter() - start, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    shapes = [get_shape(name, args.robots) for name in catalogue_names()]
    base = mission_config(args.robots, shapes)
    config = SwarmConfig(robots=args.robots, arena=base.arena, snapshot_interval=1.0)
    with logging_messages():
        out = run_mission(shapes, seed=args.seed, config=config, until=3000.0)
    result = out.result
    sim = result.wall_s
    summary = {"shape": out.shape, "stage_times": out.stage_times}
    frames = RunFrames.from_result(result, notes=decision_notes(summary))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rows.append(
            ("run data tables", timed(lambda: write_run_data(folder, result, messages=True))[0])
        )
        kinds = (["mp4"] if video_available() else []) + ["gif"]
        for ext in kinds:
            wall, n = timed(lambda e=ext: animate_frames(frames, folder / f"a.{e}", names=NAMES))
            rows.append((f"animation .{ext} ({n} frames, 800 px)", wall))
        msgs = message_table(result.messages)
        rows.append(
            ("replay.html", timed(lambda: write_replay(frames, folder / "r.html", msgs))[0])
        )
    print(
        f"demo: {args.robots} robots, seed {args.seed}, sim time {result.sim_time:.1f} s, "
        f"{len(result.snapshots)} snapshots, {len(result.messages)} message copies logged"
    )
    print(f"{'simulation (in-process)':<38} {sim:8.3f} s")
    for name, wall in rows:
        print(f"{name:<38} {wall:8.3f} s   ratio to simulation {wall / sim:5.2f}")
    demo_anim = rows[1][1]
    print(
        f"render wall / simulation wall (the demo's animation): {demo_anim / sim:.2f}"
        f"  (goal <= 1.0)"
    )

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            "-m",
            "swarm_des.cli",
            "run",
            "full",
            "--robots",
            str(args.robots),
            "--seed",
            str(args.seed),
            "--out",
            tmp,
            "--json",
            "--quiet",
        ]
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
        total = time.perf_counter() - start
        reported = json.loads(proc.stdout)["wall_s"]
        written = sorted(p.name for p in Path(tmp).iterdir())
    print(
        f"demo command with --out: {total:.3f} s wall, its simulation {reported:.3f} s; "
        f"ratio {total / reported:.2f} (goal < 2.0)"
    )
    print(f"  it wrote: {', '.join(written)}")


if __name__ == "__main__":
    main()
