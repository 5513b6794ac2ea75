"""Crash repair sweep: one robot crashes during loop formation or reshaping; does the mission
complete with the robots that are left?

Usage::

    python bench/crash_repair.py                     # full, N = 30, seed 1, 20 (K, T) pairs
    python bench/crash_repair.py --mission loop-first --pairs 8

Prints one line per (K, T) pair (the stage the crash fell in, completed, live robots, stop
reason, simulated and wall seconds) and the count of completed runs. The crash times are
spread evenly over the stages' spans in the run without crashes, the
robots by a fixed stride over the ids; nothing is chosen by looking at the outcome. The
spans come from the same mission run first without crashes.
Figures, not tests (issue 15's goal: at least 18 of 20 complete, none past its stall limit).
"""

from __future__ import annotations

import argparse
import time

import swarm_des

#: The stages crashes are spread over, per mission.
STAGES = {"full": ("loop", "reshape"), "loop-first": ("reshape",)}


def spans(mission: str, robots: int, seed: int) -> dict[str, tuple[float, float]]:
    """Each stage's (start, end) in the run without crashes: first start to last end."""
    r = swarm_des.run(mission, robots=robots, seed=seed, quiet=True)
    times = r.summary["stage_times"]
    return {s: (times[s]["start"], times[s]["end"]) for s in STAGES[mission]}


def pairs(
    spans: dict[str, tuple[float, float]], count: int, robots: int
) -> list[tuple[int, float, str]]:
    """``count`` (robot, time, stage) pairs, times evenly inside each span.

    Reshaping is short beside loop formation, so it gets 30 % of the pairs.
    """
    shares = {name: 1.0 / len(spans) for name in spans}
    if len(spans) == 2:
        shares = {"loop": 0.7, "reshape": 0.3}
    out: list[tuple[float, str]] = []
    for name, (a, b) in spans.items():
        k = round(count * shares[name])
        out += [(round(a + (j + 0.5) * (b - a) / k, 1), name) for j in range(k)]
    return [((7 * i + 3) % robots, t, name) for i, (t, name) in enumerate(out[:count])]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="full", choices=sorted(STAGES))
    ap.add_argument("--robots", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--stall", type=float, default=300.0)
    args = ap.parse_args()
    done = 0
    stage_spans = spans(args.mission, args.robots, args.seed)
    print("stage spans without crashes:", stage_spans)
    rows = pairs(stage_spans, args.pairs, args.robots)
    print(
        f"{'K@T':>10} {'stage':>8} {'completed':>9} {'live':>4} {'stop':>9} {'sim_s':>7} "
        f"{'wall_s':>7}"
    )
    for k, t, stage in rows:
        start = time.perf_counter()
        r = swarm_des.run(
            args.mission,
            robots=args.robots,
            seed=args.seed,
            crash=[f"{k}@{t}"],
            stall=args.stall,
            quiet=True,
        )
        wall = time.perf_counter() - start
        s = r.summary
        done += bool(s["completed"])
        print(
            f"{f'{k}@{t}':>10} {stage:>8} {s['completed']!s:>9} {s['robots_live']:>4} "
            f"{s['stop_reason']:>9} {s['sim_time']:>7.1f} {wall:>7.1f}",
            flush=True,
        )
    print(f"completed {done} of {len(rows)} ({args.mission}, N = {args.robots}, seed {args.seed})")


if __name__ == "__main__":
    main()
