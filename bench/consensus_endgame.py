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
exact sizes, faster size reports alone cannot meet it. ``--oracle-lag P`` gives the
sizes as they were P periods ago.

``--sizes causal`` (also breaking the one rule) is the light-cone oracle: robot i is told,
for robot j's group, how many robots k were in it ``hop(i, k) x L`` ago, the freshest news
of k that messages could bring (:class:`LightCone`). ``--causal-latency min`` takes L as
the radio's minimum latency (no protocol could be fresher), ``mean`` its mean latency, and
``flood`` the arrival times of news that every robot re-broadcasts the instant it hears it
(:func:`flood_delays`); a number is L in seconds.

Usage::

    python bench/consensus_endgame.py [--seeds 10] [--networks 30-1,100-1,500-1,gen:300:7]
        [--d 2,10,30] [--leader lowest-id,senior] [--sizes estimate,oracle,causal]
        [--oracle-lag 0,1,2] [--causal-latency min,mean,flood]
"""

from __future__ import annotations

import argparse
import bisect
import os
import statistics
import time
from dataclasses import dataclass, replace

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
    radius: int = -1  # hop radius of the first half-size group (oracle rows; -1: not seen)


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
        self.edges = edge_array(graph)
        self.robots: list[ConsensusRobot | None] = [None] * graph.number_of_nodes()
        self.lag = lag
        self.times: list[float] = []
        self.snaps: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # sizes, dec, labels

    def changed(self, now: float) -> None:
        """Some robot's argmax changed at ``now``: snapshot the components."""
        dec = np.array([-1 if r is None else r.decision for r in self.robots])
        sizes, labels = component_labels(self.edges, dec)
        snap = (sizes, dec, labels)
        if self.times and self.times[-1] == now:
            self.snaps[-1] = snap
        else:
            self.times.append(now)
            self.snaps.append(snap)

    def weight(self, robot: int, now: float, d: int, tie_break: bool) -> float:
        """Robot ``robot``'s group weight as of ``now - lag`` (its component size then,
        with the tie-break bonus of its decision then)."""
        i = max(bisect.bisect_right(self.times, now - self.lag) - 1, 0)
        sizes, dec, _ = self.snaps[i]
        size = float(sizes[robot])
        return rules.tie_break_weight(size, int(dec[robot]), d) if tie_break else size

    def weights(
        self, user: int, robots: tuple[int, ...], now: float, d: int, tie_break: bool
    ) -> list[float]:
        """The weights robot ``user`` is given for ``robots`` at ``now`` (here the same
        for every user: :meth:`weight`)."""
        return [self.weight(j, now, d, tie_break) for j in robots]

    def half_radius(self, hops: np.ndarray) -> int:
        """Hop radius (in the network's metric) of the first component that held half the
        robots: how far the end-game's group spans (-1 if none ever did)."""
        half = len(self.robots) / 2
        for sizes, _, labels in self.snaps:
            big = int(sizes.argmax())
            if sizes[big] >= half:
                members = np.flatnonzero(labels == labels[big])
                return int(hops[np.ix_(members, members)].max(axis=1).min())
        return -1


def edge_array(graph: nx.Graph) -> np.ndarray:
    """The graph's links as an ``(E, 2)`` array, in sorted order (runs are reproducible)."""
    return np.array(sorted(graph.edges), dtype=np.int64).reshape(-1, 2)


