"""Simulation: reproducibility, stop reasons, snapshots, input errors, graphs."""

import numpy as np
import pytest

from protocols.gossip.protocol import EchoMax, GossipMax
from swarm_des.config import RadioConfig, SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.simulation import Simulation


def gossip_run(seed, moving=False, **radio):
    cfg = SwarmConfig(
        robots=40,
        arena=(3.0, 3.0),
        dormant=(0.0, 1.0),
        snapshot_interval=0.5,
        radio=RadioConfig(latency="exp:0.02", loss=0.1, **radio),
    )
    factory = (lambda i: GossipMax()) if moving else (lambda i: EchoMax())
    return Simulation(cfg, factory, seed=seed).run(until=8.0)


def test_same_seed_same_trace_digest():
    assert gossip_run(5).digest() == gossip_run(5).digest()
    assert gossip_run(5, moving=True).digest() == gossip_run(5, moving=True).digest()


def test_different_seeds_differ():
    assert gossip_run(5).digest() != gossip_run(6).digest()
    assert gossip_run(5, moving=True).digest() != gossip_run(6, moving=True).digest()


def test_result_record_carries_config_seed_version():
    r = gossip_run(2)
    assert r.seed == 2 and r.config.robots == 40 and r.version
    assert r.events > 0 and r.wall_s > 0
    assert r.metrics["messages_sent"] > 0
    assert r.snapshots and len(r.snapshots[0].positions) == 40


def test_stop_reasons():
    cfg = SwarmConfig(robots=5, arena=(1.0, 1.0), dormant=(0.0, 0.0))
    r = Simulation(cfg, lambda i: GossipMax(), seed=1).run(until=2.0)
    assert r.stop_reason == "until" and r.sim_time == 2.0
    sim = Simulation(cfg, lambda i: GossipMax(), seed=1)
    r = sim.run(until=50.0, stop_when=lambda s: s.now >= 1.0)
    assert r.stop_reason == "stop_when" and 1.0 <= r.sim_time < 1.1
    r = Simulation(cfg, lambda i: EchoMax(), seed=1).run(until=50.0)
    assert r.stop_reason == "quiescent"


def test_bad_inputs_are_named():
    cfg = SwarmConfig(robots=2, arena=(1.0, 1.0))
    with pytest.raises(ConfigError, match=r"Simulation.positions: must have shape \(2, 2\)"):
        Simulation(cfg, lambda i: GossipMax(), positions=np.zeros((3, 2)))
    with pytest.raises(ConfigError, match=r"Simulation.positions: robot 1 at \(2.0, 0.5\)"):
        Simulation(cfg, lambda i: GossipMax(), positions=[[0.5, 0.5], [2.0, 0.5]])
    with pytest.raises(ConfigError, match=r"Simulation.seed: must be an integer >= 0; got -1"):
        Simulation(cfg, lambda i: GossipMax(), seed=-1)
    sim = Simulation(cfg, lambda i: GossipMax())
    with pytest.raises(ConfigError, match=r"Simulation.run.until: must be >= now"):
        sim.run(until=-1.0)


def test_range_graph_updates_incrementally_and_matches_positions():
    cfg = SwarmConfig(robots=60, arena=(4.0, 4.0), dormant=(0.0, 0.0))
    sim = Simulation(cfg, lambda i: GossipMax(), seed=3)
    for t in (0.5, 1.0, 3.0):
        sim.run(until=t)
        g = sim.graph.range_graph(t)
        pos = sim.world.positions(t)
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        expect = {(i, j) for i in range(60) for j in range(i + 1, 60) if d[i, j] <= 0.65}
        assert {tuple(sorted(e)) for e in g.edges} == expect
        assert g.nodes[0]["pos"] == tuple(pos[0])


def test_static_range_graph_recomputes_nothing():
    cfg = SwarmConfig(robots=30, arena=(3.0, 3.0), dormant=(0.0, 0.0))
    sim = Simulation(cfg, lambda i: EchoMax(), seed=3)
    sim.graph.range_graph(0.0)
    before = sim.graph.recomputed
    sim.run(until=3.0)
    sim.graph.range_graph(sim.now)
    assert sim.graph.recomputed == before


def test_link_graph_declarations():
    cfg = SwarmConfig(robots=3, arena=(1.0, 1.0), dormant=(0.0, 0.0))
    sim = Simulation(cfg, lambda i: GossipMax(), seed=3)
    a, b = sim.robots[0], sim.robots[1]
    a.link(1)
    b.link(0)
    a.unlink(1)
    assert list(sim.graph.link_graph(0.0).edges) == [(0, 1)]
    b.unlink(0)
    assert list(sim.graph.link_graph(0.0).edges) == []


def test_streaming_writer_matches_in_memory_trace(tmp_path):
    from swarm_des.trace import JsonlWriter, event_to_json

    cfg = SwarmConfig(robots=20, arena=(2.0, 2.0), dormant=(0.0, 1.0), snapshot_interval=0.5)
    kept = Simulation(cfg, lambda i: EchoMax(), seed=9).run(until=10.0)
    path = tmp_path / "trace.jsonl"
    with JsonlWriter(path) as writer:
        streamed = Simulation(
            cfg, lambda i: EchoMax(), seed=9, keep_trace=False, writer=writer
        ).run(until=10.0)
    assert streamed.trace == () and streamed.snapshots == ()
    lines = path.read_text().splitlines()
    expect = sorted(event_to_json(x) for x in (*kept.trace, *kept.snapshots))
    assert sorted(lines) == expect


def test_observers_see_events_snapshots_and_end():
    from swarm_des.trace import Observer

    class Count(Observer):
        def __init__(self):
            self.events = self.snaps = 0
            self.result = None

        def on_event(self, sim, event):
            self.events += 1

        def on_snapshot(self, sim, snapshot):
            self.snaps += 1

        def on_end(self, sim, result):
            self.result = result

    obs = Count()
    cfg = SwarmConfig(robots=10, arena=(2.0, 2.0), dormant=(0.0, 0.5), snapshot_interval=0.25)
    r = Simulation(cfg, lambda i: EchoMax(), seed=2, observers=[obs]).run(until=5.0)
    assert obs.events == len(r.trace) and obs.snaps == len(r.snapshots) > 0
    assert obs.result is r


def test_snapshots_stop_when_the_run_is_quiescent():
    cfg = SwarmConfig(robots=10, arena=(2.0, 2.0), dormant=(0.0, 0.5), snapshot_interval=0.1)
    r = Simulation(cfg, lambda i: EchoMax(), seed=2).run(until=1000.0)
    assert r.stop_reason == "quiescent"
    assert r.snapshots[-1].time <= r.sim_time + 0.1


def test_snapshots_and_predicate_checks_do_not_keep_each_other_alive():
    cfg = SwarmConfig(robots=10, arena=(2.0, 2.0), dormant=(0.0, 0.5), snapshot_interval=0.1)
    sim = Simulation(cfg, lambda i: EchoMax(), seed=2)
    r = sim.run(until=1000.0, stop_when=lambda s: False, check_interval=0.05)
    assert r.stop_reason == "quiescent" and r.sim_time < 10.0
