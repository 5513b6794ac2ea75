"""Acceptance sweep of issues 4 and 15: each formation, many seeds, nominal and lossy radio.

Prints, per formation and radio condition, how many runs aggregated within the cap, the
median and quartiles of the aggregation time, and every invariant that failed.  With
``--jobs 1`` (the default) the runs go one after the other in this process; each run's line
is printed as it ends (``--verbose``).

    python bench/aggregation_acceptance.py [--robots 30] [--seeds 20] [--first 0] [--cap 600]
        [--formations network,line,loop] [--conditions nominal,loss10-exp20ms] [--jobs 1]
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


def one(job: tuple[str, str, int, float, int, float]) -> dict:
    formation, cond, seed, cap, n, hold = job
    side = arena_side(n)
    cfg = SwarmConfig(robots=n, arena=(side, side), radio=CONDITIONS[cond])
    params = AggregationParams(formation=formation)
    run = run_aggregation(cfg, params, seed=seed, until=cap, hold=hold, keep_trace=False)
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
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--robots", type=int, default=30)
    ap.add_argument("--first", type=int, default=0, help="first seed")
    ap.add_argument(
        "--hold", type=float, default=10.0,
        help="seconds after aggregation to wait for every robot's own detection (a 100-robot "
        "loop gossips its last insertion around in about 30 s)",
    )  # fmt: skip
    ap.add_argument("--formations", default="network,line,loop")
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--verbose", action="store_true", help="print each run as it ends")
    args = ap.parse_args(argv)
    conds = args.conditions.split(",")
    if not set(conds) <= set(CONDITIONS):
        ap.error(f"--conditions: choose from {', '.join(CONDITIONS)}")
    jobs = [
        (f, c, s, args.cap, args.robots, args.hold)
        for f in args.formations.split(",")
        for c in conds
        for s in range(args.first, args.first + args.seeds)
    ]
    rows = []
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as ex:
            rows = list(ex.map(one, jobs))
    else:
        for job in jobs:
            rows.append(one(job))
            if args.verbose:
                r = rows[-1]
                print(
                    f"  {r['formation']} {r['cond']} seed {r['seed']}: aggregated at "
                    f"{r['aggregation_time']} s, detected {r['all_detected_time']}, "
                    f"sim {r['sim_time']:.1f} s, wall {r['wall_s']:.1f} s",
                    flush=True,
                )
    bad = 0
    for f in args.formations.split(","):
        for c in conds:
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
