"""A crash of the role assignment's finality root is taken over (issue 15).

The root (robot 0) starts the finality waves. When it crashes, its neighbours presume it
crashed after ``silence`` seconds, flood the news, and the next robot by id takes the waves
over: the live robots still end one-to-one with consistent views, every one final.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from protocols.roles.protocol import RolesParams
from protocols.roles.run import run_roles_sim
from swarm_des.config import Crash, FaultConfig, RadioConfig
from swarm_des.networks import Placement, load_network, place_network
from swarm_des.testing import placements
from tests.protocols.kit_props import roles_outcome

UNTIL = 60.0


@pytest.fixture(scope="module")
def pl30():
    return place_network(load_network("30-1"))


def _crashed(pl, crashes, *, seed=0, loss=0.0, params=None, until=UNTIL):
    faults = FaultConfig(crashes=tuple(Crash(robot=r, time=t) for r, t in crashes))
    cfg = pl.swarm_config(awake=True, faults=faults, radio=RadioConfig(loss=loss))
    return run_roles_sim(pl, params or RolesParams(), seed=seed, config=cfg, until=until)


def _roots(result):
    return [e.get("root") for e in result.trace if e.kind == "root"]


def _first_wave_end(pl, seed):
    _, _, clean = run_roles_sim(pl, RolesParams(), seed=seed)
    return min(e.time for e in clean.trace if e.kind == "wave")


@pytest.mark.parametrize("moment", ["early", "settling", "mid-wave"])
def test_a_crashed_finality_root_is_taken_over(pl30, moment):
    # early: just after it spoke; settling: while claims still move; mid-wave: while its
    # first finality wave is out (its echoes are still on their way back)
    crash_at = {"early": 0.05, "settling": 0.3, "mid-wave": _first_wave_end(pl30, 0) - 0.01}
    summary, _, result = _crashed(pl30, [(0, crash_at[moment])], loss=0.05)
    assert summary["crashed"] == 1
    assert summary["bijection"] and summary["views_consistent"], summary
    assert summary["finished"], summary
    assert summary["final_time"] < crash_at[moment] + 3.0 + 3.0  # silence + slack
    # every live robot moved its root to robot 1, the next id, and robot 1 ran the wave
    roots = _roots(result)
    assert len(roots) == 29 and set(roots) == {1}
    waves = [e for e in result.trace if e.kind == "wave" and e.time > crash_at[moment]]
    assert waves and {e.robot for e in waves} == {1} and waves[-1].get("ok")


def test_without_the_takeover_the_root_crash_blocks_finality(pl30):
    # the test above can fail: with no crash detection nobody takes over and nobody is final
    summary, _, result = _crashed(pl30, [(0, 0.3)], params=RolesParams(silence=0.0), until=10.0)
    assert not summary["finished"]
    assert _roots(result) == []


def test_the_successor_crashed_too_then_the_next_takes_over():
    # robot 1 crashes first (no root then: only its neighbours note it), robot 0 later;
    # the news of 0 moves the root to 1, which robot 1's neighbours know is down as well
    pl = place_network(load_network("50-1"))
    rest = pl.graph.copy()
    rest.remove_nodes_from([0, 1])
    assert nx.is_connected(rest)  # else robots cut off from robot 2 could not finish
    summary, _, result = _crashed(pl, [(1, 0.3), (0, 1.0)], seed=2)
    assert summary["crashed"] == 2
    assert summary["bijection"] and summary["views_consistent"] and summary["finished"], summary
    assert _roots(result)[-1] == 2
    assert {e.robot for e in result.trace if e.kind == "wave" and e.time > 1.0} == {2}


def test_no_crash_no_takeover(pl30):
    summary, _, result = run_roles_sim(pl30, RolesParams(), seed=3)
    assert summary["finished"]
    assert _roots(result) == []
    assert summary["messages_by_kind"]["by_kind"].get("Down") is None


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pl=placements(("trigrid", "geometric"), min_size=3, max_size=40),
    seed=st.integers(0, 2**16),
    crash_at=st.floats(0.0, 2.5),
    loss=st.sampled_from((0.0, 0.05, 0.1)),
)
def test_property_a_root_crash_at_any_moment_still_ends_one_to_one(pl, seed, crash_at, loss):
    # on any network that the crash leaves connected, at any moment of the run from the
    # start (a crash at 0.0 s: the root never speaks) to well after the first waves
    rest = pl.graph.copy()
    rest.remove_node(0)
    assume(nx.is_connected(rest))
    out = roles_outcome(
        pl,
        seed=seed,
        params=RolesParams(),
        radio=RadioConfig(loss=loss),
        faults=FaultConfig(crashes=(Crash(robot=0, time=crash_at),)),
        until=UNTIL,
    )
    assert out.message is None, out.message


@pytest.mark.slow
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pl=placements(("trigrid", "geometric"), min_size=3, max_size=40),
    seed=st.integers(0, 2**16),
    victim=st.integers(0, 39),
    crash_at=st.floats(0.0, 0.4),
)
def test_property_any_robot_crashed_in_its_first_claims_is_released(pl, seed, victim, crash_at):
    # any robot (not only the root), crashed before it spoke or while its first claims
    # and yields are on their way: the live robots still end one-to-one, every one final
    victim %= len(pl.positions)
    rest = pl.graph.copy()
    rest.remove_node(victim)
    assume(nx.is_connected(rest))
    out = roles_outcome(
        pl,
        seed=seed,
        params=RolesParams(),
        radio=RadioConfig(loss=0.05),
        faults=FaultConfig(crashes=(Crash(robot=victim, time=crash_at),)),
        until=UNTIL,
    )
    assert out.message is None, out.message


_EARLY = (  # a 17-robot geometric network Hypothesis found on a fresh clone
    (1.95, 1.55066642),
    (1.69, 2.00099963),
    (1.17, 2.00099963),
    (1.95, 2.45133284),
    (1.69, 1.10033321),
    (1.43, 2.45133284),
    (2.47, 1.55066642),
    (2.21, 2.00099963),
    (1.43, 1.55066642),
    (0.91, 1.55066642),
    (2.73, 1.10033321),
    (2.73, 2.00099963),
    (3.25, 2.00099963),
    (2.99, 1.55066642),
    (0.65, 1.10033321),
    (0.91, 0.65),
    (3.51, 2.45133284),
)


def _early_placement():
    pos = np.array(_EARLY)
    g = nx.Graph()
    g.add_nodes_from(range(len(pos)))
    g.add_edges_from(
        (i, j)
        for i in range(len(pos))
        for j in range(i + 1, len(pos))
        if np.hypot(*(pos[i] - pos[j])) <= 0.65 + 1e-9
    )
    return Placement(positions=pos, comm_range=0.65, arena=(4.16, 3.1013328398716324), graph=g)


def test_a_root_crashed_in_its_first_claims_is_released_and_taken_over():
    # Crashed at 0.0625 s, robot 0's claim on role 9 reached every view, and robot 16 holds
    # 9 too with a better claim that robot 0 never heard of (it would have yielded). Until
    # the claims of presumed-crashed robots were released, role 9 stayed shared and role 3
    # nobody's in every view, so the successor's waves never saw a permutation.
    crash = FaultConfig(crashes=(Crash(robot=0, time=0.0625),))
    out = roles_outcome(
        _early_placement(),
        seed=3,
        params=RolesParams(),
        radio=RadioConfig(),
        faults=crash,
        until=UNTIL,
    )
    assert out.message is None, out.message
    views = [out.sim.protocols[i].role for i in range(1, 17)]
    assert all(v[0] == -1 for v in views)  # robot 0's claim released everywhere
    assert sorted(int(v[i]) for v, i in zip(views, range(1, 17), strict=True))[0] >= 0
    finals = [e for e in out.result.trace if e.kind == "final"]
    assert len(finals) == 16 and all(e.get("released") == (0,) for e in finals)
    # the test can fail: without crash detection the claim is never released
    blocked = roles_outcome(
        _early_placement(),
        seed=3,
        params=RolesParams(silence=0.0),
        radio=RadioConfig(),
        faults=crash,
        until=10.0,
    )
    assert blocked.message is not None and "held by robots" in blocked.message


@pytest.mark.parametrize("robot", [5, 0])
def test_a_robot_that_crashes_before_it_speaks_leaves_n_minus_1_roles(pl30, robot):
    # its claim never exists: its neighbours, which never heard from it, presume it crashed
    # after ``silence`` seconds and the news releases it everywhere, so the 29 live robots
    # end one-to-one on 29 of the 30 roles (robot 0 is also the finality root)
    summary, sim, result = _crashed(pl30, [(robot, 0.0)])
    assert summary["crashed"] == 1
    assert summary["bijection"] and summary["views_consistent"] and summary["finished"], summary
    assert summary["released"] == [robot] and summary["roles_held"] == 29
    assert summary["final_time"] < 3.0 + 3.0  # silence + slack
    live = [p for i, p in enumerate(sim.protocols) if i != robot]
    roles = sorted(int(p.role[p.me]) for p in live)
    assert len(set(roles)) == 29 and all(0 <= r < 30 for r in roles)
    noticed = {e.robot for e in result.trace if e.kind == "presumed_crashed"}
    assert noticed == set(pl30.graph.neighbors(robot))
    # without crash detection nobody is final (the test above can fail)
    blocked, _, _ = _crashed(pl30, [(robot, 0.0)], params=RolesParams(silence=0.0), until=5.0)
    assert not blocked["finished"] and blocked["released"] == []
