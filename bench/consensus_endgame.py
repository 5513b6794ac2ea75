"""Benchmark: the consensus end-game goals, beside the lock-step engine, same seeds.

The two goals (issue 15), per network and d, medians over seeds:

(a) **first agreement** (the observer's first instant at which every robot holds the same
    argmax, in control periods) no later than the lock-step engine's median iterations;
(b) **commit** (periods until every robot committed) no more than
    ``3 x ecc(wave root) x mean latency / period + 1`` periods after first agreement: three
    wave crossings (probe, echo, commit) from the root of the wave that succeeded.

Both leader rules of the group-size trees can run side by side in one process
(``--leader lowest-id,senior``), so their periods, messages and CPU seconds compare on the
same seeds and the same machine load. Networks are shipped names (``30-1``) or
``gen:SIZE:SEED`` for a network grown by :func:`swarm_des.networks.generate_network`
(held out from the shipped set: results must not depend on knowing the network).

``--sizes oracle`` is an experiment that **breaks the one rule** on purpose: the robots'
group-size weights are the exact same-decision component sizes the simulator sees at that
instant (everything else, the leader trees and the waves included, is unchanged). It bounds
what any group-size estimate could give: if first agreement misses goal (a) even with
exact sizes, faster size reports alone cannot meet it.

Usage::

    python bench/consensus_endgame.py [--seeds 10] [--networks 30-1,100-1,500-1,gen:300:7]
        [--d 2,10,30] [--leader lowest-id,senior] [--sizes estimate,oracle]
"""

from __future__ import annotations

import argparse
import bisect
import os
import statistics
import time
from dataclasses import dataclass

import networkx as nx
import numpy as np

from protocols import rules
from protocols.consensus.protocol import ConsensusParams, ConsensusRobot
from protocols.consensus.run import run_consensus_sim
from protocols.oracles.lockstep import legacy_rng, run_consensus
from swarm_des.config import SwarmConfig
from swarm_des.latency import parse_latency
from swarm_des.networks import TrigridNetwork, generate_network, load_network, place_network


@dataclass
class Seed:
    """One seed's figures (periods unless said)."""

    lock: int
    first: float
    commit: float
    bound_gap: float  # goal (b)'s allowance after first agreement
    msgs: int
    cpu: float


def network(spec: str) -> TrigridNetwork:
    """A shipped network by name, or ``gen:SIZE:SEED`` grown afresh."""
    if spec.startswith("gen:"):
        _, size, seed = spec.split(":")
        return generate_network(int(size), int(seed), name=spec)
    return load_network(spec)


class Truth:
    """The simulator's exact same-decision component sizes (the oracle experiment; never
    part of the protocol), snapshot after every change of some robot's argmax, so that
    sizes as they were ``lag`` seconds ago can be looked up too."""

    def __init__(self, graph: nx.Graph, lag: float = 0.0) -> None:
        self.edges = np.array(sorted(graph.edges), dtype=np.int64).reshape(-1, 2)
        self.robots: list[ConsensusRobot | None] = [None] * graph.number_of_nodes()
        self.lag = lag
        self.times: list[float] = []
        self.snaps: list[tuple[np.ndarray, np.ndarray]] = []  # (sizes, decisions)

    def changed(self, now: float) -> None:
        """Some robot's argmax changed at ``now``: snapshot the components."""
        dec = np.array([-1 if r is None else r.decision for r in self.robots])
        snap = (rules.group_sizes(self.edges, dec)[0], dec)
        if self.times and self.times[-1] == now:
            self.snaps[-1] = snap
        else:
            self.times.append(now)
            self.snaps.append(snap)

    def weight(self, robot: int, now: float, d: int, tie_break: bool) -> float:
        """Robot ``robot``'s group weight as of ``now - lag`` (its component size then,
        with the tie-break bonus of its decision then)."""
        i = max(bisect.bisect_right(self.times, now - self.lag) - 1, 0)
        sizes, dec = self.snaps[i]
        size = float(sizes[robot])
        return rules.tie_break_weight(size, int(dec[robot]), d) if tie_break else size


def oracle_robot(truth: Truth) -> type[ConsensusRobot]:
    """A robot class whose group weights are ``truth``'s exact sizes (breaks the one rule)."""

    class OracleSizes(ConsensusRobot):
        _now = 0.0

        def on_start(self, ctx) -> None:  # type: ignore[no-untyped-def]
            truth.robots[ctx.id] = self
            super().on_start(ctx)
            truth.changed(ctx.now)

        def _set_p(self, ctx, new) -> None:  # type: ignore[no-untyped-def]
            old = self.decision
            super()._set_p(ctx, new)
            if self.decision != old:
                truth.changed(ctx.now)

        def _update(self, ctx) -> None:  # type: ignore[no-untyped-def]
            self._now = ctx.now  # (the weights below are only asked for inside _update)
            super()._update(ctx)

        def _exact(self, j: int) -> float:
            prm = self.params
            return truth.weight(j, self._now, prm.decisions, prm.tie_break)

        def _weight(self, rep):  # type: ignore[no-untyped-def]
            return self._exact(self.me)  # (only called for the robot's own weight below)

        def _weights(self, nbs: tuple[int, ...]) -> list[float]:
            return [self._exact(j) for j in nbs]

    return OracleSizes


