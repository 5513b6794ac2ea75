"""Loop decision making and loop role assignment: lock-step engine and asynchronous robots."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocols import rules
from protocols.consensus.loop_run import place_loop, run_loop_sim
from protocols.oracles.lockstep_loop import arc_sizes, run_loop_consensus
from swarm_des.config import RadioConfig
from swarm_des.testing import latency_specs


def test_arc_sizes_walk_and_wrap():
    dec = np.array([1, 1, 2, 2, 2, 1])
    assert arc_sizes(dec, roles=False).tolist() == [3, 3, 3, 3, 3, 3]
    assert arc_sizes(np.array([0, 1, 2, 3]), roles=True).tolist() == [4, 4, 4, 4]
    assert arc_sizes(np.array([0, 1, 0, 1]), roles=True).tolist() == [2, 2, 2, 2]


@pytest.mark.parametrize("seed", [33, 114])
def test_equal_split_stalemate_reproduces_and_tie_break_removes_it(seed):
    stuck = run_loop_consensus(30, 11, rng=np.random.default_rng(seed), max_steps=1500)
    assert not stuck.converged
    assert sorted(np.bincount(stuck.decisions)[np.bincount(stuck.decisions) > 0]) == [15, 15]
    fixed = run_loop_consensus(30, 11, rng=np.random.default_rng(seed), tie_break=True)
    assert fixed.converged and len(set(fixed.decisions)) == 1


def test_lockstep_loop_roles_give_a_common_offset_and_a_bijection():
    stalled = run_loop_consensus(30, roles=True, rng=np.random.default_rng(22), max_steps=1500)
    assert not stalled.converged
    for seed in (0, 1, 22):
        out = run_loop_consensus(30, roles=True, rng=np.random.default_rng(seed), tie_break=True)
        assert out.converged and out.bijection
        offsets = {(d - i) % 30 for i, d in enumerate(out.decisions)}
        assert offsets == {out.offset}


def test_loop_tie_break_rule():
    assert rules.loop_tie_break([15.0, 15.0], [4, 2]) == [15.0, 22.5]
    assert rules.loop_tie_break([15.0, 14.0], [4, 2]) == [15.0, 14.0]
    assert rules.loop_tie_break([15.0, 15.0], [3, 3]) == [15.0, 15.0]


def test_place_loop_has_only_loop_neighbours_in_range():
    pl = place_loop(30)
    pos = pl.positions
    dist = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    within = (dist <= pl.comm_range) & ~np.eye(30, dtype=bool)
    assert within.sum(axis=1).tolist() == [2] * 30


def test_async_loop_decision_making():
    summary, sim, _ = run_loop_sim(30, roles=False, decisions=11, seed=1)
    assert summary["agreement"] and len(set(summary["final"])) == 1


def test_async_loop_roles_with_a_shuffled_ring():
    ring = np.random.default_rng(5).permutation(30).tolist()
    summary, sim, _ = run_loop_sim(30, roles=True, seed=5, ring=ring)
    assert summary["agreement"] and summary["bijection"]
    # robot ring[k] sits at loop order k: its role is the common offset + k
    offset = (summary["final"][ring[0]]) % 30
    assert all(summary["final"][ring[k]] == (offset + k) % 30 for k in range(30))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(3, 40),
    seed=st.integers(0, 2**16),
    latency=latency_specs(),
    loss=st.floats(0.0, 0.3),
    duplication=st.floats(0.0, 0.2),
)
def test_property_loop_roles_end_in_a_bijection(n, seed, latency, loss, duplication):
    ring = np.random.default_rng(seed).permutation(n).tolist()
    radio = RadioConfig(latency=latency, loss=loss, duplication=duplication)
    cfg = place_loop(n).swarm_config(awake=True, radio=radio)
    summary, *_ = run_loop_sim(n, roles=True, seed=seed, ring=ring, config=cfg, until=300.0)
    assert summary["agreement"] and summary["bijection"], summary


@pytest.mark.parametrize(("robot", "at"), [(0, 0.0), (0, 0.5), (0, 1.5), (4, 0.5)])
def test_loop_decision_survives_a_crash_and_the_root_is_taken_over(robot, at):
    # Robot 0 is the designated root. Before, a presumed-crashed loop neighbour made its
    # neighbours' rule raise (KeyError on the dropped neighbour's row) and a crashed root
    # left nobody to start waves. Now the loop is a chain around the crash, the root's
    # right neighbour (robot 1) takes over, and every live robot commits one decision.
    from swarm_des.config import Crash, FaultConfig

    pl = place_loop(10)
    cfg = pl.swarm_config(awake=True, faults=FaultConfig(crashes=(Crash(robot=robot, time=at),)))
    summary, sim, result = run_loop_sim(
        10, roles=False, decisions=3, seed=1, config=cfg, until=120.0
    )
    assert summary["crashed"] == 1 and summary["agreement"]
    assert summary["stop_reason"] == "stop_when"
    takeovers = [e for e in result.trace if e.kind == "loop_root_takeover"]
    if robot == 0:
        assert [e.robot for e in takeovers] == [1]
        waves = [e for e in result.trace if e.kind == "wave" and e.get("ok")]
        assert waves and waves[-1].robot == 1
    else:
        assert takeovers == []
