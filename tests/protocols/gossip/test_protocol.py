"""Gossip-max: unit rules on a fake context, full runs, and properties under faults."""

import networkx as nx
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.blocks.reliable import Ack, Data
from protocols.gossip.protocol import Done, EchoMax, GossipMax, Wave
from swarm_des.config import RadioConfig, SwarmConfig
from swarm_des.simulation import Simulation
from swarm_des.testing import (
    ChainSource,
    FakeContext,
    HypothesisSchedule,
    check_agreement,
    check_integrity,
    check_messages,
    check_termination,
    check_validity,
    commits_from_trace,
    fault_plans,
    placements,
    require,
    swarm_configs,
)
from swarm_des.world import Neighbour


def test_echo_larger_wave_extinguishes_smaller():
    ctx = FakeContext(id=2, neighbours=(Neighbour(1, 0.3, 0, 0.3), Neighbour(5, -0.3, 0, 0.3)))
    p = EchoMax()
    p.on_start(ctx)
    assert sorted(to for to, _ in ctx.sent) == [1, 5]
    ctx.clear()
    p.on_message(ctx, 5, Data(0, Wave(5)))  # larger wave from 5: adopt, forward to 1
    assert p.best == 5 and p.father == 5
    assert (1, Data(1, Wave(5))) in ctx.sent  # seq 1: seq 0 carried its own wave
    assert (5, Ack(0)) in ctx.sent
    ctx.clear()
    p.on_message(ctx, 1, Data(0, Wave(1)))  # smaller wave: ignored (only acked)
    assert ctx.sent == [(1, Ack(0))]
    p.on_message(ctx, 1, Data(2, Wave(5)))  # echo from 1 completes: echo to father 5
    assert any(to == 5 and isinstance(m, Data) and m.payload == Wave(5) for to, m in ctx.sent)
    assert not p.done
    p.on_message(ctx, 5, Data(1, Done(5)))
    assert p.done and p.best == 5


def test_duplicate_frames_are_processed_once():
    ctx = FakeContext(id=0, neighbours=(Neighbour(1, 0.3, 0, 0.3),))
    p = EchoMax()
    p.on_start(ctx)
    p.on_message(ctx, 1, Data(0, Done(1)))
    p.on_message(ctx, 1, Data(0, Done(1)))
    assert [k for k, _ in ctx.records] == ["done"]


def component_answers_ok(sim, graph):
    for comp in nx.connected_components(graph):
        if any(sim.protocols[i].best != max(comp) for i in comp):
            return False
    return True


@settings(max_examples=20, deadline=None)
@given(
    cfg=swarm_configs(max_robots=60).map(lambda c: c.replace(arena=(3.0, 3.0), dormant=(0.0, 0.5))),
    seed=st.integers(0, 2**20),
    data=st.data(),
)
def test_echo_terminates_with_component_max_under_faults(cfg, seed, data):
    # robots placed at random (components of any shape), any radio, perturbed copies
    sim = Simulation(cfg, lambda i: EchoMax(), seed=seed, schedule=HypothesisSchedule(data))
    graph = sim.graph.range_graph(0.0)
    result = sim.run(until=120.0)
    assert result.stop_reason == "quiescent"  # every robot detected the end and stopped
    assert all(p.done for p in sim.protocols)
    assert component_answers_ok(sim, graph)
    done = commits_from_trace(result.trace, kind="done", field="leader")
    require(
        check_integrity(done),
        check_termination(done, range(cfg.robots), by=120.0, verb="knew the leader"),
        check_messages(sim.counters),
    )


@settings(max_examples=20, deadline=None)
@given(pl=placements(max_size=40), seed=st.integers(0, 2**20), data=st.data())
def test_echo_elects_the_max_through_partitions_and_loss_bursts(pl, seed, data):
    # a connected network, partitions that heal and bursts of loss (the kit's fault plans)
    # and perturbed copies: the reliable links carry the election through all of them
    plan = data.draw(fault_plans(pl, horizon=3.0, max_crashes=0, max_partitions=2, max_bursts=2))
    cfg = pl.swarm_config(awake=True, faults=plan.faults)
    source = ChainSource([plan.source(), HypothesisSchedule(data)])
    sim = Simulation(cfg, lambda i: EchoMax(), seed=seed, positions=pl.positions, schedule=source)
    result = sim.run(until=120.0)
    n = len(pl.positions)
    done = commits_from_trace(result.trace, kind="done", field="leader")
    require(
        check_agreement(done, range(n)),
        check_validity(done, {n - 1: n - 1}),  # the leader is the largest id
        check_integrity(done),
        check_termination(done, range(n), by=120.0, verb="knew the leader"),
        check_messages(sim.counters),
    )
    assert result.stop_reason == "quiescent"


def test_moving_gossip_reaches_everyone():
    cfg = SwarmConfig(robots=50, arena=(4.0, 4.0), dormant=(0.0, 0.5), radio=RadioConfig(loss=0.2))
    sim = Simulation(cfg, lambda i: GossipMax(), seed=4)
    r = sim.run(until=60.0, stop_when=lambda s: all(p.best == 49 for p in s.protocols))
    assert r.stop_reason == "stop_when"
