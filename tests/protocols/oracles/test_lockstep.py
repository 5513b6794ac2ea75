"""Tests of the lock-step engines against the reference's medians (legacy stream, seeds 0-9)."""

from __future__ import annotations

import numpy as np
import pytest

from protocols.oracles.lockstep import Stubborn, legacy_rng, run_consensus, run_roles
from swarm_des.networks import generate_network, load_network


@pytest.fixture(scope="module")
def g30():
    return load_network("30-1").to_graph()


def test_consensus_500_1_medians_match_the_reference_exactly():
    g = load_network("500-1").to_graph()
    steps = [run_consensus(g, 2, rng=legacy_rng(s)).steps for s in range(10)]
    assert np.median(steps) == 13.5


@pytest.mark.slow
def test_consensus_500_1_d30_median_is_109_5():
    d, median = 30, 109.5
    g = load_network("500-1").to_graph()
    assert np.median([run_consensus(g, d, rng=legacy_rng(s)).steps for s in range(10)]) == median


def test_roles_300_1_median_matches_the_reference_exactly():
    g = load_network("300-1").to_graph()
    runs = [run_roles(g, rng=legacy_rng(s)) for s in range(10)]
    assert np.median([r.rounds for r in runs]) == 111
    assert np.median([r.transmissions for r in runs]) == 242420
    assert all(r.bijection and r.views_consistent for r in runs)


def test_consensus_agrees_and_stops(g30):
    out = run_consensus(g30, 30, rng=np.random.default_rng(4), track_entropy=True)
    assert out.converged and out.groups[-1] == 1
    assert (out.final.argmax(axis=1) == out.decision).all()
    assert 1 <= out.rank <= 30
    assert len(out.groups) == out.steps + 1 == len(out.entropy_sum)
    assert np.allclose(out.final.sum(axis=1), 1.0)


def test_snapshot_rule_differs_little_from_live(g30):
    live = [run_consensus(g30, 30, rng=legacy_rng(s)).steps for s in range(10)]
    snap = [
        run_consensus(g30, 30, rng=legacy_rng(s), delta_rule="snapshot").steps for s in range(10)
    ]
    assert abs(np.mean(live) - np.mean(snap)) < 5


def test_stubborn_minority_reverses_the_decision():
    g = load_network("100-3").to_graph()
    forced = dict.fromkeys((22, 34, 36, 50, 57, 61, 72, 87, 91, 92), 0)
    stub = Stubborn(
        (8, 9, 20, 22, 24, 27, 34, 36, 44, 45, 50, 52, 57, 61, 67, 72, 77, 87, 91, 92), 1
    )
    outs = [run_consensus(g, 30, rng=legacy_rng(s), forced=forced, stubborn=stub) for s in range(5)]
    assert all(o.converged and o.decision == 1 for o in outs)


def test_forced_middle_wins():
    g = load_network("100-3").to_graph()
    forced = dict.fromkeys((0, 1, 2, 5, 7, 10, 11, 12, 13, 35), 0)
    outs = [run_consensus(g, 30, rng=legacy_rng(s), forced=forced) for s in range(5)]
    assert all(o.decision == 0 for o in outs)


def test_roles_ties_both_yield_with_ge_and_one_with_lex():
    g = generate_network(3, seed=0).to_graph()
    pref = np.array([[1.0, 0.5, 0.1], [1.0, 0.4, 0.2], [0.3, 0.2, 1.0]])
    lex = run_roles(g, preferences=pref, tie="lex")
    ge = run_roles(g, preferences=pref, tie="ge")
    assert lex.bijection and lex.views_consistent
    assert lex.yields == 1 and lex.roles[1] == 0  # (1.0, id 1) beats (1.0, id 0)
    assert ge.yields >= 2  # both claimants of role 0 yield


def test_roles_bijection_on_random_networks():
    for seed in range(5):
        g = generate_network(40, seed).to_graph()
        out = run_roles(g, rng=np.random.default_rng(seed), tie="lex")
        assert out.bijection and out.views_consistent and out.converged


def test_bad_options(g30):
    with pytest.raises(ValueError, match="delta_rule"):
        run_consensus(g30, 3, delta_rule="other")
    with pytest.raises(ValueError, match="host_weight"):
        run_consensus(g30, 3, host_weight="other")
