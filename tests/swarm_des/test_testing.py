"""The helpers swarm_des.testing offers users for their own property tests."""

import networkx as nx
import pytest
from hypothesis import Phase, find, given, settings
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample

from protocols.gossip.protocol import EchoMax, GossipMax
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.schedule import CopyInfo
from swarm_des.simulation import Simulation
from swarm_des.testing import (
    BurstSource,
    CommitWatch,
    FakeContext,
    HypothesisSchedule,
    LossBurst,
    check_agreement,
    check_counters,
    check_integrity,
    check_messages,
    check_roles,
    check_termination,
    check_validity,
    fault_plans,
    make_placement,
    placements,
    require,
    swarm_configs,
)


@settings(max_examples=15, deadline=None)
@given(swarm_configs(max_robots=20))
def test_swarm_configs_are_valid_and_runnable(cfg):
    assert isinstance(cfg, SwarmConfig) and 2 <= cfg.robots <= 20
    sim = Simulation(cfg, lambda i: GossipMax(), seed=1)
    sim.run(until=1.5)
    check_counters(sim.counters)


def test_fake_context_records_what_a_protocol_does():
    ctx = FakeContext(id=3)
    p = GossipMax()
    p.on_start(ctx)
    assert p.best == 3 and len(ctx.broadcasts) == 1
    assert ctx.has_timer("turn") and ctx.velocity != (0.0, 0.0)
    ctx.clear()
    assert ctx.broadcasts == [] and ctx.has_timer("turn")


# -- strategies ---------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(placements(min_size=2, max_size=25, max_diameter=6))
def test_placements_are_connected_range_graphs_within_bounds(pl):
    n = len(pl.positions)
    assert 2 <= n <= 25 and nx.is_connected(pl.graph) and nx.diameter(pl.graph) <= 6
    sim = Simulation(pl.swarm_config(awake=True), lambda i: GossipMax(), positions=pl.positions)
    assert set(map(frozenset, sim.graph.range_graph(0.0).edges)) == set(
        map(frozenset, pl.graph.edges)
    )


@pytest.mark.parametrize(
    ("kind", "size", "edges", "diameter"),
    [("line", 6, 5, 5), ("loop", 8, 8, 4), ("loop", 3, 3, 1), ("loop", 2, 1, 1)],
)
def test_lines_and_loops_have_their_shape(kind, size, edges, diameter):
    pl = make_placement(kind, size)
    assert pl.graph.number_of_edges() == edges and nx.diameter(pl.graph) == diameter


def test_placements_reject_bad_bounds():
    with pytest.raises(ValueError, match="kinds: each one of trigrid"):
        placements(kinds=("star",))
    with pytest.raises(ValueError, match="min_size <= max_size"):
        placements(min_size=5, max_size=3)


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_fault_plans_crash_only_non_cut_robots_and_heal(data):
    pl = data.draw(placements(kinds=("trigrid", "line"), min_size=3, max_size=20))
    plan = data.draw(fault_plans(pl, horizon=5.0, max_crashes=3, max_partitions=2, max_bursts=2))
    live = pl.graph.subgraph(set(pl.graph) - plan.crashed)
    assert nx.is_connected(live)  # no crash cut the network
    for c in plan.crashes:
        assert 0.0 <= c.time <= 5.0
    for p in plan.partitions:
        assert 0.0 <= p.start <= 5.0 < p.end + 5.0 and p.end - p.start <= 2.0 + 1e-9
    for b in plan.bursts:
        assert 0.0 <= b.start < b.end <= 6.0
    cfg = pl.swarm_config(awake=True, faults=plan.faults)
    sim = Simulation(cfg, lambda i: GossipMax(), positions=pl.positions, schedule=plan.source())
    sim.run(until=3.0)
    assert check_messages(sim.counters) is None
    assert plan.describe().count("\n") == max(
        0, len(plan.crashes) + len(plan.partitions) + len(plan.bursts) - 1
    )


def test_fault_plans_shrink_to_fewer_later_shorter_faults():
    pl = make_placement("line", 6)
    plan = find(
        fault_plans(pl, horizon=5.0, max_crashes=2, max_partitions=2, max_bursts=2),
        lambda p: len(p.crashes) >= 1 and len(p.partitions) >= 1,
        settings=settings(database=None, derandomize=True),
    )
    assert len(plan.crashes) == 1 and len(plan.partitions) == 1 and not plan.bursts
    assert plan.crashes[0].time == 5.0 and plan.partitions[0].start == 5.0
    assert plan.partitions[0].end == pytest.approx(5.01)


def test_a_crash_of_a_cut_vertex_only_when_allowed():
    pl = make_placement("line", 3)  # robot 1 is the only cut vertex
    strat = fault_plans(pl, horizon=1.0, max_crashes=1, max_partitions=0, max_bursts=0)
    with pytest.raises(NoSuchExample):
        find(strat, lambda p: 1 in p.crashed, settings=settings(database=None, max_examples=200))
    anyone = fault_plans(pl, horizon=1.0, crash_cut_vertices=True, max_partitions=0, max_bursts=0)
    assert find(anyone, lambda p: 1 in p.crashed, settings=settings(database=None)).crashed == {1}


def test_a_loss_burst_loses_only_in_its_window():
    src = BurstSource((LossBurst(start=1.0, end=2.0, loss=1.0),))
    assert src.fate(CopyInfo(0, "Best", 0, 1, 0.5, 0.01)) is None
    assert src.fate(CopyInfo(1, "Best", 0, 1, 1.5, 0.01)).action == "lose"
    assert src.fate(CopyInfo(2, "Best", 0, 1, 2.0, 0.01)) is None
    with pytest.raises(ConfigError, match="LossBurst: needs 0 <= start < end"):
        LossBurst(start=2.0, end=1.0, loss=0.5)


