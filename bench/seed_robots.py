"""The seed robots' claim: network aggregation with and without seed robots.

For N = 30 and N = 100, runs network aggregation over many seeds with the default seed
fraction (10 %) and with the seed mechanism off (``seed_fraction = 0``: every pair may
found a group), and prints the median and quartiles of the observer's aggregation time and
the ratio without / with seeds (the thesis reports 2-3 times slower without seeds).
Runs that do not aggregate within the cap are counted and left out of the quartiles.

    python bench/seed_robots.py [--seeds 20] [--sizes 30,100] [--cap 600] [--jobs 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from protocols.aggregation.protocol import AggregationParams
from protocols.aggregation.run import arena_side, run_aggregation
from swarm_des.config import SwarmConfig


def one(job: tuple[int, float, int, float]) -> tuple[int, float, int, float | None, float]:
    n, fraction, seed, cap = job
    side = arena_side(n)
    cfg = SwarmConfig(robots=n, arena=(side, side))
    run = run_aggregation(
        cfg,
        AggregationParams(),
        seed=seed,
        seed_fraction=fraction,
        until=cap,
        hold=0.0,
        keep_trace=False,
    )
    return n, fraction, seed, run.summary["aggregation_time"], run.summary["wall_s"]


def describe(times: list[float]) -> str:
    if len(times) < 2:
        return f"{times}"
    q1, med, q3 = statistics.quantiles(times, n=4)
    return f"median {statistics.median(times):7.1f}  q1 {q1:7.1f}  q3 {q3:7.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--sizes", default="30,100")
    ap.add_argument("--cap", type=float, default=600.0)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    jobs = [(n, f, s, args.cap) for n in sizes for f in (0.1, 0.0) for s in range(args.seeds)]
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(one, jobs))
    print(
        f"network aggregation, {args.seeds} seeds each, cap {args.cap:g} s simulated; "
        f"{time.perf_counter() - start:.0f} s wall on {args.jobs} processes"
    )
    for n in sizes:
        med = {}
        for f, label in ((0.1, "10% seeds"), (0.0, "no seeds ")):
            rs = [r for r in rows if r[0] == n and r[1] == f]
            times = sorted(r[3] for r in rs if r[3] is not None)
            missed = len(rs) - len(times)
            med[f] = statistics.median(times) if times else float("nan")
            print(
                f"N={n:4d} {label}: aggregated {len(times)}/{len(rs)}  {describe(times)}"
                + (f"  ({missed} not within the cap)" if missed else "")
            )
        print(f"N={n:4d} ratio of medians (no seeds / seeds): {med[0.0] / med[0.1]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
