"""Benchmark of the missions: wall seconds, simulated seconds per stage, and their ratio.

Usage::

    python bench/missions.py                      # full mission, N = 30, 100, 300
    python bench/missions.py --robots 30,100 --mission loop-first --seeds 3

Prints one line per run and per stage; nothing is asserted (figures, not tests). The goal of
issue 5 is a 30-robot full mission in under 20 s of wall time and a 100-robot one in under
2 minutes on the development machine.
"""

from __future__ import annotations

import argparse
import time

from protocols.missions.run import run_mission
from swarm_des.shapes import CATALOGUE, catalogue_shape
from swarm_des.trace import Observer


class StageClock(Observer):
    """Wall-clock time of each stage's first start and last end (from the trace events)."""

    def __init__(self) -> None:
        self.start: dict[str, float] = {}
        self.end: dict[str, float] = {}

    def on_event(self, sim: object, event: object) -> None:
        kind = event.kind  # type: ignore[attr-defined]
        if kind == "stage_start":
            self.start.setdefault(str(event.get("stage")), time.perf_counter())  # type: ignore[attr-defined]
        elif kind == "stage_end":
            self.end[str(event.get("stage"))] = time.perf_counter()  # type: ignore[attr-defined]


def bench(robots: int, seed: int, mission: str, until: float) -> dict:
    """Run one mission; return its figures."""
    shapes = [catalogue_shape(name, robots) for name in CATALOGUE]
    clock = StageClock()
    start = time.perf_counter()
    out = run_mission(shapes, seed=seed, mission=mission, until=until, observers=(clock,))
    wall = time.perf_counter() - start
    stages = {}
    for name, t in out.stage_times.items():
        if t["start"] is not None and t["end"] is not None and name in clock.end:
            stages[name] = (t["end"] - t["start"], clock.end[name] - clock.start[name])
        else:
            stages[name] = None
    return {
        "robots": robots,
        "seed": seed,
        "mission": mission,
        "completed": out.completed,
        "shape": out.shape,
        "sim_s": out.result.sim_time,
        "wall_s": wall,
        "events": out.result.events,
        "messages": out.result.metrics["messages_sent"],
        "stages": stages,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="30,100,300", help="comma-separated robot counts")
    parser.add_argument("--mission", default="full", choices=("full", "loop-first"))
    parser.add_argument("--seeds", type=int, default=1, help="seeds 0..S-1 per robot count")
    parser.add_argument("--until", type=float, default=6000.0, help="simulated-time cap")
    args = parser.parse_args()
    print(
        f"{'N':>4} {'seed':>4} {'done':>5} {'shape':>9} {'sim s':>8} {'wall s':>8} "
        f"{'sim/wall':>8} {'events':>9} {'messages':>9}"
    )
    for n in (int(x) for x in args.robots.split(",")):
        for seed in range(args.seeds):
            r = bench(n, seed, args.mission, args.until)
            print(
                f"{n:>4} {seed:>4} {r['completed']!s:>5} {r['shape'] or '-':>9} "
                f"{r['sim_s']:>8.1f} {r['wall_s']:>8.2f} {r['sim_s'] / r['wall_s']:>8.1f} "
                f"{r['events']:>9} {r['messages']:>9}",
                flush=True,
            )
            for name, pair in r["stages"].items():
                if pair is None:
                    print(f"{'':>10} stage {name:<15} not finished", flush=True)
                    continue
                sim, wall = pair
                ratio = sim / wall if wall > 0 else float("inf")
                print(
                    f"{'':>10} stage {name:<15} simulated {sim:>8.1f} s  wall {wall:>7.2f} s"
                    f"  ratio {ratio:>7.1f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
