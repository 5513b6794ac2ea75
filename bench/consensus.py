"""Benchmark: asynchronous consensus (Mode B) beside the lock-step engine, same seeds.

For each network and d, every seed gives both engines the same initial distributions
(the legacy stream of ``legacy_rng(seed)``, so lock-step medians are the reference's).
Prints median / max periods to commit (async) beside median / max iterations (lock-step),
messages and wall seconds, and the median periods to the first instant of global agreement
(observer), so the cost of distributed termination detection (commit - first) shows.

``wall x`` is the async wall median over the lock-step wall median of the same seeds, both
measured side by side in this one process (the speed goal: <= 1). On a loaded machine wall
seconds mostly measure the load, so ``cpu x`` gives the same ratio of this process's CPU
seconds (async run against lock-step run). ``floor x`` is what no protocol can beat: the
CPU seconds the bare kernel takes to deliver the async run's median number of copies (robots
broadcasting an empty beacon every tick on the same placement, scaled to that count), over
the lock-step CPU median; a protocol that must send those messages cannot go below it. A network
is a shipped name (``500-1``) or ``gen:N:SEED``, a network grown by
:func:`swarm_des.networks.generate_network` (what ``swarm-des network generate`` writes).

Usage: python bench/consensus.py [--seeds 5] [--networks 500-1,gen:500:1,gen:1000:1]
       [--d 2,10,30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from floor import kernel_cpu

from protocols import rules
from protocols.base import Protocol
from protocols.consensus.protocol import ConsensusParams
from protocols.consensus.run import run_consensus_sim
from protocols.oracles.lockstep import legacy_rng, run_consensus
from swarm_des.networks import (
    TrigridNetwork,
    generate_network,
    load_network,
    place_network,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--networks", default="500-1,gen:500:1,gen:1000:1,gen:1000:2")
    ap.add_argument("--d", default="2,10,30")
    args = ap.parse_args()
    head = (
        f"{'net':>10} {'d':>3} | {'async per med':>13} {'max':>6} {'first med':>9} {'msgs med':>9} "
        f"{'wall med':>8} {'max':>6} {'cpu med':>7} {'agree':>5} | {'lock it med':>11} {'max':>4} "
        f"{'wall med':>8} {'cpu med':>7} | {'ratio':>5} {'wall x':>6} {'cpu x':>6} {'floor x':>7}"
    )
    print(f"load average at start: {os.getloadavg()[0]:.2f} (wall seconds suffer from load; cpu is")
    print("this process's CPU time for each run)")
    print(head)
    print("-" * len(head))
    # both engines count groups with scipy.sparse: import it before the clocks start, so
    # the first seed's lock-step wall is not a third of a second of imports
    rules.group_sizes(np.zeros((0, 2), dtype=np.int64), np.zeros(1, dtype=np.int64))
    for name in args.networks.split(","):
        net = _network(name)
        placement = place_network(net)
        graph = net.to_graph()
        for d in (int(x) for x in args.d.split(",")):
            row = _row(placement, graph, net.size, d, args.seeds)
            print(f"{name:>10} {d:>3} | {row}", flush=True)


def _network(name: str) -> TrigridNetwork:
    """A shipped network by name, or ``gen:N:SEED`` grown here (same cells every run)."""
    if name.startswith("gen:"):
        _, size, seed = name.split(":")
        return generate_network(int(size), seed=int(seed), name=name)
    return load_network(name)


def _row(placement, graph, n: int, d: int, seeds: int) -> str:
    periods, firsts, msgs, walls, cpus, agreed, iters, lwalls = [], [], [], [], [], 0, [], []
    lcpus, copies = [], []
    for seed in range(seeds):
        initial = rules.initial_preferences(legacy_rng(seed), n, d)
        t, cpu = time.perf_counter(), time.process_time()
        out = run_consensus(graph, d, preferences=initial)
        lwalls.append(time.perf_counter() - t)
        lcpus.append(time.process_time() - cpu)
        iters.append(out.steps)
        cpu = time.process_time()
        summary, _, result, _ = run_consensus_sim(
            placement, ConsensusParams(decisions=d), seed=seed, initial=initial, until=600.0
        )
        agreed += bool(summary["agreement"]) and not summary["early_commit"]
        periods.append(summary["periods"] if summary["periods"] is not None else float("inf"))
        first = summary["first_agreement_periods"]
        firsts.append(first if first is not None else float("inf"))
        msgs.append(summary["messages_sent"])
        walls.append(summary["wall_s"])
        cpus.append(time.process_time() - cpu)
        copies.append(result.metrics["messages_delivered"])
    med = statistics.median
    floor = kernel_cpu(placement, med(copies), lambda _i: _Beacon())
    return (
        f"{med(periods):>13.1f} {max(periods):>6.1f} {med(firsts):>9.1f} {med(msgs):>9.0f} "
        f"{med(walls):>8.2f} {max(walls):>6.2f} {med(cpus):>7.2f} {agreed:>2}/{seeds:<2} | "
        f"{med(iters):>11.1f} {max(iters):>4} "
        f"{med(lwalls):>8.3f} {med(lcpus):>7.3f} | {med(periods) / max(med(iters), 1):>5.2f} "
        f"{med(walls) / med(lwalls):>6.2f} {med(cpus) / med(lcpus):>6.2f} "
        f"{floor / med(lcpus):>7.2f}"
    )


@dataclass(frozen=True, slots=True)
class _Beat:
    """The smallest message there is (the floor's payload)."""


class _Beacon(Protocol):
    """Broadcast a beat every tick and do nothing with what arrives: the kernel alone."""

    def on_tick(self, ctx: Any) -> None:
        ctx.broadcast(_Beat())

    def on_message(self, ctx: Any, sender: int, msg: Any) -> None:
        return None


if __name__ == "__main__":
    main()
