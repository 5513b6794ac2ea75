"""Centralised lock-step engines of the consensus and role-assignment rules (test oracles).

These reproduce the reference programs trigridnet_probabilistic_consensus.py and
trigridnet_role_assignment.py with global knowledge: exact group sizes, a global stop test and
precomputed gradients. They are baselines and oracles for the asynchronous protocols, never a
robot's behaviour.

``legacy_rng(seed)`` gives the legacy Mersenne-Twister stream (``RandomState(seed)``),
with whose draws (seeds 0-9; ``rand(n, d)`` for consensus, ``rand(n, n)`` for role
preferences) the reference's lock-step iteration and transmission counts are reproducible run
for run.

Examples
--------
>>> from swarm_des.networks import load_network
>>> out = run_consensus(load_network("30-1").to_graph(), 30, rng=legacy_rng(0))
>>> out.converged
True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from numpy.random import RandomState

from protocols import rules

__all__ = [
    "ConsensusOutcome",
    "RolesOutcome",
    "Stubborn",
    "legacy_rng",
    "run_consensus",
    "run_roles",
]


def legacy_rng(seed: int) -> RandomState:
    """A private legacy Mersenne-Twister stream, as legacy global seeding would give."""
    return RandomState(seed)


def _neighbour_lists(graph: nx.Graph) -> list[list[int]]:
    n = graph.number_of_nodes()
    if sorted(graph.nodes) != list(range(n)):
        raise ValueError("graph: nodes must be 0..N-1")
    return [sorted(graph.neighbors(i)) for i in range(n)]


@dataclass(frozen=True)
class Stubborn:
    """Stubborn robots (the reference's experiment): at ``at_step`` they set ``P[option] = 1``,
    renormalise and stop updating; they still count in group sizes and never block the stop test."""

    robots: tuple[int, ...]
    option: int
    at_step: int = 5


@dataclass(frozen=True)
class ConsensusOutcome:
    """Result of a lock-step consensus run.

    Attributes
    ----------
    steps : int
        Reported steps (the iteration index t at which the stop test held).
    converged : bool
        False if ``max_steps`` was reached.
    decision : int
        Robot 0's decision at the start of the stopping iteration.
    rank : int
        1-based rank of the decision in the initial mean distribution (1 = most supported).
    groups, entropy_sum : tuple
        Number of groups and total entropy at the start of every iteration.
    final : numpy.ndarray
        Distributions at the stop.
    """

    steps: int
    converged: bool
    decision: int
    rank: int
    groups: tuple[int, ...]
    entropy_sum: tuple[float, ...]
    final: np.ndarray = field(repr=False)


def run_consensus(
    graph: nx.Graph,
    d: int,
    *,
    rng: np.random.Generator | RandomState | None = None,
    preferences: np.ndarray | None = None,
    delta_rule: str = "live",
    host_weight: str = "group",
    tie_break: bool = False,
    forced: dict[int, int] | None = None,
    stubborn: Stubborn | None = None,
    max_steps: int = 10_000,
    track_entropy: bool = False,
) -> ConsensusOutcome:
    """Run the reference's synchronous probabilistic consensus, one lock-step iteration a step.

    Parameters
    ----------
    graph : networkx.Graph
        Connected graph with nodes ``0..N-1``.
    d : int
        Number of options (>= 2).
    rng : Generator or RandomState, optional
        Stream for the initial distributions (ignored if ``preferences`` is given).
    preferences : numpy.ndarray, optional
        Initial ``(N, d)`` distributions.
    delta_rule : {"live", "snapshot"}
        ``"live"``: the reference's Gauss-Seidel quirk (spread over the half-updated array);
        ``"snapshot"``: pure Jacobi, the rule Mode A reproduces.
    host_weight : {"group", "one"}
        Weight of the host in the disagreeing branch (grid reference: its group size).
    tie_break : bool
        Add the deterministic bonus of :func:`protocols.rules.tie_break_weight`.
    forced : dict, optional
        ``robot -> option`` forced before normalisation.
    stubborn : Stubborn, optional
        Stubborn robots.
    max_steps : int
        Give up after this many iterations.
    track_entropy : bool
        Record the entropy sum at every iteration (costs time).
    """
    if delta_rule not in ("live", "snapshot"):
        raise ValueError(f"delta_rule: must be 'live' or 'snapshot', got {delta_rule!r}")
    if host_weight not in ("group", "one"):
        raise ValueError(f"host_weight: must be 'group' or 'one', got {host_weight!r}")
    nbrs = _neighbour_lists(graph)
    n = len(nbrs)
    if preferences is None:
        preferences = rules.initial_preferences(
            rng if rng is not None else np.random.default_rng(0), n, d, forced
        )
    p = np.array(preferences, dtype=float)
    edges = np.array(sorted(graph.edges), dtype=np.int64).reshape(-1, 2)
    order = np.argsort(-p.mean(axis=0), kind="stable")
    frozen = np.zeros(n, dtype=bool)
    groups: list[int] = []
    ent: list[float] = []
    t = 0
    while True:
        if stubborn is not None and t == stubborn.at_step:
            for i in stubborn.robots:
                p[i] = rules.force_option(p[i], stubborn.option)
                frozen[i] = True
        dec = p.argmax(axis=1)
        g, count = rules.group_sizes(edges, dec)
        groups.append(count)
        if track_entropy:
            ent.append(sum(rules.entropy(row) for row in p))
        if _iteration(p, dec, g, nbrs, frozen, d, delta_rule, host_weight, tie_break):
            converged = True
            break
        t += 1
        if t >= max_steps:
            converged = False
            break
    decision = int(dec[0])
    rank = int(np.flatnonzero(order == decision)[0]) + 1
    return ConsensusOutcome(t, converged, decision, rank, tuple(groups), tuple(ent), p)


def _iteration(
    p: np.ndarray,
    dec: np.ndarray,
    g: np.ndarray,
    nbrs: list[list[int]],
    frozen: np.ndarray,
    d: int,
    delta_rule: str,
    host_weight: str,
    tie_break: bool,
) -> bool:
    """One lock-step pass over all robots in index order; True if every robot agreed."""
    snap = p.copy()
    all_agree = True
    for i, nb in enumerate(nbrs):
        if frozen[i]:
            continue  # stubborn: skips its update and the agreement test
        rows = [snap[j] for j in nb]
        if all(dec[j] == dec[i] for j in nb):
            if delta_rule == "snapshot":
                p[i] = rules.consensus_update(snap[i], rows, True, 0.0, [])[0]
                continue
            avg = rules.equal_average(snap[i], rows)
            p[i] = avg  # the live array: neighbours below i already hold this iteration's value
            delta = rules.l1_spread([avg, *(p[j] for j in nb)])
            p[i] = rules.sharpen(avg, delta)
        else:
            all_agree = False
            weights = [_weight(g[j], dec[j], d, tie_break) for j in nb]
            own = _weight(g[i], dec[i], d, tie_break) if host_weight == "group" else 1.0
            p[i] = rules.weighted_average(snap[i], own, rows, weights)
    return all_agree


def _weight(size: int, decision: int, d: int, tie_break: bool) -> float:
    return rules.tie_break_weight(float(size), int(decision), d) if tie_break else float(size)


# ---- role assignment (the reference's trigridnet_role_assignment.py) -------------------


@dataclass(frozen=True)
class RolesOutcome:
    """Result of a lock-step role-assignment run.

    Attributes
    ----------
    rounds : int
        1-based round count at the stop.
    transmissions : int
        CLAIM copies sent, the initial broadcast included.
    yields : int
        Number of role changes.
    roles : tuple of int
        Every robot's own role at the stop.
    bijection : bool
        Whether ``roles`` is a permutation.
    views_consistent : bool
        Whether every robot's view equals ``roles``.
    converged : bool
        False if ``max_rounds`` was reached.
    """

    rounds: int
    transmissions: int
    yields: int
    roles: tuple[int, ...]
    bijection: bool
    views_consistent: bool
    converged: bool


def _relay_sets(nbrs: list[list[int]], graph: nx.Graph) -> list[list[list[int]]]:
    """``R[s][j]``: neighbours of j one hop farther from s (a BFS DAG per source)."""
    n = len(nbrs)
    out = []
    for s in range(n):
        dist = nx.single_source_shortest_path_length(graph, s)
        out.append([[k for k in nbrs[j] if dist[k] == dist[j] + 1] for j in range(n)])
    return out


def run_roles(
    graph: nx.Graph,
    *,
    rng: np.random.Generator | RandomState | None = None,
    preferences: np.ndarray | None = None,
    tie: str = "ge",
    max_rounds: int = 10_000,
) -> RolesOutcome:
    """Run the reference's synchronous role assignment, claims relayed along BFS gradients.

    Parameters
    ----------
    graph : networkx.Graph
        Connected graph with nodes ``0..N-1``.
    rng : Generator or RandomState, optional
        Stream for the ``(N, N)`` preferences (uniform, not normalised).
    preferences : numpy.ndarray, optional
        ``pref[i][r]``, given directly.
    tie : {"ge", "lex"}
        ``"ge"``: the reference's ``>=`` (both yield on ties); ``"lex"``: (value, id).
    max_rounds : int
        Give up after this many rounds.
    """
    nbrs = _neighbour_lists(graph)
    n = len(nbrs)
    if preferences is None:
        gen = rng if rng is not None else np.random.default_rng(0)
        preferences = np.array(gen.random((n, n)), dtype=float)
    pref = np.asarray(preferences, dtype=float)
    relay = _relay_sets(nbrs, graph)
    role = np.full((n, n), -1, dtype=np.int64)
    value = np.zeros((n, n))
    stamp = np.full((n, n), -1, dtype=np.int64)
    count = np.zeros((n, n), dtype=np.int64)  # count[i, r] = claimants of r in i's view
    for i in range(n):
        r0 = int(np.argmax(pref[i]))
        role[i, i], value[i, i], stamp[i, i] = r0, pref[i, r0], 0
        count[i, r0] = 1
    inbox = [(k, i) for i in range(n) for k in nbrs[i]]  # (receiver, source) of CLAIM copies
    messages = [(k, s, role[s, s], value[s, s], 0) for k, s in inbox]
    transmissions, yields = len(messages), 0
    done = np.zeros(n, dtype=bool)
    t = 0
    while t < max_rounds:
        t += 1
        flags: list[set[int]] = [set() for _ in range(n)]
        want_yield = np.zeros(n, dtype=bool)
        for k, s, r, p, tau in messages:
            if tau > stamp[k, s]:
                if role[k, s] >= 0:
                    count[k, role[k, s]] -= 1
                role[k, s], value[k, s], stamp[k, s] = r, p, tau
                count[k, r] += 1
                flags[k].add(s)
                own = role[k, k]
                if r == own and _loses(p, s, pref[k, own], k, tie):
                    want_yield[k] = True
        for i in np.flatnonzero(want_yield).tolist():
            free = count[i] == 0
            new = rules.best_free_role(pref[i], ~free)
            if new < 0:
                raise RuntimeError(f"robot {i}: no free role to yield to at round {t}")
            count[i, role[i, i]] -= 1
            role[i, i], value[i, i], stamp[i, i] = new, pref[i, new], t
            count[i, new] += 1
            flags[i].add(i)
            yields += 1
        messages = []
        for j in range(n):
            for s in sorted(flags[j]):
                targets = nbrs[j] if s == j else relay[s][j]
                for k in targets:
                    messages.append((k, s, role[j, s], value[j, s], stamp[j, s]))
        transmissions += len(messages)
        done |= (count == 1).all(axis=1)
        if done.all():
            break
    own_roles = tuple(int(role[i, i]) for i in range(n))
    consistent = all((role[i] == np.array(own_roles)).all() for i in range(n))
    return RolesOutcome(
        rounds=t,
        transmissions=transmissions,
        yields=yields,
        roles=own_roles,
        bijection=sorted(own_roles) == list(range(n)),
        views_consistent=consistent,
        converged=bool(done.all()),
    )


def _loses(p: float, s: int, own_value: float, i: int, tie: str) -> bool:
    if tie == "ge":
        return p >= own_value
    return rules.claim_beats(p, s, own_value, i)
