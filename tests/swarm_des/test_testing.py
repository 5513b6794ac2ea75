"""The helpers swarm_des.testing offers users for their own property tests."""

from hypothesis import given, settings

from protocols.gossip.protocol import GossipMax
from swarm_des.config import SwarmConfig
from swarm_des.simulation import Simulation
from swarm_des.testing import FakeContext, check_counters, swarm_configs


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
