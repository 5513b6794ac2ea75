"""Full-simulation tests of the asynchronous role assignment."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocols.roles.protocol import RolesParams
from protocols.roles.run import run_roles_sim
from swarm_des.config import RadioConfig
from swarm_des.networks import (
    load_network,
    place_network,
)
from swarm_des.testing import HypothesisSchedule, radio_configs
from tests.protocols.kit_props import NETWORKS, roles_outcome

CAP = 200.0


def _ok(summary: dict) -> None:
    assert summary["bijection"], summary
    assert summary["views_consistent"], summary
    assert summary["finished"] and summary["final_time"] < CAP, summary


@pytest.fixture(scope="module")
def pl30():
    return place_network(load_network("30-1"))


@pytest.mark.parametrize("relay", ["gradient", "flood"])
def test_bijection_on_30_1(pl30, relay):
    summary, sim, result = run_roles_sim(pl30, RolesParams(relay=relay), seed=1)
    _ok(summary)
    roles = sorted(int(r.role[r.me]) for r in sim.protocols)
    assert roles == list(range(30))
    # every robot learned finality, and only after the assignment was settled
    finals = [e for e in result.trace if e.kind == "final"]
    assert len(finals) == 30
    assert summary["periods"] >= 9  # at least the diameter of 30-1 in hops


def test_default_design_survives_20_percent_loss():
    pl = place_network(load_network("100-1"))
    cfg = pl.swarm_config(awake=True, radio=RadioConfig(loss=0.2))
    summary, *_ = run_roles_sim(pl, RolesParams(), seed=2, config=cfg)
    _ok(summary)


def test_reference_relay_fails_under_1_percent_loss(pl30):
    cfg = pl30.swarm_config(awake=True, radio=RadioConfig(loss=0.01))
    failures = 0
    for seed in range(5):
        summary, *_ = run_roles_sim(pl30, RolesParams(reference=True), seed=seed, config=cfg)
        failures += not (summary["finished"] and summary["views_consistent"])
    assert failures >= 3
    # ... while with no loss the same relay works
    summary, *_ = run_roles_sim(pl30, RolesParams(reference=True), seed=0)
    assert summary["bijection"] and summary["views_consistent"] and summary["finished"]


def test_equal_preferences_tie_break_yields_exactly_one(pl30):
    pref = np.ones((30, 30))  # every robot wants role 0 equally: (value, id) decides
    summary, sim, _ = run_roles_sim(pl30, RolesParams(), seed=0, preferences=pref)
    _ok(summary)


def test_same_seed_same_trace(pl30):
    a = run_roles_sim(pl30, RolesParams(), seed=4)[2]
    b = run_roles_sim(pl30, RolesParams(), seed=4)[2]
    assert a.digest() == b.digest()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pl=NETWORKS,
    seed=st.integers(0, 2**16),
    radio=radio_configs(duplications=(0.0, 0.1, 0.2)),
    data=st.data(),
)
def test_property_roles_end_in_a_bijection(pl, seed, radio, data):
    # one-to-one roles, consistent views, every robot final by CAP, once, and the message
    # accounting, on any connected network, radio and perturbed schedule
    out = roles_outcome(
        pl,
        seed=seed,
        params=RolesParams(),
        radio=radio,
        schedule=HypothesisSchedule(data),
        until=CAP,
    )
    assert out.message is None, out.message


def test_partition_delays_but_never_breaks_the_bijection(pl30):
    from swarm_des.config import FaultConfig, Partition

    faults = FaultConfig(partitions=(Partition(robots=tuple(range(15)), start=0.0, end=2.0),))
    cfg = pl30.swarm_config(awake=True, faults=faults, radio=RadioConfig(loss=0.05))
    summary, *_ = run_roles_sim(pl30, RolesParams(), seed=3, config=cfg)
    _ok(summary)
    assert summary["final_time"] >= 2.0


@pytest.mark.parametrize("crash_at", [0.2, 0.5])
def test_a_crashed_neighbour_is_dropped_and_finality_is_reached(pl30, crash_at):
    # robot 1, a neighbour of the wave root, crashes before finality: its last claim stays
    # in every view (so the bijection holds), the first wave fails when the root presumes
    # it crashed and the retry, without it, makes every live robot final
    from swarm_des.config import Crash, FaultConfig

    crashes = (Crash(robot=1, time=crash_at),)
    cfg = pl30.swarm_config(awake=True, faults=FaultConfig(crashes=crashes))
    summary, _, result = run_roles_sim(pl30, RolesParams(), seed=1, config=cfg, until=20.0)
    assert summary["crashed"] == 1
    assert summary["bijection"] and summary["views_consistent"] and summary["finished"]
    assert summary["final_time"] < 3.0 + 2.0  # silence + slack
    assert {e.get("neighbour") for e in result.trace if e.kind == "presumed_crashed"} == {1}
    blocked, *_ = run_roles_sim(pl30, RolesParams(silence=0.0), seed=1, config=cfg, until=8.0)
    assert not blocked["finished"]  # without crash detection the wave waits for ever


def test_the_conflict_test_on_new_entries_finds_what_a_full_scan_finds(pl30, monkeypatch):
    # _check looks only at the entries a merge just accepted; a scan of the whole view must
    # never find a better claim on our role that it misses, even with loss and duplicates
    from protocols import rules
    from protocols.roles.protocol import RolesRobot

    misses = []
    incremental = RolesRobot._check

    def checked(self, ctx, accepted):
        me = self.me
        _, _, own, mine = self._entry(me)
        better = [
            s
            for s, (_, _, r, v) in enumerate(map(self._entry, range(len(self.seq))))
            if s != me and r == own and rules.claim_beats(v, s, mine, me)
        ]
        if better and not any(s in accepted for s in better):
            misses.append((me, better))
        incremental(self, ctx, accepted)

    monkeypatch.setattr(RolesRobot, "_check", checked)
    cfg = pl30.swarm_config(awake=True, radio=RadioConfig(loss=0.15, duplication=0.1))
    for seed in range(3):
        summary, *_ = run_roles_sim(pl30, RolesParams(), seed=seed, config=cfg)
        _ok(summary)
    assert misses == []


def test_a_run_whose_views_cannot_fit_in_memory_is_refused(monkeypatch):
    # N robots hold N * N view entries: refused before the first allocation, with the count
    from swarm_des import resources
    from swarm_des.errors import ConfigError

    monkeypatch.setattr(resources, "available_memory", lambda: 2_000_000)
    small = place_network(load_network("30-1"))  # 900 entries: about 22 kB
    summary, *_ = run_roles_sim(small, RolesParams(), seed=0, until=0.1)
    assert summary["robots"] == 30
    # 500-1: 250,000 entries, about 6 MB, refused before the kernel's own check (16 MB)
    with pytest.raises(ConfigError, match=r"roles: view entries \(N \* N\): 250000 needs"):
        run_roles_sim(place_network(load_network("500-1")), RolesParams(), seed=0)


def _robot_with_view(n: int = 3, neighbours: tuple[int, ...] = (1, 2)):
    """Robot 0 of ``n`` (with ``neighbours`` in range) after its start, with its ledger."""
    from protocols.roles.protocol import ClaimLedger, RolesRobot
    from swarm_des.config import SwarmConfig
    from swarm_des.testing import FakeContext
    from swarm_des.world import Neighbour

    claims = ClaimLedger()
    robot = RolesRobot(RolesParams(), preferences=np.linspace(0.1, 0.9, n), claims=claims)
    nbs = tuple(Neighbour(j, 0.1 * j, 0.0, 0.1 * j) for j in neighbours)
    ctx = FakeContext(id=0, config=SwarmConfig(robots=n), neighbours=nbs)
    robot.on_start(ctx)
    return robot, ctx, claims


def test_a_view_keeps_sequence_numbers_in_two_bytes_and_widens_past_32767():
    # the view is a sequence number per source, 2 B while short (issue 14: 10^8 entries at
    # 10,000 robots); a claim numbered past int16 widens it with every value kept, and
    # digests are int32 on the air at either width
    from protocols.roles.messages import ClaimBatch, SeqDigest

    robot, ctx, claims = _robot_with_view()
    assert robot.seq.dtype == np.int16 and robot.seq.tolist() == [0, -1, -1]
    claims.reserve(3)
    claims.by_source[1].append((1, 0, 0, 0.5))
    robot.on_message(ctx, 1, ClaimBatch((claims.by_source[1][0],), (0,)))
    for q in range(40_001):  # robot 2's claims 0..40,000, as if it had yielded 40,000 times
        claims.by_source[2].append((2, q, 1, 0.25))
    narrow = robot._digest_bytes()
    assert SeqDigest(narrow).seqs().tolist() == [0, 0, -1]
    robot.on_message(ctx, 1, ClaimBatch((claims.by_source[2][40_000],), (1,)))
    assert robot.seq.dtype == np.int32 and robot.seq.tolist() == [0, 0, 40_000]
    assert robot.role.tolist() == [2, 0, 1]
    assert SeqDigest(robot._digest_bytes()).seqs().tolist() == [0, 0, 40_000]


def test_the_claim_ledger_refuses_a_claim_out_of_turn_and_a_robot_without_one():
    from protocols.roles.protocol import ClaimLedger, RolesRobot
    from swarm_des.config import SwarmConfig
    from swarm_des.testing import FakeContext

    claims = ClaimLedger()
    claims.reserve(2)
    claims.publish((1, 0, 3, 0.5))
    with pytest.raises(ValueError, match="robot 1's claim 2 published out of turn"):
        claims.publish((1, 2, 3, 0.5))
    with pytest.raises(ValueError, match="robot 0: RolesRobot needs its run's claim ledger"):
        RolesRobot(RolesParams()).on_start(FakeContext(id=0, config=SwarmConfig(robots=2)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_bits_a_neighbour_say_what_exact_hop_tables_would(seed):
    # the relay reads, per neighbour and source, only whether the neighbour is no farther
    # from the source than we are; the 2-bit states must answer that as exact hop tables
    # (the lowest hop count each neighbour announced, and ours) would, for any copies
    from protocols.roles.messages import ClaimBatch

    n, rng = 12, np.random.default_rng(seed)
    nbs = tuple(range(1, 7))  # six neighbours: states in 2 B; robot 9 is not a neighbour
    robot, ctx, claims = _robot_with_view(n, nbs)
    for s in range(1, n):
        claims.publish((s, 0, s % 5, 0.5))
    unknown = 10**6
    nd = {k: [unknown] * n for k in nbs}
    dist = [0] + [unknown] * (n - 1)
    for _ in range(400):
        sender = int(rng.choice((*nbs, 9)))
        srcs = sorted({int(s) for s in rng.integers(0, n, int(rng.integers(1, 4)))})
        hops = [int(h) for h in rng.integers(0, 9, len(srcs))]
        for s, h in zip(srcs, hops, strict=True):  # the exact tables, as before the states
            if sender in nd:
                nd[sender][s] = min(nd[sender][s], h)
            dist[s] = min(dist[s], h + 1)
        if rng.random() < 0.5:
            entries = tuple(claims.by_source[s][0] for s in srcs)
            robot.on_message(ctx, sender, ClaimBatch(entries, tuple(hops)))
        else:
            for s, h in zip(srcs, hops, strict=True):
                robot._hear_hops(sender, s, h)
        for s in range(n):
            assert robot._dist[s] == min(dist[s], robot._unknown)
            if dist[s] == unknown:
                continue  # never heard of: nothing to relay
            for k in nbs:
                near_bit, both = robot._nb_bits[k]
                near = bool(robot._nb_state[s] & near_bit)
                closer = bool(robot._nb_state[s] & both & ~near_bit)
                assert near == (nd[k][s] <= dist[s]), (s, k)
                assert closer == (nd[k][s] == dist[s] - 1), (s, k)


def test_a_network_deeper_than_253_hops_widens_the_hop_table_and_assigns_one_to_one():
    # hop counts are 1 B while short; a path of 300 robots has sources 299 hops away, so
    # every robot's table widens ("unknown" becomes N + 1) and the relay still works
    import networkx as nx

    from swarm_des.networks import place_graph

    graph = nx.path_graph(300)
    nx.set_node_attributes(graph, {i: (0.5 * i, 0.0) for i in graph}, "pos")
    path = place_graph(graph)
    summary, sim, _ = run_roles_sim(path, RolesParams(), seed=0, until=CAP)
    _ok(summary)
    ends = sim.protocols[0], sim.protocols[299]
    assert all(r._unknown == 301 and r._dist.typecode != "B" for r in ends)
    assert ends[0]._dist[299] == 299 and ends[1]._dist[0] == 299
