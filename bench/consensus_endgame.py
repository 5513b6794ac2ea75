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

Usage::

    python bench/consensus_endgame.py [--seeds 10] [--networks 30-1,100-1,500-1,gen:300:7]
        [--d 2,10,30] [--leader lowest-id,senior]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import dataclass

import networkx as nx

from protocols import rules
from protocols.consensus.protocol import ConsensusParams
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


def one_seed(
    net: TrigridNetwork, graph: nx.Graph, d: int, seed: int, senior: bool, extra: dict
) -> Seed:
    """Run lock-step and async on the same initial rows; measure both goals.

    ``extra`` overrides :class:`ConsensusParams` fields (experiments side by side)."""
    placement = place_network(net)
    initial = rules.initial_preferences(legacy_rng(seed), net.size, d)
    lock = run_consensus(graph, d, preferences=initial).steps
    cpu = time.process_time()
    params = ConsensusParams(decisions=d, senior_leader=senior, **extra)
    summary, sim, _, _ = run_consensus_sim(placement, params, seed=seed, initial=initial)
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
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a ConsensusParams override (repeatable), e.g. eager_groups=true",
    )
    args = ap.parse_args()
    extra = dict(_override(item) for item in args.set)
    head = (
        f"{'net':>10} {'d':>3} {'leader':>9} | {'lock it':>7} {'first':>7} {'(a)':>3} | "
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
                runs = [
                    one_seed(net, graph, d, seed, leader == "senior", extra)
                    for seed in range(args.seeds)
                ]
                print(f"{spec:>10} {d:>3} {leader:>9} | {row(runs)}", flush=True)


def _override(item: str) -> tuple[str, object]:
    """``FIELD=VALUE`` with VALUE read as a bool, an int or a float."""
    key, _, text = item.partition("=")
    low = text.lower()
    if low in ("true", "false"):
        return key, low == "true"
    return key, float(text) if "." in text or "e" in low else int(text)


if __name__ == "__main__":
    main()
