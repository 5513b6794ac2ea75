"""The end-game bench's oracle experiment (exact, or lagged, group sizes) measures what it says.

The oracle breaks the one rule on purpose (the simulator tells the robots their exact group
sizes); it lives in ``bench/consensus_endgame.py`` and bounds what any size estimate could
give. These tests check that its sizes are the true ones and that a lag looks up the past.
"""

from __future__ import annotations

import bisect
import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

from protocols import rules
from protocols.consensus.protocol import ConsensusParams
from protocols.consensus.run import run_consensus_sim
from protocols.oracles.lockstep import legacy_rng
from swarm_des.networks import load_network, place_network

_PATH = Path(__file__).resolve().parents[3] / "bench" / "consensus_endgame.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("consensus_endgame", _PATH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclass looks its module up there)
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules[spec.name]


def _agree_on(net, kind, seed: int) -> None:
    """Run robots of class ``kind`` at d = 2 on ``net``: they agree, never early."""
    initial = rules.initial_preferences(legacy_rng(seed), net.size, 2)
    summary, *_ = run_consensus_sim(
        place_network(net), ConsensusParams(decisions=2), seed=seed, initial=initial,
        robot_type=kind,
    )  # fmt: skip
    assert summary["agreement"] and not summary["early_commit"]


def test_truth_gives_component_sizes_now_and_lagged(bench):
    # path 0-1-2-3: decisions 0,0,1,1 at t = 0, then robot 1 switches at t = 1
    truth = bench.Truth(nx.path_graph(4), lag=0.5)
    robots = [SimpleNamespace(decision=d) for d in (0, 0, 1, 1)]
    truth.robots = robots
    truth.changed(0.0)
    robots[1].decision = 1
    truth.changed(1.0)
    d = 2
    # without the bonus: sizes only
    assert truth.weight(1, 1.2, d, tie_break=False) == 2.0  # as at t = 0 (lag 0.5)
    assert truth.weight(1, 1.5, d, tie_break=False) == 3.0  # as at t = 1
    assert truth.weight(0, 1.5, d, tie_break=False) == 1.0
    # the tie-break bonus is that of the decision at the looked-up instant
    assert truth.weight(1, 1.2, d, tie_break=True) == rules.tie_break_weight(2.0, 0, d)
    assert truth.weight(1, 1.5, d, tie_break=True) == rules.tie_break_weight(3.0, 1, d)


def test_oracle_robots_weigh_by_exact_sizes_and_never_commit_early(bench):
    net = load_network("30-1")
    graph = net.to_graph()
    truth = bench.Truth(graph)
    kind = bench.oracle_robot(truth)
    seen: list[tuple[float, float]] = []

    class Checked(kind):  # type: ignore[misc, valid-type]
        def _weights(self, nbs):
            got = super()._weights(nbs)
            dec = [r.decision for r in truth.robots]
            edges = truth.edges
            sizes, _ = rules.group_sizes(edges, np.array(dec))
            for j, w in zip(nbs, got, strict=True):
                seen.append((w, rules.tie_break_weight(float(sizes[j]), dec[j], 2)))
            return got

    _agree_on(net, Checked, seed=0)
    assert seen and all(w == exact for w, exact in seen)


def _brute_causal(graph, times, decisions, user, j, now, latency, d):
    """Robot ``user``'s causal weight for ``j``: count robot by robot, each in the
    snapshot of its own instant ``now - hop(user, k) latency``, components by networkx."""

    def snapshot(t):
        i = max(bisect.bisect_right(times, t) - 1, 0)
        return decisions[i]

    def component(dec, node):
        same = graph.edge_subgraph([(a, b) for a, b in graph.edges if dec[a] == dec[b]])
        return nx.node_connected_component(same, node) if node in same else {node}

    hop = nx.single_source_shortest_path_length(graph, user)
    count = sum(k in component(snapshot(now - hop[k] * latency), j) for k in graph)
    return rules.tie_break_weight(float(count), snapshot(now - hop[j] * latency)[j], d)


def test_light_cone_counts_each_robot_as_it_was_hops_ago(bench):
    graph = nx.connected_watts_strogatz_graph(14, 4, 0.3, seed=3)
    latency, d = 0.01, 2
    cone = bench.LightCone(graph, latency)
    rng = np.random.default_rng(5)
    robots = [SimpleNamespace(decision=int(x)) for x in rng.integers(0, d, 14)]
    cone.robots = robots
    flat = bench.LightCone(graph, latency, delays=bench.hop_matrix(graph) * latency)
    flat.robots = robots
    times, decisions = [], []
    for step in range(100):  # (past the arrays' first 64 rows: they must grow)
        robots[int(rng.integers(14))].decision = int(rng.integers(d))
        t = step * 0.004
        cone.changed(t)
        flat.changed(t)
        times.append(t)
        decisions.append([r.decision for r in robots])
    for user in range(14):
        js = (user, *graph.neighbors(user))
        for now in (0.0, 0.013, 0.2, 0.37, 0.5):
            got = cone.weights(user, js, now, d, tie_break=True)
            want = [_brute_causal(graph, times, decisions, user, j, now, latency, d) for j in js]
            assert got == pytest.approx(want)
            # the same light cone given as a delay matrix (as the flood's) looks the same
            assert flat.weights(user, js, now, d, tie_break=True) == got
    # zero latency is the exact oracle; a latency past the whole run sees the first snapshot
    exact = bench.LightCone(graph, 0.0)
    exact.robots = robots
    exact.changed(1.0)
    sizes, _ = rules.group_sizes(exact.edges, np.array([r.decision for r in robots]))
    assert exact.weights(0, tuple(range(14)), 1.0, d, False) == sizes.tolist()


def test_causal_robots_weigh_by_light_cone_sizes(bench):
    net = load_network("30-1")
    graph = net.to_graph()
    latency = 0.005
    cone = bench.LightCone(graph, latency)
    kind = bench.oracle_robot(cone)
    seen: list[tuple[list[float], list[float]]] = []

    class Checked(kind):  # type: ignore[misc, valid-type]
        def _weights(self, nbs):
            got = super()._weights(nbs)
            if len(seen) < 40:  # (the brute force is slow; a sample suffices)
                snaps = [dec.tolist() for _, dec, _ in cone.snaps]
                want = [
                    _brute_causal(graph, cone.times, snaps, self.me, j, self._now, latency, 2)
                    for j in nbs
                ]
                seen.append((got, want))
            return got

    _agree_on(net, Checked, seed=1)
    assert len(seen) == 40 and all(got == pytest.approx(want) for got, want in seen)


def test_flood_delays_are_fastest_paths_within_the_latency_bounds(bench):
    graph = nx.connected_watts_strogatz_graph(20, 4, 0.3, seed=2)
    hops = bench.hop_matrix(graph)
    const = bench.flood_delays(graph, "const:0.01", seed=0)
    assert const == pytest.approx(hops * 0.01)
    flood = bench.flood_delays(graph, "uniform:0.005,0.02", seed=0)
    assert np.all(flood >= hops * 0.005 - 1e-12) and np.all(flood <= hops * 0.02 + 1e-12)
    # many paths: the fastest beats the mean latency per hop on far pairs
    far = hops >= 3
    assert (flood[far] / hops[far]).mean() < 0.0125
