"""Acceptance sweep of issue 4: N = 30, each formation, many seeds, nominal and lossy radio.

Prints, per formation and radio condition, how many runs aggregated within the cap, the
median and quartiles of the aggregation time, and every invariant that failed.

    python bench/aggregation_acceptance.py [--seeds 20] [--cap 600] [--jobs 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor

from protocols.aggregation.protocol import AggregationParams
from protocols.aggregation.run import arena_side, run_aggregation
from swarm_des.config import RadioConfig, SwarmConfig

CONDITIONS = {
    "nominal": RadioConfig(),
    "loss10-exp20ms": RadioConfig(latency="exp:0.02", loss=0.1),
}


def one(job: tuple[str, str, int, float]) -> dict:
    formation, cond, seed, cap = job
    n = 30
    side = arena_side(n)
    cfg = SwarmConfig(robots=n, arena=(side, side), radio=CONDITIONS[cond])
    run = run_aggregation(cfg, AggregationParams(formation=formation), seed=seed, until=cap)
    s = run.summary
    return {"formation": formation, "cond": cond, "seed": seed, **s}


def quartiles(xs: list[float]) -> str:
    if not xs:
        return "-"
    if len(xs) == 1:
        return f"{xs[0]:.1f}"
    q = statistics.quantiles(xs, n=4)
    return f"median {statistics.median(xs):.1f}  q1 {q[0]:.1f}  q3 {q[2]:.1f}  max {max(xs):.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--cap", type=float, default=600.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--formations", default="network,line,loop")
    args = ap.parse_args(argv)
    jobs = [
        (f, c, s, args.cap)
        for f in args.formations.split(",")
        for c in CONDITIONS
        for s in range(args.seeds)
    ]
    with ProcessPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(one, jobs))
    bad = 0
    for f in args.formations.split(","):
        for c in CONDITIONS:
            rs = [r for r in rows if r["formation"] == f and r["cond"] == c]
            ok = [r for r in rs if r["aggregated"]]
            times = sorted(r["aggregation_time"] for r in ok)
            det = [r for r in rs if r["all_detected_time"] is not None]
            print(
                f"{f:8s} {c:15s} aggregated {len(ok)}/{len(rs)} within {args.cap:g} s; "
                f"all robots detected {len(det)}/{len(rs)}; time {quartiles(times)}"
            )
            sp = [r["spacing"] for r in ok if r["spacing"]["min"] is not None]
            if sp:
                print(
                    f"{'':24s} link length min {min(x['min'] for x in sp):.3f} "
                    f"max {max(x['max'] for x in sp):.3f}; "
                    f"wall {sum(r['wall_s'] for r in rs):.1f} s"
                )
            for r in rs:
                problems = [
                    k
                    for k, good in (
                        ("not aggregated", r["aggregated"]),
                        ("shape at end", r["shape_ok"] and r["aggregated_at_end"]),
                        ("left arena", r["inside_arena"]),
                        ("belief conflict", r["belief_conflicts"] == 0),
                    )
                    if not good
                ]
                if problems:
                    bad += 1
                    print(f"{'':24s} seed {r['seed']}: {', '.join(problems)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
