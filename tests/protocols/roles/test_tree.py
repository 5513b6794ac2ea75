"""Full-simulation tests of the tree role assignment (tickets travelling to role homes)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocols.roles.run import run_tree_roles
from protocols.roles.tree import TreeRolesParams, TreeRolesRobot, _best
from swarm_des.config import RadioConfig
from swarm_des.errors import ProtocolError
from swarm_des.networks import Placement, generate_network, load_network, place_network
from swarm_des.testing import radio_configs
from tests.protocols.kit_props import NETWORKS

CAP = 200.0


def _ok(summary: dict) -> None:
    assert summary["bijection"], summary
    assert summary["homes_agree"], summary
    assert summary["finished"] and summary["final_time"] < CAP, summary


def _deferred_acceptance(pref: np.ndarray) -> list[int]:
    """Robot-proposing Gale-Shapley, one proposal at a time (the test's oracle): robots
    rank roles by value (lower role first on ties), a role ranks robots by (their value
    for it, id). The robot-optimal stable matching, whatever the proposal order."""
    n = len(pref)
    order = [sorted(range(n), key=lambda r, i=i: (-pref[i, r], r)) for i in range(n)]
    nxt = [0] * n
    holder: dict[int, int] = {}
    free = list(range(n))
    while free:
        i = free.pop()
        r = order[i][nxt[i]]
        nxt[i] += 1
        h = holder.get(r)
        if h is None:
            holder[r] = i
        elif (pref[i, r], i) > (pref[h, r], h):
            holder[r] = i
            free.append(h)
        else:
            free.append(i)
    roles = [-1] * n
    for r, i in holder.items():
        roles[i] = r
    return roles


@pytest.fixture(scope="module")
def pl30():
    return place_network(load_network("30-1"))


def test_one_to_one_on_30_1_with_a_spanning_tree_and_labels_0_to_n(pl30):
    summary, sim, result = run_tree_roles(pl30, TreeRolesParams(), seed=1)
    _ok(summary)
    robots: list[TreeRolesRobot] = sim.protocols
    assert sorted(r.own_role for r in robots) == list(range(30))
    assert sorted(r.label for r in robots) == list(range(30))
    # the parents form a spanning tree of the network's edges, rooted at robot 0
    tree = nx.Graph((i, r.parent) for i, r in enumerate(robots) if r.parent >= 0)
    assert nx.is_tree(tree) and tree.number_of_nodes() == 30
    assert all(pl30.graph.has_edge(*e) for e in tree.edges)
    assert robots[0].parent == -1 and robots[0].label == 0
    # a subtree's labels are an interval starting at its root's label
    for i, r in enumerate(robots):
        below = nx.descendants(nx.bfs_tree(tree, 0), i) | {i}
        assert sorted(robots[j].label for j in below) == list(range(r.label, r.label + r.size))
    finals = [e for e in result.trace if e.kind == "final"]
    assert len(finals) == 30
    assert summary["tree_depth"] >= nx.eccentricity(pl30.graph, 0)


@pytest.mark.parametrize("seed", [0, 3])
@pytest.mark.parametrize("size", [12, 40])
def test_with_patience_past_n_the_result_is_the_deferred_acceptance_matching(size, seed):
    # No robot ever runs out of ranked roles, so the homes run Gale-Shapley, and its
    # robot-optimal stable matching does not depend on the order proposals arrive in:
    # the asynchronous run must end in exactly the oracle's matching.
    pl = place_network(generate_network(size, seed + 7))
    pref = np.random.default_rng(seed).random((size, size))
    params = TreeRolesParams(patience=size - 1)
    cfg = pl.swarm_config(awake=True, radio=RadioConfig(latency="exp:0.02", loss=0.1))
    summary, sim, _ = run_tree_roles(pl, params, seed=seed, config=cfg, preferences=pref)
    _ok(summary)
    assert [r.own_role for r in sim.protocols] == _deferred_acceptance(pref)
    assert summary["leftovers"] == 0


@pytest.mark.parametrize("patience", [0, 2, 8])
def test_no_robot_is_refused_a_ranked_role_held_by_a_weaker_claim(patience):
    # the stability of ranked claims: every role a robot ranked above the one it ended
    # with is held by a robot whose (value, id) for it is larger (holders only improve)
    pl = place_network(generate_network(60, 4))
    pref = np.random.default_rng(patience).random((60, 60))
    summary, sim, _ = run_tree_roles(
        pl, TreeRolesParams(patience=patience), seed=2, preferences=pref
    )
    _ok(summary)
    robots: list[TreeRolesRobot] = sim.protocols
    owner = {r.own_role: i for i, r in enumerate(robots)}
    for i, r in enumerate(robots):
        ranked = _best(pref[i], patience + 1)
        above = ranked if r.rank < 0 else ranked[: r.rank]
        for role, value in above:
            h = owner[role]
            assert (pref[h, role], h) > (value, i), (i, role, h)
    assert summary["leftovers"] == sum(r.rank == -1 for r in robots) > 0


def test_it_survives_loss_and_duplication_on_100_1():
    pl = place_network(load_network("100-1"))
    radio = RadioConfig(loss=0.2, duplication=0.1)
    summary, *_ = run_tree_roles(
        pl, TreeRolesParams(), seed=2, config=pl.swarm_config(awake=True, radio=radio)
    )
    _ok(summary)
    assert summary["messages_by_kind"]["lost"] > 0


def test_equal_preferences_are_settled_by_id(pl30):
    # everyone ranks roles 0.. alike: role r goes to the largest id among its claimants
    summary, sim, _ = run_tree_roles(
        pl30, TreeRolesParams(patience=3), seed=0, preferences=np.ones((30, 30))
    )
    _ok(summary)
    robots = sim.protocols
    assert [robots[29].own_role, robots[28].own_role, robots[27].own_role] == [0, 1, 2]


def test_same_seed_same_trace(pl30):
    a = run_tree_roles(pl30, TreeRolesParams(), seed=4)[2]
    b = run_tree_roles(pl30, TreeRolesParams(), seed=4)[2]
    assert a.digest() == b.digest()


def test_a_network_the_tree_cannot_span_is_reported_and_never_labelled():
    # two robots out of each other's range: the root's tree holds 1 of the 2
    pos = np.array([[1.0, 1.0], [9.0, 9.0]])
    pl = Placement(pos, 1.0, (10.0, 10.0), nx.empty_graph(2))
    summary, sim, result = run_tree_roles(pl, TreeRolesParams(), seed=0, until=5.0)
    assert not summary["finished"] and not summary["bijection"]
    assert [dict(e.data) for e in result.trace if e.kind == "tree_incomplete"] == [
        {"size": 1, "robots": 2}
    ]
    assert all(r.label == -1 for r in sim.protocols)


@pytest.mark.parametrize("bad", [{"patience": -1}, {"rto": 0.0}, {"batch": -0.01}, {"root": 1.5}])
def test_bad_parameters_are_refused_by_name(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        TreeRolesParams(**bad)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pl=NETWORKS,
    seed=st.integers(0, 2**16),
    radio=radio_configs(duplications=(0.0, 0.1, 0.2)),
    patience=st.integers(0, 10),
    batch=st.sampled_from([0.0, 0.01, 0.05]),
    root=st.integers(0, 2**16),
)
def test_property_tree_roles_end_one_to_one_and_final(pl, seed, radio, patience, batch, root):
    # any connected network, radio, patience, batch and root: a permutation, every home
    # holding its role's robot, every robot final by CAP and exactly once
    n = pl.graph.number_of_nodes()
    params = TreeRolesParams(root=root % n, patience=patience, batch=batch)
    cfg = pl.swarm_config(awake=True, radio=radio)
    summary, _, result = run_tree_roles(pl, params, seed=seed, config=cfg, until=CAP)
    _ok(summary)
    finals = [e.robot for e in result.trace if e.kind == "final"]
    assert sorted(finals) == list(range(n))


def test_the_command_runs_the_tree_method_and_its_folder_replays(tmp_path, capsys):
    import json
    import tomllib

    from swarm_des.cli import main
    from swarm_des.commands import replay

    out = tmp_path / "t"
    argv = ["run", "roles", "--method", "tree", "--patience", "2", "--network", "100-1"]
    assert main([*argv, "--seed", "2", "--out", str(out), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["mode"] == "tree" and first["bijection"] and first["homes_agree"]
    table = tomllib.loads((out / "config.toml").read_text())["protocol"]
    assert table["method"] == "tree" and table["patience"] == 2
    assert replay(out)["matches"]
    assert main(["run", "roles", "--config", str(out / "config.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["digest"] == first["digest"]


def test_the_command_refuses_crashes_with_the_tree_method(capsys):
    from swarm_des.cli import main

    assert main(["run", "roles", "--method", "tree", "--crash", "3@0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not survive crashes" in err[0] and "claims" in err[0]


def test_a_robot_draws_only_its_best_preferences_with_the_right_law():
    # the j-th largest of n uniforms has mean (n + 1 - j) / (n + 1); its roles are a
    # uniform subset: distinct, every role as likely
    from protocols.roles.tree import _top_draws

    rng = np.random.default_rng(11)
    n, k, runs = 50, 5, 4000
    draws = [_top_draws(rng, n, k) for _ in range(runs)]
    values = np.array([[v for _, v in d] for d in draws])
    roles = np.array([[r for r, _ in d] for d in draws])
    assert (np.diff(values, axis=1) < 0).all() and (values < 1).all()
    expected = (n + 1 - np.arange(1, k + 1)) / (n + 1)
    assert np.abs(values.mean(axis=0) - expected).max() < 0.003
    assert all(len(set(row)) == k for row in roles.tolist())
    counts = np.bincount(roles.ravel(), minlength=n)
    assert counts.min() > 0.8 * runs * k / n and counts.max() < 1.2 * runs * k / n
    assert sorted(r for r, _ in _top_draws(rng, 3, 10)) == [0, 1, 2]  # k > n: all n


@pytest.mark.parametrize("end", [1.0, 4.0])
def test_a_partition_that_heals_delays_but_never_breaks_the_assignment(pl30, end):
    # half the swarm cut off from t = 0: the tree cannot span it until the cut heals (the
    # retransmissions get through then), so nobody is final before ``end``
    from swarm_des.config import FaultConfig, Partition

    faults = FaultConfig(partitions=(Partition(robots=tuple(range(15)), start=0.0, end=end),))
    cfg = pl30.swarm_config(awake=True, faults=faults, radio=RadioConfig(loss=0.05))
    summary, sim, _ = run_tree_roles(pl30, TreeRolesParams(), seed=3, config=cfg)
    _ok(summary)
    assert min(r.final_time for r in sim.protocols) >= end


class _ForgetsTheDisplaced(TreeRolesRobot):
    """Planted bug: a home that takes a better ticket drops the one it held."""

    def _judge(self, ctx, claim):
        best = self.holder
        if best is not None and (claim[0], claim[1]) > (best[0], best[1]):
            self.holder = claim
            self.refusals += 1
            return
        super()._judge(ctx, claim)


class _FinalOneRoleEarly(TreeRolesRobot):
    """Planted bug: the root sends Final once N - 1 roles are held."""

    def _tally(self, ctx, count, k):
        super()._tally(ctx, count, k)
        if self.me == self.params.root and count == 0 and self._total[0] == self.n - 1:
            self._spread_final(ctx)


class _LosesRoutedItems(TreeRolesRobot):
    """Planted bug: a robot that knows its role leaves (drops what it should route on)."""

    def _route(self, ctx, item):
        if self.final and item[1] != self.label:
            return
        super()._route(ctx, item)


def _checks_hold(pl, robot, seed):
    try:
        s, *_ = run_tree_roles(pl, TreeRolesParams(patience=2), seed=seed, until=60.0, robot=robot)
    except ProtocolError:  # a robot's own invariant tripped (the run stops there)
        return False
    return s["bijection"] and s["homes_agree"] and s["finished"]


@pytest.mark.parametrize("bug", [_ForgetsTheDisplaced, _FinalOneRoleEarly, _LosesRoutedItems])
def test_the_checks_catch_planted_bugs(bug):
    # the checks of the tests above (one-to-one, homes agree, every robot final) fail for
    # each broken variant on some of ten generated networks, and hold for the real robot
    failed = 0
    for k in range(10):
        pl = place_network(generate_network(20 + 4 * k, 100 + k))
        assert _checks_hold(pl, TreeRolesRobot, k), k
        failed += not _checks_hold(pl, bug, k)
    assert failed >= 3, failed