def component_labels(edges: np.ndarray, dec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Same-decision component size and label of every robot (as
    :func:`protocols.rules.group_sizes`, which gives the sizes only)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(dec)
    e = edges[dec[edges[:, 0]] == dec[edges[:, 1]]] if len(edges) else edges
    mat = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, labels = connected_components(mat, directed=False)
    return np.bincount(labels)[labels], labels


def hop_matrix(graph: nx.Graph) -> np.ndarray:
    """All-pairs hop distances of a connected graph whose nodes are ``0..n-1``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    n = graph.number_of_nodes()
    e = edge_array(graph)
    mat = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    hops = shortest_path(mat, directed=False, unweighted=True)
    if not np.isfinite(hops).all():
        raise ValueError("the light-cone oracle needs a connected network")
    return hops.astype(np.int32)


class LightCone(Truth):
    """The causal oracle: the most any message-based estimate could know.

    News of robot k reaches robot i no sooner than ``hop(i, k) x latency``, so robot i at
    time t is given for robot j's group the count of the robots k that were in j's
    same-decision component at ``t - hop(i, k) x latency`` (j's own decision for the
    tie-break bonus as at ``t - hop(i, j) x latency``). With the radio's minimum latency
    no protocol could be fresher; with its mean, a typical relay. ``delays`` (seconds,
    ``delays[i, k]``), when given, replaces ``hop(i, k) x latency``: :func:`flood_delays`
    gives the arrival times of an instant flood.
    """

    def __init__(
        self,
        graph: nx.Graph,
        latency: float,
        hops: np.ndarray | None = None,
        delays: np.ndarray | None = None,
    ) -> None:
        super().__init__(graph)
        self.latency = latency
        self.hops = hop_matrix(graph) if hops is None else hops
        self.delays = delays
        n = len(self.robots)
        self._delays = np.arange(int(self.hops.max()) + 1) * latency  # by hop distance
        # snapshots as rows of growable arrays, so that a robot's view is one fancy index
        self._t = np.empty(64)
        self._lab = np.empty((64, n), dtype=np.int32)
        self._dec = np.empty((64, n), dtype=np.int32)
        self._cols = np.arange(n)

    def changed(self, now: float) -> None:
        """Snapshot the components (also into the arrays the views index)."""
        super().changed(now)
        m = len(self.times)
        if m > len(self._t):  # double (the rows past m are never read)
            self._t, self._lab, self._dec = (
                np.concatenate([a, np.empty_like(a)]) for a in (self._t, self._lab, self._dec)
            )
        _, dec, labels = self.snaps[-1]
        self._t[m - 1], self._lab[m - 1], self._dec[m - 1] = now, labels, dec

    def weights(
        self, user: int, robots: tuple[int, ...], now: float, d: int, tie_break: bool
    ) -> list[float]:
        """Causal weights robot ``user`` is given for ``robots`` at ``now``."""
        times = self._t[: len(self.times)]
        if self.delays is None:
            # the snapshot each robot k is seen in from here: one look-up per hop distance
            by_hop = np.searchsorted(times, now - self._delays, side="right")
            snap = np.maximum(by_hop - 1, 0)[self.hops[user]]
        else:
            snap = np.maximum(np.searchsorted(times, now - self.delays[user], side="right") - 1, 0)
        seen = self._lab[snap, self._cols]  # k's label at k's instant
        js = np.asarray(robots)
        theirs = self._lab[snap[None, :], js[:, None]]  # j's label at each k's instant
        sizes = (theirs == seen[None, :]).sum(axis=1).astype(float)
        if not tie_break:
            return sizes.tolist()
        dec = self._dec[snap[js], js]
        return [rules.tie_break_weight(s, int(x), d) for s, x in zip(sizes, dec, strict=True)]


def flood_delays(graph: nx.Graph, latency: str, seed: int, draws: int = 4) -> np.ndarray:
    """Mean arrival times (seconds) of news flooded at once by every robot that hears it.

    Every copy of a broadcast draws its own latency, so news of robot k reaches robot i
    along the fastest path of that flood: the shortest path with one latency drawn per
    directed link. ``delays[i, k]`` is its mean over ``draws`` floods (seeded by ``seed``).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    n = graph.number_of_nodes()
    e = edge_array(graph)
    e = np.concatenate([e, e[:, ::-1]])
    model, rng = parse_latency(latency), np.random.default_rng(seed)
    total = np.zeros((n, n))
    for _ in range(draws):
        w = np.asarray(model.sample(rng, len(e)), dtype=float)
        mat = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
        # (from k to i: row k of the directed distances, so transpose into delays[i, k])
        total += shortest_path(mat, directed=True).T
    return total / draws


def oracle_robot(truth: Truth) -> type[ConsensusRobot]:
    """A robot class whose group weights are ``truth``'s (exact, lagged or causal sizes:
    breaks the one rule)."""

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

        def _given(self, robots: tuple[int, ...]) -> list[float]:
            prm = self.params
            return truth.weights(self.me, robots, self._now, prm.decisions, prm.tie_break)

        def _weight(self, rep):  # type: ignore[no-untyped-def]
            return self._given((self.me,))[0]  # (only called for the robot's own weight)

        def _weights(self, nbs: tuple[int, ...]) -> list[float]:
            return self._given(nbs)

    return OracleSizes


@dataclass(frozen=True)
class Mode:
    """Where a row's group weights come from."""

    label: str
    sizes: str = "estimate"  # the protocol's; "oracle" (exact, lagged) or "causal"
    lag: float = 0.0  # oracle: periods
    latency: str = "min"  # causal: the radio latency's "min" or "mean", "flood", or seconds
    seed: int = 0  # causal flood: its latency draws

    def truth(self, graph: nx.Graph, cfg: SwarmConfig, hops: np.ndarray) -> Truth | None:
        """The oracle that feeds the robots (None: the protocol's own estimate)."""
        if self.sizes == "oracle":
            return Truth(graph, self.lag * cfg.control_period)
        if self.sizes == "causal":
            model = parse_latency(cfg.radio.latency)
            if self.latency == "flood":
                flood = flood_delays(graph, cfg.radio.latency, self.seed)
                return LightCone(graph, model.mean, hops, flood)
            named = {"min": model.minimum, "mean": model.mean}
            latency = named[self.latency] if self.latency in named else float(self.latency)
            return LightCone(graph, latency, hops)
        return None


def one_seed(
    net: TrigridNetwork,
    graph: nx.Graph,
    d: int,
    seed: int,
    senior: bool,
    extra: dict,
    mode: Mode = Mode("estimate"),
    hops: np.ndarray | None = None,
) -> Seed:
    """Run lock-step and async on the same initial rows; measure both goals.

    ``extra`` overrides :class:`ConsensusParams` fields (experiments side by side);
    ``mode`` says whose group sizes the robots weigh by (see the module docstring);
    ``hops`` is the network's hop matrix (:func:`hop_matrix`), for the causal oracle."""
    placement = place_network(net)
    initial = rules.initial_preferences(legacy_rng(seed), net.size, d)
    lock = run_consensus(graph, d, preferences=initial).steps
    cpu = time.process_time()
    params = ConsensusParams(decisions=d, senior_leader=senior, **extra)
    hops = hop_matrix(graph) if hops is None and mode.sizes == "causal" else hops
    truth = replace(mode, seed=seed).truth(graph, placement.swarm_config(awake=True), hops)
    kind = ConsensusRobot if truth is None else oracle_robot(truth)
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
        radius=-1 if truth is None or hops is None else truth.half_radius(hops),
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
        f"{med(r.cpu for r in runs):>6.2f} {max(r.cpu for r in runs):>6.2f} "
        f"{med(r.radius for r in runs):>4.1f}"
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
        help="comma-separated: estimate (the protocol), oracle (exact sizes) or causal "
        "(light-cone sizes); oracle and causal break the one rule",
    )
    ap.add_argument(
        "--oracle-lag",
        default="0",
        help="with --sizes oracle: the exact sizes as they were this many periods ago "
        "(comma-separated: one row each)",
    )
    ap.add_argument(
        "--causal-latency",
        default="min,mean",
        help="with --sizes causal: news travels one hop per the radio's min or mean "
        "latency, or per this many seconds, or as an instant flood, flood "
        "(comma-separated: one row each)",
    )
    ap.add_argument(
        "--per-seed",
        action="store_true",
        help="also print every seed's first agreement (periods) under its row",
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
    modes = _size_modes(args.sizes, args.oracle_lag, args.causal_latency)
    head = (
        f"{'net':>10} {'d':>3} {'leader':>9} {'sizes':>12} | "
        f"{'lock it':>7} {'first':>7} {'(a)':>3} | "
        f"{'commit':>7} {'max':>7} {'gap':>6} {'allow':>6} {'(b)':>3} {'seeds':>5} | "
        f"{'msgs':>8} {'cpu':>6} {'max':>6} {'r1/2':>4}"
    )
    print(f"load average at start: {os.getloadavg()[0]:.2f}; medians of {args.seeds} seeds;")
    print("periods of 50 ms; gap = median(commit - first); allow = 3 ecc latency + 1;")
    print("seeds = how many seeds met (b) one by one; cpu = seconds per async run;")
    print("r1/2 = hop radius of the first half-size group (oracle rows only)")
    print(head)
    print("-" * len(head))
    for spec in args.networks.split(","):
        net = network(spec)
        graph = net.to_graph()
        hops = hop_matrix(graph)
        print(
            f"{spec}: {net.size} robots, hop diameter {hops.max()}, radius "
            f"{hops.max(axis=1).min()}, mean hop distance {hops.mean():.2f}",
            flush=True,
        )
        for d in (int(x) for x in args.d.split(",")):
            for leader in args.leader.split(","):
                for mode in modes:
                    runs = [
                        one_seed(net, graph, d, seed, leader == "senior", extra, mode, hops)
                        for seed in range(args.seeds)
                    ]
                    print(
                        f"{spec:>10} {d:>3} {leader:>9} {mode.label:>12} | {row(runs)}",
                        flush=True,
                    )
                    if args.per_seed:
                        _print_seeds(runs, lock=mode is modes[0])


def _print_seeds(runs: list[Seed], lock: bool) -> None:
    """Every seed's first agreement (periods), and with ``lock`` its lock-step iterations."""
    if lock:
        print(f"{'':>10} lock-step by seed: {' '.join(str(r.lock) for r in runs)}")
    print(f"{'':>10} first by seed: {' '.join(f'{r.first:.1f}' for r in runs)}", flush=True)


def _size_modes(sizes: str, lags: str, latencies: str) -> list[Mode]:
    """The rows' size modes: ``estimate``; ``oracle`` or, with lags, ``lag2`` and so on
    (the label names the lag in periods); ``causal-min`` and ``causal-mean``."""
    modes: list[Mode] = []
    for kind in sizes.split(","):
        if kind == "estimate":
            modes.append(Mode("estimate"))
        elif kind == "oracle":
            for text in lags.split(","):
                lag = float(text)
                modes.append(Mode("oracle" if lag == 0 else f"lag{lag:g}", "oracle", lag))
        elif kind == "causal":
            for name in latencies.split(","):
                modes.append(Mode(f"causal-{_latency_label(name)}", "causal", latency=name))
        else:
            raise SystemExit(f"--sizes: estimate, oracle or causal, got {kind!r}")
    return modes


def _latency_label(name: str) -> str:
    """``min``, ``mean`` and ``flood`` as they are; seconds as milliseconds (``7.5ms``)."""
    if name in ("min", "mean", "flood"):
        return name
    try:
        return f"{float(name) * 1000:g}ms"
    except ValueError:
        raise SystemExit(f"--causal-latency: min, mean, flood or seconds, got {name!r}") from None


def _override(item: str) -> tuple[str, object]:
    """``FIELD=VALUE`` with VALUE read as a bool, an int or a float."""
    key, _, text = item.partition("=")
    low = text.lower()
    if low in ("true", "false"):
        return key, low == "true"
    return key, float(text) if "." in text or "e" in low else int(text)


if __name__ == "__main__":
    main()