def one_seed(
    net: TrigridNetwork,
    graph: nx.Graph,
    d: int,
    seed: int,
    senior: bool,
    extra: dict,
    oracle: bool = False,
    lag: float = 0.0,
) -> Seed:
    """Run lock-step and async on the same initial rows; measure both goals.

    ``extra`` overrides :class:`ConsensusParams` fields (experiments side by side);
    ``oracle`` gives the robots exact group sizes, as they were ``lag`` periods ago
    (see the module docstring)."""
    placement = place_network(net)
    initial = rules.initial_preferences(legacy_rng(seed), net.size, d)
    lock = run_consensus(graph, d, preferences=initial).steps
    cpu = time.process_time()
    params = ConsensusParams(decisions=d, senior_leader=senior, **extra)
    period = placement.swarm_config(awake=True).control_period
    kind = oracle_robot(Truth(graph, lag * period)) if oracle else ConsensusRobot
    summary, sim, _, _ = run_consensus_sim(
        placement, params, seed=seed, initial=initial, robot_type=kind
    )
    cpu = time.process_time() - cpu
    inf = float("inf")
    first = summary["first_agreement_periods"]
    commit = summary["periods"]
    if summary["early_commit"] or not summary["agreement"]:
        commit = inf
    cfg: SwarmConfig = sim.config
    latency = parse_latency(cfg.radio.latency).mean / cfg.control_period
    roots = {r._commit_wave[1] for r in sim.protocols if r.committed >= 0}
    ecc = max(nx.eccentricity(graph, v) for v in roots) if roots else 0
    return Seed(
        lock=lock,
        first=inf if first is None else first,
        commit=inf if commit is None else commit,
        bound_gap=3 * ecc * latency + 1,
        msgs=summary["messages_sent"],
        cpu=cpu,
    )


def row(runs: list[Seed]) -> str:
    """One table row: medians, and how many seeds met goal (b) one by one."""
    med = statistics.median
    lock = med(r.lock for r in runs)
    first = med(r.first for r in runs)
    gap = med(r.commit - r.first for r in runs)
    allow = med(r.bound_gap for r in runs)
    per_seed_b = sum(r.commit - r.first <= r.bound_gap for r in runs)
    ok_a = "yes" if first <= lock else "NO"
    ok_b = "yes" if gap <= allow else "NO"
    return (
        f"{lock:>7.1f} {first:>7.1f} {ok_a:>3} | {med(r.commit for r in runs):>7.1f} "
        f"{max(r.commit for r in runs):>7.1f} {gap:>6.1f} {allow:>6.2f} {ok_b:>3} "
        f"{per_seed_b:>2}/{len(runs):<2} | {med(r.msgs for r in runs):>8.0f} "
        f"{med(r.cpu for r in runs):>6.2f} {max(r.cpu for r in runs):>6.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--networks", default="30-1,100-1,500-1")
    ap.add_argument("--d", default="2,10,30")
    ap.add_argument("--leader", default="lowest-id,senior")
    ap.add_argument(
        "--sizes",
        default="estimate",
        help="estimate (the protocol), oracle (exact sizes: breaks the one rule) or both",
    )
    ap.add_argument(
        "--oracle-lag",
        default="0",
        help="with --sizes oracle: the exact sizes as they were this many periods ago "
        "(comma-separated: one row each)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a ConsensusParams override (repeatable), e.g. eager_groups=true",
    )
    args = ap.parse_args()
    extra = dict(_override(item) for item in args.set)
    head = (
        f"{'net':>10} {'d':>3} {'leader':>9} {'sizes':>8} | "
        f"{'lock it':>7} {'first':>7} {'(a)':>3} | "
        f"{'commit':>7} {'max':>7} {'gap':>6} {'allow':>6} {'(b)':>3} {'seeds':>5} | "
        f"{'msgs':>8} {'cpu':>6} {'max':>6}"
    )
    print(f"load average at start: {os.getloadavg()[0]:.2f}; medians of {args.seeds} seeds;")
    print("periods of 50 ms; gap = median(commit - first); allow = 3 ecc latency + 1;")
    print("seeds = how many seeds met (b) one by one; cpu = seconds per async run")
    print(head)
    print("-" * len(head))
    for spec in args.networks.split(","):
        net = network(spec)
        graph = net.to_graph()
        for d in (int(x) for x in args.d.split(",")):
            for leader in args.leader.split(","):
                for sizes, lag in _size_modes(args.sizes, args.oracle_lag):
                    runs = [
                        one_seed(
                            net,
                            graph,
                            d,
                            seed,
                            leader == "senior",
                            extra,
                            sizes != "estimate",
                            lag,
                        )
                        for seed in range(args.seeds)
                    ]
                    print(f"{spec:>10} {d:>3} {leader:>9} {sizes:>8} | {row(runs)}", flush=True)


def _size_modes(sizes: str, lags: str) -> list[tuple[str, float]]:
    """The rows' size modes: ``("estimate", 0)`` and ``("oracle", 0)`` or, with lags,
    ``("lag2", 2.0)`` and so on (the label names the lag in periods)."""
    modes: list[tuple[str, float]] = []
    for mode in sizes.split(","):
        if mode == "estimate":
            modes.append(("estimate", 0.0))
        elif mode == "oracle":
            for text in lags.split(","):
                lag = float(text)
                modes.append(("oracle" if lag == 0 else f"lag{lag:g}", lag))
        else:
            raise SystemExit(f"--sizes: estimate or oracle, got {mode!r}")
    return modes


def _override(item: str) -> tuple[str, object]:
    """``FIELD=VALUE`` with VALUE read as a bool, an int or a float."""
    key, _, text = item.partition("=")
    low = text.lower()
    if low in ("true", "false"):
        return key, low == "true"
    return key, float(text) if "." in text or "e" in low else int(text)


if __name__ == "__main__":
    main()
