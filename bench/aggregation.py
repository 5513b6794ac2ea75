"""Speed of network aggregation: wall seconds, simulated seconds and their ratio.

For 30, 100, 300 and 1,000 robots (arena side ``8 (N / 30) ** (1 / 1.3)``), runs network
aggregation until every robot has detected the end or a simulated-time cap, one process at
a time, and prints how much faster than real time it ran.  Goals: at least 50x at 100
robots and 5x at 1,000 robots.

    python bench/aggregation.py [--sizes 30,100,300,1000] [--caps 600,600,120,60] [--seed 1]
"""

from __future__ import annotations

import argparse
import sys

from protocols.aggregation.protocol import AggregationParams
from protocols.aggregation.run import arena_side, run_aggregation
from swarm_des.config import SwarmConfig


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="30,100,300,1000")
    ap.add_argument("--caps", default="600,600,120,60", help="simulated-time cap per size")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    caps = [float(x) for x in args.caps.split(",")]
    if len(caps) != len(sizes):
        ap.error("--caps: one cap per size")
    print(
        f"{'robots':>6} {'sim_s':>8} {'wall_s':>8} {'sim/wall':>9} {'events':>9} "
        f"{'messages':>9} aggregated"
    )
    for n, cap in zip(sizes, caps, strict=True):
        side = arena_side(n)
        cfg = SwarmConfig(robots=n, arena=(side, side))
        run = run_aggregation(
            cfg, AggregationParams(), seed=args.seed, until=cap, hold=0.0, keep_trace=False
        )
        r = run.result
        agg = run.summary["aggregation_time"]
        print(
            f"{n:6d} {r.sim_time:8.1f} {r.wall_s:8.2f} {r.sim_time / r.wall_s:8.1f}x "
            f"{r.events:9d} {run.summary['messages_sent']:9d} "
            + (f"at {agg:.1f} s" if agg is not None else "no (cap)")
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
