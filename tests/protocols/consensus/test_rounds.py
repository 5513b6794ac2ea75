"""Mode A (round-synchronised) equals the lock-step engine step for step."""

from __future__ import annotations

import numpy as np
import pytest

from protocols import rules
from protocols.consensus.rounds import run_rounds_sim
from protocols.oracles.lockstep import Stubborn, run_consensus
from swarm_des.config import RadioConfig
from swarm_des.networks import load_network, place_network

RADIOS = {
    "uniform": RadioConfig(),
    "exp+loss": RadioConfig(latency="exp:0.03", loss=0.1, duplication=0.05),
    "lognormal+reorder": RadioConfig(latency="lognormal:-4.5,1.0", duplication=0.1),
}


@pytest.mark.parametrize(
    ("name", "d", "seed", "radio"),
    [
        ("30-1", 30, 0, "uniform"),
        ("30-1", 2, 1, "exp+loss"),
        ("30-2", 10, 2, "lognormal+reorder"),
        ("50-1", 30, 3, "exp+loss"),
        ("100-1", 10, 4, "uniform"),
    ],
)
def test_mode_a_equals_lockstep(name, d, seed, radio):
    net = load_network(name)
    placement = place_network(net)
    initial = rules.initial_preferences(np.random.default_rng(seed), net.size, d)
    ref = run_consensus(net.to_graph(), d, preferences=initial, delta_rule="snapshot")
    cfg = placement.swarm_config(awake=True, radio=RADIOS[radio])
    summary, sim, _ = run_rounds_sim(placement, d, seed=seed, config=cfg)
    assert summary["agreement"]
    assert summary["steps"] == ref.steps
    assert summary["decision"] == ref.decision
    assert all(r.steps == ref.steps for r in sim.protocols)


def test_default_initial_rows_are_the_lockstep_rows():
    net = load_network("30-3")
    summary, *_ = run_rounds_sim(place_network(net), 5, seed=7)
    rows = rules.initial_preferences(np.random.default_rng(7), net.size, 5)
    ref = run_consensus(net.to_graph(), 5, preferences=rows, delta_rule="snapshot")
    assert (summary["steps"], summary["decision"]) == (ref.steps, ref.decision)


def test_mode_a_equals_lockstep_with_forced_and_stubborn_robots():
    # the reference's reversal experiment on 100-3: the same steps and decision (1) as the
    # lock-step engine, whose stubborn robots turn at the start of iteration 5
    net = load_network("100-3")
    forced = dict.fromkeys((22, 34, 36, 50, 57, 61, 72, 87, 91, 92), 0)
    ids = (8, 9, 20, 22, 24, 27, 34, 36, 44, 45, 50, 52, 57, 61, 67, 72, 77, 87, 91, 92)
    ref = run_consensus(
        net.to_graph(),
        30,
        rng=np.random.default_rng(1),
        forced=forced,
        stubborn=Stubborn(ids, 1),
        delta_rule="snapshot",
    )
    summary, sim, _ = run_rounds_sim(
        place_network(net), 30, seed=1, forced=forced, stubborn=dict.fromkeys(ids, (1, 5))
    )
    assert ref.decision == 1
    assert (summary["steps"], summary["decision"]) == (ref.steps, ref.decision)
    assert all(sim.protocols[i].fixed for i in ids)
    assert all(r.p[1] >= 0.5 for r in (sim.protocols[i] for i in ids))
