"""Oracle experiment: the cheapest asynchronous consensus there can be, beside lock-step.

Issue 14 asks that asynchronous consensus cost no more wall time than the lock-step engine.
This bench measures a lower bound on what *any* message-passing version of the reference's
consensus costs on the kernel, so that the goal's distance can be judged against what is
possible at all.

The oracle robot (:class:`_Oracle`) is given everything a real protocol must earn:

* it runs exactly the lock-step engine's iteration count for the seed (known only to the
  oracle), so it needs no termination detection, no commit wave and no extra periods;
* its group-size weights cost nothing (all 1.0: no size estimation, no group reports);
* its only messages are one broadcast of its distribution per iteration (2 E copies per
  iteration, the least that lets every robot hear every neighbour once per iteration),
  synchronised by counting (an alpha-synchroniser: no ticks, no timers, no retries);
* its update is the project's cheapest form of the reference's rule
  (:func:`protocols.rules.consensus_update_stacked`, bit for bit the lock-step engine's
  arithmetic).

What it cannot drop is what defines a distributed run: each robot's update computed by that
robot, and each value delivered as a message through the kernel.  Prints, per network and d,
median over seeds of: lock-step iterations and CPU seconds, the oracle's CPU seconds and
copies, ``oracle x`` = oracle CPU / lock-step CPU (same seed, this one process), and
``msg x``: the same oracle with the update itself skipped (every robot re-sends its initial
row), i.e. what the messages alone cost, and ``py x``: the same oracle with the update in
plain Python on lists (:func:`update_py`: the same rule, no numpy call per update; at d = 2 the
spread of two-option rows in closed form), the other way the update could be made cheaper
than the lock-step engine's.  Where ``oracle x`` > 1, no asynchronous protocol
that performs the reference's per-robot updates with this arithmetic at least as often as
the lock-step engine can meet the goal on this kernel; ``1 - msg x`` is what is left for
the update if it were written faster than the lock-step engine's own.

    python bench/consensus_oracle.py [--networks 500-1,gen:500:1,gen:1000:1] [--d 2,10,30]
                                     [--seeds 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from consensus import _network  # noqa: E402  (bench/ is a folder of scripts)

from protocols import rules  # noqa: E402
from protocols.base import Protocol  # noqa: E402
from protocols.oracles.lockstep import legacy_rng, run_consensus  # noqa: E402
from swarm_des.networks import place_network  # noqa: E402
from swarm_des.simulation import Simulation  # noqa: E402


@dataclass(frozen=True, slots=True)
class _Row:
    """A robot's distribution at the start of iteration ``k`` and its argmax."""

    k: int
    p: Any  # numpy.ndarray, or a list with the plain-Python update; built fresh, never written
    dec: int


def update_py(rows: list[list[float]], agree: bool, weights: list[float] | None) -> list[float]:
    """The reference's rule (:func:`protocols.rules.consensus_update_stacked`) on plain lists.

    The same sums in the same order; the largest pairwise L1 spread stops at the first pair
    over the threshold (the rule only asks whether it is under), and with two options it is
    twice the spread of the first column (rows sum to one, up to the last bit). The oracle's
    second way to make the update cheap: at d = 2 it takes a third of the numpy form's time.
    """
    d = len(rows[0])
    if not agree:
        w = weights if weights is not None else [1.0] * len(rows)
        v = [0.0] * d
        for wi, r in zip(w, rows, strict=True):
            v = [a + wi * b for a, b in zip(v, r, strict=True)]
        s = sum(v)
        return [a / s for a in v]
    v = list(rows[0])
    for r in rows[1:]:
        v = [a + b for a, b in zip(v, r, strict=True)]
    s = sum(v)
    avg = [a / s for a in v]
    th = rules.SHARPEN_THRESHOLD
    if d == 2:
        col = [r[0] for r in rows]
        delta = 2.0 * (max(col) - min(col))
    else:
        delta = 0.0
        for i, ri in enumerate(rows):
            for rj in rows[i + 1 :]:
                t = sum([abs(a - b) for a, b in zip(ri, rj, strict=True)])
                if t > delta:
                    delta = t
            if delta >= th:
                break
    if delta >= th:
        return avg
    lo = (delta / th) ** rules.SHARPEN_POWER / d
    step = (2.0 / d - 2.0 * lo) / (d - 1)
    for q, idx in enumerate(sorted(range(d), key=avg.__getitem__)):
        avg[idx] *= lo + q * step
    s = sum(avg)
    return [a / s for a in avg]


