"""Speed of network aggregation: events per wall second against bare simpy timeouts.

For 30, 100, 300 and 1,000 robots (arena side ``8 (N / 30) ** (1 / 1.3)``), runs network
aggregation until every robot has detected the end or a simulated-time cap, one process at
a time, and prints how much faster than real time it ran and its events per wall second.
Bare simpy timeouts per wall second (``bench/kernel.py``'s measure) are taken in the same
process just before and just after each run, and the faster of the two is the reference,
so a loaded machine slows both sides alike.  Goal (issue 14): events per wall second at
least 12 % of bare timeouts per second at 100 and 1,000 robots.

An event is one entry taken off simpy's heap (a timer, a message copy's delivery, a
control tick, the observer's check), so the ratio is the mean event's cost against a bare
timeout's.  ``--repeat`` runs each size again (same seed, same trace) and prints the median
ratio: on a shared machine single runs scatter by a factor of two.  The load average is
printed before and after.

``--floor`` also runs, after each size, the cheapest swarm that behaves like free robots do:
every robot wakes from the same dormant timers, drives straight on a random heading (walls
reflect it) and beacons every ``beacon_period``, ignoring what it hears (:class:`_Walker`).
Its ratio, measured the same way, is what a protocol whose robots must move and be heard
costs on this kernel before any protocol logic: the real protocol's ratio can only beat it
by mixing in cheaper events (deliveries to settled robots, cancelled timers).

    python bench/aggregation.py [--sizes 30,100,300,1000] [--caps 600,600,120,60] [--seed 1]
                                [--repeat 1] [--floor]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
from dataclasses import dataclass
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from kernel import bare_timeouts  # noqa: E402  (bench/ is a folder of scripts)

from protocols.aggregation.protocol import AggregationParams  # noqa: E402
from protocols.aggregation.run import arena_side, run_aggregation  # noqa: E402
from protocols.base import Protocol  # noqa: E402
from swarm_des.config import SwarmConfig  # noqa: E402
from swarm_des.simulation import Simulation  # noqa: E402

GOAL = 0.12


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="30,100,300,1000")
    ap.add_argument("--caps", default="600,600,120,60", help="simulated-time cap per size")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeouts", type=int, default=300_000, help="bare timeouts per measure")
    ap.add_argument("--repeat", type=int, default=1, help="runs per size (median ratio)")
    ap.add_argument("--floor", action="store_true", help="also run the beaconing floor")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat: must be >= 1")
    sizes = [int(x) for x in args.sizes.split(",")]
    caps = [float(x) for x in args.caps.split(",")]
    if len(caps) != len(sizes):
        ap.error("--caps: one cap per size")
    print("load average (1, 5, 15 min) before: " + _load())
    print(
        f"{'robots':>6} {'sim_s':>8} {'wall_s':>8} {'sim/wall':>9} {'events':>9} "
        f"{'events/s':>9} {'bare/s':>9} {'ratio':>6} aggregated"
    )
    medians = {}
    for n, cap in zip(sizes, caps, strict=True):
        ratios = [_one(n, cap, args.seed, args.timeouts) for _ in range(args.repeat)]
        medians[f"{n} robots"] = statistics.median(ratios)
        if args.floor:
            floors = [_floor(n, cap, args.seed, args.timeouts) for _ in range(args.repeat)]
            medians[f"{n} floor"] = statistics.median(floors)
    print("load average (1, 5, 15 min) after: " + _load())
    if args.repeat > 1:
        print("median ratio: " + ", ".join(f"{k} {m:.3f}" for k, m in medians.items()))
    print(f"goal: ratio >= {GOAL} at 100 and 1,000 robots")
    return 0


def _one(n: int, cap: float, seed: int, timeouts: int) -> float:
    """One run of ``n`` robots, measured between two bare-timeout measures; its ratio."""
    side = arena_side(n)
    cfg = SwarmConfig(robots=n, arena=(side, side))
    before = bare_timeouts(timeouts)
    run = run_aggregation(
        cfg, AggregationParams(), seed=seed, until=cap, hold=0.0, keep_trace=False
    )
    bare = max(before, bare_timeouts(timeouts))
    r = run.result
    rate = r.events / r.wall_s
    agg = run.summary["aggregation_time"]
    print(
        f"{n:6d} {r.sim_time:8.1f} {r.wall_s:8.2f} {r.sim_time / r.wall_s:8.1f}x "
        f"{r.events:9d} {rate:9.0f} {bare:9.0f} {rate / bare:6.3f} "
        + (f"at {agg:.1f} s" if agg is not None else "no (cap)"),
        flush=True,
    )
    return rate / bare


@dataclass(frozen=True, slots=True)
class _Beat:
    """The smallest message there is (the floor's beacon)."""


class _Walker(Protocol):
    """A free robot and nothing more: straight runs, a beacon every period, deaf."""

    def __init__(self, period: float) -> None:
        self.period = period

    def on_init(self, ctx: Any) -> None:
        h = float(ctx.rng.uniform(-math.pi, math.pi))
        ctx.set_velocity(ctx.config.speed * math.cos(h), ctx.config.speed * math.sin(h))

    def on_start(self, ctx: Any) -> None:
        ctx.pause_ticks()
        ctx.set_timer("beacon", float(ctx.rng.random()) * self.period)

    def on_timer(self, ctx: Any, name: str, data: Any) -> None:
        ctx.broadcast(_Beat())
        ctx.set_timer("beacon", self.period)

    def on_message(self, ctx: Any, sender: int, msg: Any) -> None:
        return None


def _floor(n: int, cap: float, seed: int, timeouts: int) -> float:
    """The beaconing floor for ``n`` robots (see the module docstring); its ratio."""
    side = arena_side(n)
    cfg = SwarmConfig(robots=n, arena=(side, side))
    period = AggregationParams().beacon_period
    before = bare_timeouts(timeouts)
    sim = Simulation(cfg, lambda _i: _Walker(period), seed=seed, keep_trace=False)
    r = sim.run(until=cap)
    bare = max(before, bare_timeouts(timeouts))
    rate = r.events / r.wall_s
    print(
        f"{'floor':>6} {r.sim_time:8.1f} {r.wall_s:8.2f} {r.sim_time / r.wall_s:8.1f}x "
        f"{r.events:9d} {rate:9.0f} {bare:9.0f} {rate / bare:6.3f} (beaconing walkers)",
        flush=True,
    )
    return rate / bare


def _load() -> str:
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # not available on this platform
        return "n/a"


if __name__ == "__main__":
    sys.exit(main())
