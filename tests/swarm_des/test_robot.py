"""Robot process: dormancy, ticks, timers, pause/resume, neighbour changes, errors."""

import numpy as np
import pytest

from protocols.base import Protocol
from swarm_des.config import SwarmConfig
from swarm_des.errors import ProtocolError
from swarm_des.simulation import Simulation


class Log(Protocol):
    def __init__(self):
        self.events = []

    def on_init(self, ctx):
        self.events.append(("init", ctx.now))

    def on_start(self, ctx):
        self.events.append(("start", ctx.now))

    def on_tick(self, ctx):
        self.events.append(("tick", ctx.now))

    def on_timer(self, ctx, name, data):
        self.events.append((name, ctx.now, data))


def make(n=3, factory=Log, positions=None, **cfg):
    cfg.setdefault("dormant", (0.0, 0.0))
    config = SwarmConfig(robots=n, arena=(3.0, 3.0), **cfg)
    return Simulation(config, lambda i: factory(), seed=1, positions=positions)


def test_wake_times_within_dormant_range_and_ticks_after():
    sim = make(n=20, dormant=(2.0, 6.0))
    sim.run(until=7.0)
    starts = []
    for p in sim.protocols:
        kinds = [e[0] for e in p.events]
        assert kinds[0] == "init" and kinds[1] == "start"
        start = p.events[1][1]
        starts.append(start)
        assert 2.0 <= start <= 6.0
        ticks = [e[1] for e in p.events if e[0] == "tick"]
        assert ticks and ticks[0] >= start
    assert len(set(starts)) == 20


def test_ticks_have_period_with_jitter_and_own_phase():
    sim = make(n=5, control_period=0.1, control_jitter=0.02)
    sim.run(until=20.0)
    phases = set()
    for p in sim.protocols:
        ticks = np.array([e[1] for e in p.events if e[0] == "tick"])
        gaps = np.diff(ticks)
        assert gaps.min() >= 0.08 - 1e-12 and gaps.max() <= 0.12 + 1e-12
        assert abs(gaps.mean() - 0.1) < 0.002
        assert gaps.std() > 0.005
        phases.add(round(ticks[0], 9))
    assert len(phases) == 5


class Timers(Protocol):
    def __init__(self):
        self.fired = []

    def on_start(self, ctx):
        ctx.set_timer("a", 1.0, data="first")
        ctx.set_timer("b", 2.0)
        ctx.set_timer("c", 3.0)
        ctx.set_timer("a", 1.5, data="second")  # replaces the first "a"

    def on_tick(self, ctx):
        if ctx.now > 1.9 and ctx.has_timer("c"):
            assert ctx.cancel_timer("c")
            assert not ctx.cancel_timer("c")

    def on_timer(self, ctx, name, data):
        self.fired.append((name, round(ctx.now, 9), data))


def test_timer_cancellation_and_replacement():
    sim = make(n=1, factory=Timers)
    sim.run(until=5.0)
    assert sim.protocols[0].fired == [("a", 1.5, "second"), ("b", 2.0, None)]


class Pauser(Protocol):
    def __init__(self):
        self.ticks = []

    def on_start(self, ctx):
        ctx.set_timer("resume", 2.0)

    def on_tick(self, ctx):
        self.ticks.append(ctx.now)
        if len(self.ticks) == 3:
            ctx.pause_ticks()

    def on_timer(self, ctx, name, data):
        ctx.resume_ticks()


def test_pause_and_resume_ticks():
    sim = make(n=1, factory=Pauser)
    sim.run(until=3.0)
    ticks = sim.protocols[0].ticks
    assert len(ticks) > 3
    assert ticks[2] < 0.2 and ticks[3] >= 2.0


def test_all_paused_makes_run_quiescent():
    class Stopper(Protocol):
        def on_tick(self, ctx):
            ctx.pause_ticks()

    sim = make(n=4, factory=Stopper)
    result = sim.run(until=100.0)
    assert result.stop_reason == "quiescent"
    assert result.sim_time < 1.0


class Watch(Protocol):
    def __init__(self):
        self.changes = []

    def on_start(self, ctx):
        if ctx.id == 1:
            ctx.set_velocity(1.0, 0.0)

    def on_neighbours_changed(self, ctx, added, removed):
        self.changes.append((round(ctx.now, 2), added, removed))


def test_neighbour_changes_reported_before_tick():
    pos = np.array([[0.5, 1.0], [0.9, 1.0]])
    sim = make(n=2, factory=Watch, positions=pos)
    sim.run(until=1.0)
    ch = sim.protocols[0].changes
    assert ch[0][1] == (1,)  # robot 1 seen first
    assert ch[1][2] == (1,)  # then lost when it moved beyond 0.65
    assert 0.2 <= ch[1][0] <= 0.35


def test_handler_exception_names_robot_and_time():
    class Bad(Protocol):
        def on_tick(self, ctx):
            if ctx.now > 0.5:
                raise KeyError("boom")

    sim = make(n=2, factory=Bad)
    with pytest.raises(ProtocolError, match=r"robot \d at t=0\.5\d*: on_tick raised KeyError"):
        sim.run(until=2.0)


def test_sense_is_sorted_relative_and_within_range():
    pos = np.array([[1.0, 1.0], [1.5, 1.0], [1.0, 1.6], [2.0, 2.0]])
    sim = make(n=4, positions=pos)
    ctx = sim.robots[0]
    got = ctx.sense()
    assert [n.id for n in got] == [1, 2]
    assert got[0].dx == pytest.approx(0.5) and got[1].dy == pytest.approx(0.6)
    assert got[0].dist == pytest.approx(0.5)


def test_sensing_noise_perturbs_but_keeps_ids():
    pos = np.array([[1.0, 1.0], [1.5, 1.0]])
    sim = make(n=2, positions=pos, range_noise=0.01, bearing_noise=0.01)
    n = sim.robots[0].sense()[0]
    assert n.id == 1 and n.dist != 0.5 and abs(n.dist - 0.5) < 0.06


class Asker(Protocol):
    """Wanders (some robots stop for a while), and on every tick asks for every robot by
    id before sensing the neighbourhood: the two answers must be the same floats."""

    def __init__(self):
        self.mismatches = []
        self.asked = self.found = 0

    def on_tick(self, ctx):
        n = ctx.config.robots
        by_id = [ctx.sense_robot(j) for j in range(n)]  # first: no cached sense() to read
        sensed = {nb.id: nb for nb in ctx.sense()}
        for j in range(n):
            want = sensed.get(j)
            self.asked += 1
            self.found += want is not None
            if by_id[j] != want:
                self.mismatches.append((ctx.now, ctx.id, j, by_id[j], want))
        if ctx.rng.random() < 0.1:
            speed = 0.0 if ctx.rng.random() < 0.3 else ctx.config.speed
            a = ctx.rng.uniform(0.0, 2.0 * np.pi)
            ctx.set_velocity(speed * np.cos(a), speed * np.sin(a))


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_sense_robot_is_that_robot_in_sense(noise):
    # movers and robots at rest, walls folding the motion, robots out of range (None),
    # and with noise the same draws as sense() (robots with noise fall back to it)
    config = SwarmConfig(
        robots=40, arena=(4.0, 4.0), dormant=(0.0, 0.0), range_noise=noise, bearing_noise=noise
    )
    sim = Simulation(config, lambda i: Asker(), seed=7)
    sim.run(until=10.0)
    robots = sim.protocols
    assert sum(p.asked for p in robots) > 100_000
    assert 0 < sum(p.found for p in robots) < sum(p.asked for p in robots)
    assert [m for p in robots for m in p.mismatches] == []
