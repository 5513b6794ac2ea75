"""Schedule benchmark: what a schedule source costs the radio, measured side by side.

Run: ``python bench/schedule.py``. Static robots broadcast every tick (as in
``bench/kernel.py``); prints, from one run in one process, deliveries per wall second

* with no schedule source (the radio's fault-free fast path, which a schedule never
  touches when absent: the hook swaps the copy method on the instance),
* with an empty :class:`~swarm_des.schedule.Schedule` (every copy goes through the
  scheduled path and is asked about),
* with a source that delays one copy in a hundred,

and the ratios of the last two to the first. The three are measured alternately, three
times each, and the best of each is kept.
"""

from __future__ import annotations

import argparse
import platform
import time
from dataclasses import dataclass
from typing import Any

from protocols.base import Protocol
from swarm_des.schedule import CopyInfo, Perturbation, Schedule
from swarm_des.simulation import Simulation
from swarm_des.testing import make_placement


@dataclass(frozen=True, slots=True)
class Beacon:
    k: int


class Beaconer(Protocol):
    """Broadcast a beacon every tick."""

    def on_tick(self, ctx: Any) -> None:
        ctx.broadcast(Beacon(0))


class EveryHundredth:
    """Delays one copy in a hundred by 1 ms."""

    def fate(self, info: CopyInfo) -> Perturbation | None:
        return None if info.copy % 100 else Perturbation(info.copy, "delay", 0.001)


def deliveries_per_s(robots: int, until: float, schedule: Any) -> float:
    pl = make_placement("trigrid", robots, 1)
    sim = Simulation(
        pl.swarm_config(awake=True),
        lambda i: Beaconer(),
        seed=1,
        positions=pl.positions,
        schedule=schedule,
    )
    start = time.perf_counter()
    sim.run(until=until)
    return sim.counters.delivered / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=200)
    parser.add_argument("--until", type=float, default=5.0)
    args = parser.parse_args()
    modes = {"none": lambda: None, "empty": Schedule, "1%": EveryHundredth}
    best = dict.fromkeys(modes, 0.0)
    for _ in range(3):
        for name, make in modes.items():
            best[name] = max(best[name], deliveries_per_s(args.robots, args.until, make()))
    print(
        f"machine: {platform.machine()} {platform.python_implementation()} "
        f"{platform.python_version()}; {args.robots} robots, {args.until:g} s simulated"
    )
    for name, rate in best.items():
        print(f"schedule {name:>5}: {rate:12,.0f} deliveries/s")
    print(f"empty schedule / none: {best['empty'] / best['none']:.3f}")
    print(f"1% delayed / none:     {best['1%'] / best['none']:.3f}")


if __name__ == "__main__":
    main()
