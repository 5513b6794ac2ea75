"""World: exact reflected motion, velocity clipping, spatial index against brute force."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_des.world import World


def test_reflection_is_exact():
    w = World(np.array([[1.0, 1.0]]), (4.0, 3.0), max_speed=2.0, cell_range=0.5)
    w.set_velocity(0, 0.0, 2.0, 0.0)
    assert w.position(0, 1.0) == (3.0, 1.0)
    assert w.position(0, 2.0) == (3.0, 1.0)  # went to 4 and came back 1
    assert w.velocity(0, 2.0) == (-2.0, 0.0)
    assert w.position(0, 3.5) == (0.0, 1.0)
    assert w.position(0, 4.5) == (2.0, 1.0)


def test_velocity_is_clipped_to_max_speed():
    w = World(np.array([[1.0, 1.0]]), (4.0, 4.0), max_speed=1.0, cell_range=0.5)
    w.set_velocity(0, 0.0, 3.0, 4.0)
    vx, vy = w.velocity(0, 0.0)
    assert math.hypot(vx, vy) == pytest.approx(1.0)
    assert (vx, vy) == pytest.approx((0.6, 0.8))


@settings(max_examples=60, deadline=None)
@given(
    st.integers(2, 60),
    st.integers(0, 10_000),
    st.lists(st.floats(0.0, 20.0), min_size=1, max_size=6),
)
def test_never_leaves_arena_and_index_matches_brute_force(n, seed, times):
    rng = np.random.default_rng(seed)
    w = World(rng.uniform(0, 3, (n, 2)), (3.0, 3.0), max_speed=1.0, cell_range=0.65)
    t = 0.0
    for dt in sorted(times):
        t = dt
        for i in rng.choice(n, size=max(1, n // 3), replace=False):
            w.set_velocity(int(i), t, *rng.uniform(-1, 1, 2))
        pos = w.positions(t)
        assert (pos >= 0).all() and (pos[:, 0] <= 3).all() and (pos[:, 1] <= 3).all()
        for i in range(n):
            found = w.within(i, t, 0.65)
            ids = [f[0] for f in found]
            d = np.hypot(*(pos - pos[i]).T)
            expect = [j for j in range(n) if j != i and d[j] <= 0.65]
            assert ids == expect
            rel = np.array([f[1:3] for f in found]).reshape(-1, 2)
            assert np.allclose(rel, pos[ids] - pos[i])


def test_static_swarm_never_rebuilds_index():
    rng = np.random.default_rng(1)
    w = World(rng.uniform(0, 5, (100, 2)), (5.0, 5.0), max_speed=1.0, cell_range=0.65)
    for k in range(50):
        w.within(k % 100, k * 0.1, 0.65)
    assert w.rebuilds == 1


def test_walls_near():
    w = World(np.array([[0.2, 2.0]]), (4.0, 4.0), max_speed=1.0, cell_range=0.65)
    walls = w.walls_near(0, 0.0, 0.65)
    assert len(walls) == 1
    assert walls[0].nx == 1.0 and walls[0].dist == 0.2


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 40), st.integers(0, 10_000), st.integers(1, 8))
def test_index_matches_brute_force_while_robots_stop_start_and_are_placed(n, seed, steps):
    # Robots at rest live in the static grid (answers cached per cell stamp), movers in
    # the movers' grid: stopping, starting and placing robots moves them between the two.
    rng = np.random.default_rng(seed)
    w = World(rng.uniform(0, 3, (n, 2)), (3.0, 3.0), max_speed=1.0, cell_range=0.65)
    t = 0.0
    for _ in range(steps):
        t += float(rng.uniform(0.0, 0.5))
        for i in rng.choice(n, size=max(1, n // 3), replace=False):
            kind = rng.integers(3)
            if kind == 0:
                w.set_velocity(int(i), t, 0.0, 0.0)
            elif kind == 1:
                w.set_velocity(int(i), t, *rng.uniform(-1, 1, 2))
            elif not w.moving[int(i)]:
                w.teleport(int(i), t, *rng.uniform(0, 3, 2))
        for probe in (t, t + 0.01):  # cached answers are reused at the next query time
            pos = w.positions(probe)
            for i in range(n):
                found = w.within(i, probe, 0.65)
                d = np.hypot(*(pos - pos[i]).T)
                assert [f[0] for f in found] == [j for j in range(n) if j != i and d[j] <= 0.65]
                rel = np.array([f[1:3] for f in found]).reshape(-1, 2)
                assert np.allclose(rel, pos[[f[0] for f in found]] - pos[i])
