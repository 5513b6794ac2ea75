"""Benchmark of the missions: wall seconds, simulated seconds per stage, and their ratio.

Usage::

    python bench/missions.py                      # full mission, N = 30, 100, 300
    python bench/missions.py --robots 30,100 --mission loop-first --seeds 3
    python bench/missions.py --robots 300 --seeds 2 --first-seed 5   # seeds 5 and 6
    python bench/missions.py --robots 300 --mission full-tree  # the tree role assignment

Prints one line per run and per stage, then the growth laws: for each stage and for the whole
run, the exponent ``b`` of the least-squares fit ``y = a N^b`` of the median simulated time and
of the median wall time against N (completed runs only). Nothing is asserted (figures, not
tests). Issue 14's goal: the full mission completes at N = 300 in under 10 minutes of wall time.
Wall figures depend on the machine's load; compare the exponents and ratios of one run.
"""

from __future__ import annotations

import argparse
import math
import statistics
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
        "stop": out.result.stop_reason,
        "stalled": out.stall.get("stalled_stage"),
        "turning": out.turning,
        "stages": stages,
    }


def fit_exponent(ns: list[float], ys: list[float]) -> float:
    """Exponent ``b`` of the least-squares fit of ``log y = log a + b log N``.

    Examples
    --------
    >>> round(fit_exponent([10, 100, 1000], [2.0, 200.0, 20000.0]), 6)
    2.0
    """
    pts = [(math.log(n), math.log(y)) for n, y in zip(ns, ys, strict=True) if y > 0]
    if len(pts) < 2:
        return math.nan
    mx = statistics.fmean(x for x, _ in pts)
    my = statistics.fmean(y for _, y in pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx > 0 else math.nan


def growth_table(runs: list[dict]) -> list[str]:
    """Lines of the growth-law table: median per N and fitted exponent, per stage and in total."""
    done = [r for r in runs if r["completed"]]
    ns = sorted({r["robots"] for r in done})
    if len(ns) < 2:
        return ["(growth law: fewer than two robot counts completed)"]
    stages = list(done[0]["stages"])
    header = f"{'median':<22}" + "".join(f"{n:>10}" for n in ns) + f"{'exponent':>10}"
    lines = [header]

    def row(label: str, pick) -> None:  # type: ignore[no-untyped-def]
        med = [statistics.median(pick(r) for r in done if r["robots"] == n) for n in ns]
        b = fit_exponent(ns, med)
        lines.append(f"{label:<22}" + "".join(f"{m:>10.1f}" for m in med) + f"{b:>10.2f}")

    for name in stages:
        row(f"sim s {name}", lambda r, k=name: r["stages"][k][0])
    row("sim s total", lambda r: r["sim_s"])
    for name in stages:
        row(f"wall s {name}", lambda r, k=name: r["stages"][k][1])
    row("wall s total", lambda r: r["wall_s"])
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="30,100,300", help="comma-separated robot counts")
    parser.add_argument("--mission", default="full", choices=("full", "full-tree", "loop-first"))
    parser.add_argument("--seeds", type=int, default=1, help="how many seeds per robot count")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds run from this one on")
    parser.add_argument("--until", type=float, default=6000.0, help="simulated-time cap")
    args = parser.parse_args()
    print(
        f"{'N':>4} {'seed':>4} {'done':>5} {'shape':>9} {'sim s':>8} {'wall s':>8} "
        f"{'sim/wall':>8} {'events':>9} {'messages':>9}"
    )
    runs = []
    for n in (int(x) for x in args.robots.split(",")):
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            r = bench(n, seed, args.mission, args.until)
            runs.append(r)
            print(
                f"{n:>4} {seed:>4} {r['completed']!s:>5} {r['shape'] or '-':>9} "
                f"{r['sim_s']:>8.1f} {r['wall_s']:>8.2f} {r['sim_s'] / r['wall_s']:>8.1f} "
                f"{r['events']:>9} {r['messages']:>9}  stop {r['stop']}"
                + (f" (stalled in {r['stalled']})" if r["stalled"] else "")
                + f", loop turning {r['turning']}",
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
    print()
    for line in growth_table(runs):
        print(line)


if __name__ == "__main__":
    main()
