"""Kernel benchmark: message delivery against bare simpy timeouts, and sensing cost.

Run: ``python bench/kernel.py``. Prints, from one run in one process:

* messages delivered per wall second (static robots broadcasting every tick),
* bare simpy timeouts (each with one no-op callback) per wall second,
* their ratio (target >= 0.33: a delivery costs at most 3x a bare timeout);
  the two are measured alternately, three times each, and the best of each is kept;
* sensing cost per robot per tick for 100, 1,000 and 10,000 moving robots at constant
  density, as the difference between a protocol that senses every tick and one that
  does not (same ticks), and the ratio of the largest to the smallest (target <= 2).
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from dataclasses import dataclass

import simpy
from simpy.events import Timeout

from protocols.base import Protocol
from swarm_des.config import RadioConfig, SwarmConfig
from swarm_des.simulation import Simulation


@dataclass(frozen=True, slots=True)
class Beacon:
    k: int


class Beaconer(Protocol):
    """Broadcast a beacon every tick; count what arrives."""

    def __init__(self) -> None:
        self.got = 0

    def on_tick(self, ctx):
        ctx.broadcast(Beacon(0))

    def on_message(self, ctx, sender, msg):
        self.got += 1


class Walker(Protocol):
    """Move in a fixed random direction; sense every tick if ``sense``."""

    def __init__(self, sense: bool) -> None:
        self.sense = sense
        self.seen = 0

    def on_start(self, ctx):
        a = ctx.rng.uniform(0, 2 * math.pi)
        ctx.set_velocity(math.cos(a), math.sin(a))

    def on_tick(self, ctx):
        if self.sense:
            self.seen += len(ctx.sense())


ROUNDS = 3


def bare_timeouts(n: int, chains: int = 1000) -> float:
    """Bare simpy timeouts per wall second: ``chains`` timeouts pending at any time.

    Each timeout's callback only schedules the next one, so the event queue stays about
    as deep as in the messaging run and the comparison is like for like.
    """
    env = simpy.Environment()
    left = [n]

    def again(_e):
        if left[0] > 0:
            left[0] -= 1
            Timeout(env, 1e-3).callbacks.append(again)

    for i in range(chains):
        Timeout(env, i * 1e-6).callbacks.append(again)
    start = time.perf_counter()
    env.run()
    return (n + chains) / (time.perf_counter() - start)


def deliveries(robots: int, until: float) -> tuple[float, int]:
    """Messages delivered per wall second in a beaconing swarm (and the count)."""
    side = math.sqrt(robots * math.pi * 0.65**2 / 8.0)  # mean degree about 8
    cfg = SwarmConfig(
        robots=robots,
        arena=(side, side),
        dormant=(0.0, 0.0),
        radio=RadioConfig(latency="uniform:0.005,0.02"),
    )
    sim = Simulation(cfg, lambda i: Beaconer(), seed=1, keep_trace=False)
    start = time.perf_counter()
    sim.run(until=until)
    wall = time.perf_counter() - start
    return sim.counters.delivered / wall, sim.counters.delivered


def sensing_cost(robots: int, ticks: int) -> float:
    """Seconds of sensing per robot per tick (sensing run minus non-sensing run)."""
    side = math.sqrt(robots / 6.0)  # constant density: about 6 robots per unit area
    cfg = SwarmConfig(robots=robots, arena=(side, side), dormant=(0.0, 0.0))
    until = ticks * cfg.control_period
    best = {True: math.inf, False: math.inf}
    for _ in range(ROUNDS):  # alternate, keep the best of each: robust to a busy machine
        for sense in (True, False):
            sim = Simulation(cfg, lambda i, s=sense: Walker(s), seed=2, keep_trace=False)
            start = time.perf_counter()
            sim.run(until=until)
            best[sense] = min(best[sense], time.perf_counter() - start)
    return (best[True] - best[False]) / (robots * ticks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller runs")
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, simpy {simpy.__version__}"
    )
    raw = rate = 0.0
    for _ in range(ROUNDS):  # alternate the two, keep the best of each
        raw = max(raw, bare_timeouts(200_000 if args.quick else 1_000_000))
        r, count = deliveries(200, 5.0 if args.quick else 20.0)
        rate = max(rate, r)
    print(f"bare simpy timeouts per wall second : {raw:12,.0f}")
    print(f"messages delivered per wall second  : {rate:12,.0f}  ({count:,} delivered)")
    print(f"ratio delivered / bare              : {rate / raw:12.3f}  (target >= 0.33)")
    costs = {}
    for n in (100, 1_000, 10_000):
        ticks = max(20, 200_000 // n) if not args.quick else max(10, 40_000 // n)
        costs[n] = sensing_cost(n, ticks)
        print(f"sensing per robot per tick, N={n:>6,}: {costs[n] * 1e6:8.2f} us")
    print(
        f"sensing cost ratio N=10,000 / N=100 : {costs[10_000] / costs[100]:12.3f}  (target <= 2)"
    )


if __name__ == "__main__":
    main()
