"""Free robots explore the whole arena, and a crash nobody sensed still ends the stage.

The cause of issue 15's "aggregation that never ends" (N = 100, seed 7): the last free robot
flew an exact billiard orbit (heading slope 2, specular walls) that passed 0.9 units from the
one group left, for ever.  These tests pin the cause and the two fixes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols import rules
from protocols.aggregation.messages import MEMBER, Beacon, GroupInfo, make_gid, slot_bit
from protocols.aggregation.protocol import AggregationParams, AggregationProtocol
from protocols.aggregation.run import arena_side, run_aggregation
from swarm_des.config import Crash, FaultConfig, SwarmConfig
from swarm_des.simulation import Simulation
from tests.protocols.aggregation.fake import FakeCtx

SIDE = arena_side(100)
CELL = 2.0  # coverage is counted on a grid of cells this wide


class _Aimed(AggregationProtocol):
    """A lone robot that starts on a chosen heading (the rest is the real protocol)."""

    heading = 0.0

    def on_init(self, ctx):
        super().on_init(ctx)
        ctx.set_velocity(*rules.heading_vector(self.heading, ctx.config.speed))


def coverage(heading: float, wall_turn: float, seed: int = 1, until: float = 400.0) -> float:
    """Fraction of the arena's cells a lone free robot passes through within ``until``."""
    cls = type("Aimed", (_Aimed,), {"heading": heading})
    cfg = SwarmConfig(robots=1, arena=(SIDE, SIDE), dormant=(0.0, 0.0))
    params = AggregationParams(wall_turn=wall_turn)
    sim = Simulation(cfg, lambda i: cls(params, seed=True), seed=seed, keep_trace=False)
    cells = int(math.ceil(SIDE / CELL))
    seen = np.zeros((cells, cells), dtype=bool)
    t = 0.0
    while t < until:
        t += 0.2
        sim.run(until=t)
        x, y = sim.world.position(0, sim.now)
        seen[min(int(x // CELL), cells - 1), min(int(y // CELL), cells - 1)] = True
    return float(seen.mean())


@pytest.mark.parametrize("slope", [1.0, 2.0, 0.5])
def test_an_exact_bounce_keeps_a_rational_heading_on_a_few_lines_and_the_turn_fixes_it(slope):
    h = math.atan(slope)
    # The cause: an exact bounce never leaves a closed orbit (the old rule, wall_turn = 0).
    assert coverage(h, wall_turn=0.0) < 0.5
    # The fix: a random turn at each bounce covers the arena like a random straight path
    # (1 - exp(-400 s * 1 unit/s * 2 units / 408 units^2) = 0.86 of the cells).
    assert coverage(h, wall_turn=AggregationParams().wall_turn) > 0.75


@settings(max_examples=8, deadline=None)
@given(st.floats(-math.pi, math.pi), st.integers(0, 2**16))
def test_any_heading_covers_the_arena(heading, seed):
    # 800 s, not 400: a robot that starts square to a wall turns off its line only by the
    # small turns, and at 400 s one such start (heading 0, seed 65536) covered 0.69. A random
    # straight path covers 1 - exp(-800 * 2 / 408) = 0.98 by then; 0.8 leaves room for chance.
    wall_turn = AggregationParams().wall_turn
    assert coverage(heading, wall_turn=wall_turn, seed=seed, until=800.0) > 0.8


@given(
    st.floats(-1.5, 1.5),
    st.floats(-math.pi, math.pi),
    st.floats(-1.0, 1.0),
)
def test_turn_from_wall_keeps_the_speed_and_leaves_the_wall(ang, wall, turn):
    n = (math.cos(wall), math.sin(wall))
    v = rules.heading_vector(wall + ang, 1.3)  # leaving the wall: within 90 deg of the normal
    out = rules.turn_from_wall(v, n, turn)
    assert math.hypot(*out) == pytest.approx(1.3)
    cos_to_normal = (out[0] * n[0] + out[1] * n[1]) / 1.3
    assert cos_to_normal >= math.cos(4.0 * math.pi / 9.0) - 1e-9
    assert rules.turn_from_wall((0.0, 0.0), n, turn) == (0.0, 0.0)


def _member_of(size: int, n: int = 10, now: float = 1.0):
    """Robot 0 in a group of robots ``0..size-1`` (one slot each), next to robot 1."""
    joined = 0
    for i in range(size):
        joined |= slot_bit(i, 0, n)
    g = GroupInfo(make_gid(0, 1), 0.0, joined, 0, 0, False)
    proto = AggregationProtocol(AggregationParams())
    ctx = FakeCtx(0, robots=n, now=now)
    proto._adopt(g)
    proto.state, proto.k = MEMBER, 0
    ctx.place(1, 0.52, 0.0)
    proto.table[1] = (now, Beacon(MEMBER, False, 0, g))
    return proto, ctx, g


def _tick(proto, ctx, g, now):
    """Robot 1's beacon (carrying ``g``) arrives, then robot 0's control step."""
    ctx.now = now
    proto.on_message(ctx, 1, Beacon(MEMBER, False, 0, g))
    proto.on_tick(ctx)


def test_a_quiet_dominant_group_ends_the_stage_without_the_robot_it_never_met():
    m, c, g = _member_of(9)  # 9 of 10: dominant, one robot never seen
    quiet = m.quiet_after(c, 9)
    assert quiet == pytest.approx(8.0 * 64.0 / (1.3 + 0.52 * 3.0))
    _tick(m, c, g, 1.0)
    _tick(m, c, g, 1.0 + quiet - 0.5)
    assert not m.quiet and m.full_since is None  # still waiting for robot 9
    _tick(m, c, g, 1.0 + quiet + 0.1)
    assert m.quiet and m.full_since is not None and m.detected_at is None
    _tick(m, c, g, 1.0 + quiet + m.p.grace + 0.2)
    assert m.detected_at is not None
    assert ("aggregation_detected", {"gid": g.gid, "size": 9, "quiet": True}) in c.records


def test_a_change_restarts_the_quiet_clock_and_a_minority_group_is_never_quiet():
    m, c, g = _member_of(9)
    quiet = m.quiet_after(c, 9)
    _tick(m, c, g, 1.0)
    g8 = GroupInfo(g.gid, 0.0, g.joined, slot_bit(8, 0, 10), 0, False)  # robot 8 left
    _tick(m, c, g8, 1.0 + quiet - 1.0)
    assert m.size_estimate == 8 and m.quiet_since == 1.0 + quiet - 1.0
    _tick(m, c, g8, 1.0 + quiet + 0.5)
    assert not m.quiet  # quiet only since the leave
    small, cs, gs = _member_of(5)  # 5 of 10 is not more than half: it expires instead
    small.p = AggregationParams(group_life=1e9)
    _tick(small, cs, gs, 1.0)
    _tick(small, cs, gs, 1.0 + 10 * quiet)
    assert not small.quiet and small.detected_at is None


@pytest.mark.slow
def test_a_crash_nobody_senses_still_ends_the_stage():
    # Robot 0 crashes at 1 s, before it meets anybody: no member ever senses it, so
    # silence never tombstones it.  The dominant group, unchanged for quiet_after,
    # presumes it crashed and every live robot ends the stage on its own.
    n = 30
    side = arena_side(n)
    cfg = SwarmConfig(
        robots=n, arena=(side, side), faults=FaultConfig(crashes=(Crash(robot=0, time=1.0),))
    )
    run = run_aggregation(cfg, AggregationParams(), seed=1, until=600.0, hold=400.0)
    s = run.summary
    assert s["aggregated"] and s["belief_conflicts"] == 0
    alive = [p for r, p in zip(run.sim.robots, run.sim.protocols, strict=True) if not r.crashed]
    assert all(p.detected_at is not None and p.size_estimate == n - 1 for p in alive)
    assert all(p.quiet and not p.mute for p in alive)  # quiet, not sensed
    p = AggregationParams()
    quiet_after = p.quiet_factor * side * side / (2 * cfg.sensing_range + p.spacing * math.sqrt(29))
    assert s["all_detected_time"] < s["aggregation_time"] + quiet_after + 10.0
    assert s["detected_time"] >= s["aggregation_time"]  # never before the last live robot joined


@pytest.mark.slow
def test_the_run_of_issue_15_aggregates():
    # `swarm-des run aggregate --robots 100 --seed 7 --until 2000` formed 39 groups and
    # never aggregated: its last free robot flew a slope-2 billiard orbit past the group.
    n = 100
    side = arena_side(n)
    cfg = SwarmConfig(robots=n, arena=(side, side))
    run = run_aggregation(cfg, AggregationParams(), seed=7, until=2000.0, keep_trace=False)
    s = run.summary
    assert s["aggregated"] and s["shape_ok"] and s["belief_conflicts"] == 0
    assert s["all_detected_time"] is not None and s["detected_time"] >= s["aggregation_time"]