class _Oracle(Protocol):
    """One robot of the lower-bound protocol (see the module docstring)."""

    def __init__(self, p: Any, steps: int, update: bool | str = True) -> None:
        self.p = p  # a list with the plain-Python update
        self.update = update  # False: messages only (the rule is skipped, p stays); "py"
        self.steps = steps  # iterations to run: the lock-step engine's count (oracle)
        self.k = 0
        self.degree = 0
        self.inbox: dict[int, dict[int, _Row]] = {}
        self.updates = 0

    def on_start(self, ctx: Any) -> None:
        ctx.pause_ticks()
        self.degree = len(ctx.sense())
        if self.degree and self.steps:
            ctx.broadcast(_Row(0, self.p, _argmax(self.p)))

    def on_message(self, ctx: Any, sender: int, msg: Any) -> None:
        self.inbox.setdefault(msg.k, {})[sender] = msg
        while self.k < self.steps and len(self.inbox.get(self.k, ())) == self.degree:
            self._update(ctx, self.inbox.pop(self.k))

    def _update(self, ctx: Any, rows_in: dict[int, _Row]) -> None:
        own = _argmax(self.p)
        order = sorted(rows_in)
        agree = all(rows_in[j].dec == own for j in order)
        if self.update == "py":
            rows = [self.p, *(rows_in[j].p for j in order)]
            self.p = update_py(rows, agree, None if agree else [1.0] * len(rows))
        elif self.update:
            stacked = np.array([self.p, *(rows_in[j].p for j in order)])
            weights = None if agree else [1.0] * len(stacked)
            self.p, _ = rules.consensus_update_stacked(stacked, agree, weights)
        self.k += 1
        self.updates += 1
        if self.k < self.steps:
            ctx.broadcast(_Row(self.k, self.p, _argmax(self.p)))


def _argmax(p: Any) -> int:
    """The first index of the largest entry (of an array, or of a list)."""
    if isinstance(p, list):
        return p.index(max(p))
    return int(p.argmax())


def _one(name: str, d: int, seeds: int) -> str:
    net = _network(name)
    placement = place_network(net)
    graph = net.to_graph()
    cfg = placement.swarm_config(awake=True)
    iters, lcpus, ocpus, mcpus, pcpus, copies = [], [], [], [], [], []
    for seed in range(seeds):
        initial = rules.initial_preferences(legacy_rng(seed), net.size, d)
        cpu = time.process_time()
        out = run_consensus(graph, d, preferences=initial)
        lcpus.append(time.process_time() - cpu)
        steps = max(out.steps, 1)
        iters.append(steps)
        cpu, n_copies = _oracle_cpu(cfg, placement, initial, steps, True, seed)
        ocpus.append(cpu)
        copies.append(n_copies)
        mcpus.append(_oracle_cpu(cfg, placement, initial, steps, False, seed)[0])
        pcpus.append(_oracle_cpu(cfg, placement, initial, steps, "py", seed)[0])
    med = statistics.median
    ratio = [o / c for o, c in zip(ocpus, lcpus, strict=True)]
    msg = [m / c for m, c in zip(mcpus, lcpus, strict=True)]
    py = [p / c for p, c in zip(pcpus, lcpus, strict=True)]
    return (
        f"{name:>11} {d:>3} | {med(iters):>9.1f} {med(lcpus):>8.3f} | {med(copies):>9.0f} "
        f"{med(ocpus):>8.3f} | {med(ratio):>8.2f} {min(ratio):>5.2f} {max(ratio):>5.2f} | "
        f"{med(msg):>5.2f} | {med(py):>5.2f} {min(py):>5.2f} {max(py):>5.2f}"
    )


def _oracle_cpu(
    cfg: Any, placement: Any, initial: np.ndarray, steps: int, update: bool | str, seed: int
) -> tuple[float, int]:
    """CPU seconds and copies of one oracle run (``update`` False: messages only; "py": the
    plain-Python update)."""
    robots: list[_Oracle] = []

    def make(i: int) -> _Oracle:
        row = initial[i].tolist() if update == "py" else initial[i].copy()
        robots.append(_Oracle(row, steps, update))
        return robots[-1]

    sim = Simulation(cfg, make, seed=seed, positions=placement.positions, keep_trace=False)
    cpu = time.process_time()
    sim.run(until=600.0)
    cpu = time.process_time() - cpu
    done = sum(r.updates for r in robots)
    if done != steps * len(robots):  # every robot ran every iteration, or say so
        raise RuntimeError(f"oracle: {done} updates, expected {steps * len(robots)}")
    return cpu, sim.radio.counters.delivered


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--networks", default="500-1,gen:500:1,gen:1000:1")
    ap.add_argument("--d", default="2,10,30")
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args(argv)
    # both engines count groups with scipy.sparse: import it before the clocks start
    rules.group_sizes(np.zeros((0, 2), dtype=np.int64), np.zeros(1, dtype=np.int64))
    print(f"load average at start: {os.getloadavg()[0]:.2f}; CPU seconds of this process")
    head = (
        f"{'network':>11} {'d':>3} | {'lock its':>9} {'lock cpu':>8} | {'copies':>9} "
        f"{'orc cpu':>8} | {'oracle x':>8} {'min':>5} {'max':>5} | {'msg x':>5} | "
        f"{'py x':>5} {'min':>5} {'max':>5}"
    )
    print(head)
    print("-" * len(head))
    for name in args.networks.split(","):
        for d in (int(x) for x in args.d.split(",")):
            print(_one(name, d, args.seeds), flush=True)
    print("oracle x = oracle CPU / lock-step CPU, same seed; medians (min, max) over seeds;")
    print("msg x = the oracle without its update (messages only) / lock-step CPU, median")
    print("py x = the oracle with the plain-Python update / lock-step CPU (median, min, max)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