# -- the Hypothesis schedule ----------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(st.data())
def test_hypothesis_schedule_perturbs_at_most_its_budget_of_the_named_kinds(data):
    pl = make_placement("trigrid", 8, 2)
    src = HypothesisSchedule(data, max_perturbations=4, max_gap=30, kinds=("Data",))
    sim = Simulation(
        pl.swarm_config(awake=True),
        lambda i: EchoMax(),
        positions=pl.positions,
        schedule=src,
    )
    result = sim.run(until=60.0)
    assert len(src.applied) <= 4 and all(p.kind == "Data" for p in src.applied)
    assert result.stop_reason == "quiescent" and all(p.done for p in sim.protocols)
    assert check_messages(sim.counters) is None
    # what was applied replays to the same run
    again = Simulation(
        pl.swarm_config(awake=True),
        lambda i: EchoMax(),
        positions=pl.positions,
        schedule=src.schedule(),
    )
    assert again.run(until=60.0).digest() == result.digest()


def test_a_failing_schedule_shrinks_to_the_copy_that_matters():
    # a property broken by one lost copy of robot 0's first message to robot 1: the
    # shrunk example perturbs exactly that copy
    found = []

    @settings(database=None, derandomize=True, max_examples=200, deadline=None)
    @given(st.data())
    def prop(data):
        src = HypothesisSchedule(data, max_gap=5, actions=("delay", "lose"))
        pl = make_placement("line", 3)
        cfg = pl.swarm_config(awake=True)
        sim = Simulation(
            cfg, lambda i: GossipMax(), positions=pl.positions, schedule=src, message_log=True
        )
        sim.run(until=0.2)
        first = next(r for r in sim.radio.log if r.sender == 0 and r.receiver == 1)
        found.append(src.applied)
        assert first.outcome == "delivered"

    with pytest.raises(AssertionError):
        prop()
    shrunk = found[-1]
    assert len(shrunk) == 1 and shrunk[0].action == "lose"
    assert (shrunk[0].sender, shrunk[0].receiver) == (0, 1)


# -- checkers -----------------------------------------------------------------------------
def test_checkers_name_robots_and_times():
    commits = {0: [(1.0, 2)], 1: [(1.5, 2), (2.5, 3)], 2: [(9.0, 7)]}
    assert check_agreement(commits, [0, 1]) is None
    with pytest.raises(AssertionError, match=r"7 by robot 2 \(t=9.000000\)"):
        require(check_agreement(commits, [0, 1, 2]))
    assert check_validity(commits, {0: 2, 1: 3, 2: 7}) is None
    assert "robot 2 committed 7 at t=9.000000, nobody's option" in check_validity(
        commits, {0: 2, 1: 3}
    )
    assert "robots 1 committed more than once (robot 1: 2 at t=1.500000, 3 at t=2.500000)" in (
        check_integrity(commits)
    )
    msg = check_termination(commits, [0, 1, 2, 3], by=5.0)
    assert "robots 3 never committed" in msg and "robot 2 at t=9.000000" in msg
    assert check_termination(commits, [0, 1], by=5.0) is None
    assert check_roles([1, 0, 2], {0: [1, 0, 2], 1: [1, 0, 2]}) is None
    msg = check_roles([1, 1, 2], {0: [1, 1, 2], 2: [1, 0, 2]})
    assert "role 1 held by robots 0, 1" in msg and "role(s) 0 held by nobody" in msg
    assert "robot 2 thinks robot 1 holds 0, it holds 1" in msg
    require(None, None)


def test_commit_watch_checks_at_every_commit_event():
    class Early(GossipMax):
        def on_start(self, ctx):
            super().on_start(ctx)
            if ctx.id == 0:
                ctx.record("commit", decision=0)  # before anyone else holds 0

    pl = make_placement("line", 3)
    watch = CommitWatch(lambda sim, i: sim.protocols[i].best, pl.graph)
    sim = Simulation(
        pl.swarm_config(awake=True),
        lambda i: Early(),
        positions=pl.positions,
        observers=(watch,),
    )
    sim.run(until=0.5)
    assert watch.commits == 1
    assert watch.check().startswith(
        "no commit before agreement: robot 0 committed 0 at t=0.000000 while robots"
    )


def test_check_messages_finds_a_broken_account():
    sim = Simulation(
        SwarmConfig(robots=4, dormant=(0.0, 0.0), arena=(1.0, 1.0)), lambda i: GossipMax(), seed=2
    )
    sim.run(until=1.0)
    assert check_messages(sim.counters) is None
    sim.counters.delivered += 1
    assert "copies" in check_messages(sim.counters) and "delivered" in check_messages(sim.counters)
    with pytest.raises(AssertionError, match="messages: copies"):
        check_counters(sim.counters)


@pytest.mark.slow
def test_the_readme_example_finds_the_broken_variant():
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Property testing", 1)[1]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[0]
    scope = {"__name__": "readme_property_example"}
    # the example's settings inherit the profile loaded when it is defined: this one skips
    # Hypothesis' explain phase, which reruns the shrunk case many times (5x the search)
    settings.register_profile("readme-example", phases=(Phase.generate, Phase.shrink))
    previous = getattr(settings, "_current_profile", None) or "default"
    settings.load_profile("readme-example")
    try:
        exec(compile(code, "README.md", "exec"), scope)
    finally:
        settings.load_profile(previous)
    with pytest.raises(AssertionError, match=r"never committed(.|\n)*1 perturbed message copies"):
        scope["test_every_robot_commits_one_decision"]()
