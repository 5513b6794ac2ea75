"""Radio: latency and loss statistics, range, duplication, partitions, crashes, counters."""

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.base import Protocol
from swarm_des.config import Crash, FaultConfig, Partition, RadioConfig, SwarmConfig
from swarm_des.latency import parse_latency
from swarm_des.simulation import Simulation
from swarm_des.testing import check_counters, radio_configs


@dataclass(frozen=True, slots=True)
class Ping:
    k: int


class Chatter(Protocol):
    """Broadcasts a numbered ping every tick and remembers what arrived when."""

    def __init__(self) -> None:
        self.k = 0
        self.got: list[tuple[float, int, int]] = []

        self.sent_at: list[float] = []

    def on_tick(self, ctx):
        self.k += 1
        self.sent_at.append(ctx.now)
        ctx.broadcast(Ping(self.k))

    def on_message(self, ctx, sender, msg):
        self.got.append((ctx.now, sender, msg.k))


def line_positions(n, spacing):
    return np.array([[0.5 + i * spacing, 0.5] for i in range(n)])


def run_chatter(n=5, spacing=0.5, until=20.0, seed=0, **radio):
    cfg = SwarmConfig(
        robots=n, arena=(n * spacing + 1, 1.0), dormant=(0.0, 0.0), radio=RadioConfig(**radio)
    )
    sim = Simulation(
        cfg, lambda i: Chatter(), seed=seed, positions=line_positions(n, spacing), message_log=True
    )
    return sim, sim.run(until=until)


@pytest.mark.parametrize("latency", ["exp:0.05", "uniform:0.005,0.02", "lognormal:-4,0.5"])
def test_observed_latency_mean_matches_model(latency):
    sim, _ = run_chatter(latency=latency)
    lat = np.array([r.time - r.sent_at for r in sim.radio.log if r.outcome == "delivered"])
    model = parse_latency(latency)
    assert len(lat) > 3000
    # 5 standard errors: fails for a wrong model, passes for a right one.
    assert abs(lat.mean() - model.mean) < 5 * lat.std() / np.sqrt(len(lat))
    assert lat.min() >= model.minimum


def test_observed_loss_rate_matches_config():
    sim, _ = run_chatter(loss=0.2, latency="const:0.01")
    c = sim.counters
    rate = c.lost_by_reason["loss"] / c.copies
    se = np.sqrt(0.2 * 0.8 / c.copies)
    assert abs(rate - 0.2) < 5 * se
    check_counters(c)


def test_no_delivery_beyond_range_or_before_min_latency():
    sim, _ = run_chatter(n=6, spacing=0.4, latency="uniform:0.01,0.03")
    pos = sim.world.positions(0.0)
    for r in sim.radio.log:
        assert np.hypot(*(pos[r.sender] - pos[r.receiver])) <= sim.config.comm_range
        assert r.time >= r.sent_at + 0.01
    # robots 0 and 2 are 0.8 apart: never hear each other
    assert not any(s == 2 for _, s, _ in sim.protocols[0].got)


def test_duplicates_are_delivered_when_configured():
    sim, _ = run_chatter(duplication=0.3, latency="exp:0.01")
    c = sim.counters
    assert c.duplicated > 0
    assert abs(c.duplicated / c.copies - 0.3) < 0.03
    got = sim.protocols[1].got
    keys = [(s, k) for _, s, k in got]
    assert len(keys) > len(set(keys))  # some (sender, k) arrived twice
    check_counters(c)


def test_no_duplicates_without_duplication():
    sim, _ = run_chatter(latency="exp:0.01")
    keys = [(s, k) for _, s, k in sim.protocols[1].got]
    assert len(keys) == len(set(keys))


def test_partition_takes_effect_exactly_in_its_window():
    cfg = SwarmConfig(
        robots=3,
        arena=(2.0, 1.0),
        dormant=(0.0, 0.0),
        radio=RadioConfig(latency="const:0.001"),
        faults=FaultConfig(partitions=(Partition(robots=(0,), start=2.0, end=4.0),)),
    )
    sim = Simulation(cfg, lambda i: Chatter(), positions=line_positions(3, 0.3), message_log=True)
    sim.run(until=6.0)
    cut = [r for r in sim.radio.log if r.outcome == "partition"]
    assert cut and all(2.0 <= r.sent_at < 4.0 for r in cut)
    assert all(0 in (r.sender, r.receiver) for r in cut)
    from0 = [t for t, s, _ in sim.protocols[1].got if s == 0]
    assert any(t < 2.0 for t in from0) and any(t > 4.0 for t in from0)
    assert not any(2.001 <= t < 4.0 for t in from0)
    # robots 1 and 2 (same side) keep talking during the window
    assert any(2.0 < t < 4.0 and s == 2 for t, s, _ in sim.protocols[1].got)


def test_crash_stops_robot_exactly_at_its_time():
    cfg = SwarmConfig(
        robots=2,
        arena=(2.0, 1.0),
        dormant=(0.0, 0.0),
        radio=RadioConfig(latency="const:0.001"),
        faults=FaultConfig(crashes=(Crash(robot=0, time=3.0),)),
    )
    sim = Simulation(cfg, lambda i: Chatter(), positions=line_positions(2, 0.3), message_log=True)
    sim.run(until=6.0)
    sent_by_0 = [r.sent_at for r in sim.radio.log if r.sender == 0]
    assert max(sent_by_0) < 3.0
    got_by_0 = [t for t, _, _ in sim.protocols[0].got]
    assert max(got_by_0) <= 3.0
    assert any(r.outcome == "crashed" for r in sim.radio.log if r.receiver == 0)
    assert sim.robots[0].crashed and not sim.robots[1].crashed
    assert [e.time for e in sim.trace if e.kind == "crash"] == [3.0]


class Unicaster(Protocol):
    def on_tick(self, ctx):
        ctx.send((ctx.id + 1) % ctx.config.robots, Ping(0))


def test_unicast_out_of_range_is_counted_lost():
    cfg = SwarmConfig(robots=3, arena=(3.0, 1.0), dormant=(0.0, 0.0))
    sim = Simulation(cfg, lambda i: Unicaster(), positions=line_positions(3, 0.5))
    sim.run(until=1.0)
    assert sim.counters.lost_by_reason["range"] > 0  # 2 -> 0 is 1.0 apart
    check_counters(sim.counters)


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(2, 25),
    seed=st.integers(0, 2**20),
    radio=radio_configs(losses=(0.0, 0.1, 0.3), duplications=(0.0, 0.2)),
)
def test_counters_add_up_and_every_delivery_was_sent(n, seed, radio):
    cfg = SwarmConfig(
        robots=n,
        arena=(2.0, 2.0),
        dormant=(0.0, 0.5),
        radio=radio,
        faults=FaultConfig(crashes=(Crash(robot=0, time=0.7),)),
    )
    sim = Simulation(cfg, lambda i: Chatter(), seed=seed, message_log=True)
    sim.run(until=1.5)
    c = sim.counters
    check_counters(c)
    log = sim.radio.log
    assert len(log) + c.in_flight == c.copies + c.duplicated  # a record per finished copy
    delivered = [r for r in log if r.outcome == "delivered"]
    assert len(delivered) == c.delivered
    received = sum(len(p.got) for p in sim.protocols)
    assert received == c.delivered
    for r in delivered:
        assert r.time >= r.sent_at
    for p in sim.protocols:  # every message a handler got was sent, and sent before
        for t, sender, k in p.got:
            assert sim.protocols[sender].sent_at[k - 1] <= t
