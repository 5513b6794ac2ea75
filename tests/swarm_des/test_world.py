"""World: exact reflected motion, velocity clipping, spatial index against brute force."""

import math
from collections import Counter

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
        _assert_queries_match_brute_force(w, t)
        # a robot asked for by id is its entry of the search, the same floats (walls fold
        # the motion of most robots by t = 20), or None when out of range or itself
        for i in range(n):
            listed = {f[0]: f[1:] for f in w.within(i, t, 0.65)}
            assert [w.relative(i, j, t, 0.65) for j in range(n)] == [
                listed.get(j) for j in range(n)
            ]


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
@given(st.integers(2, 40), st.integers(0, 10_000), st.integers(1, 8), st.just(3.0))
def test_index_matches_brute_force_while_robots_stop_start_and_are_placed(n, seed, steps, side):
    # Robots at rest live in the static grid (answers cached per cell stamp), movers in
    # the movers' grid: stopping, starting and placing robots moves them between the two.
    _stop_start_place(n, seed, steps, side, moving=0.0)


@settings(max_examples=25, deadline=None)
@given(st.integers(100, 260), st.integers(0, 10_000), st.integers(1, 6), st.floats(6.0, 40.0))
def test_sparse_swarms_queries_that_find_nobody_match_brute_force(n, seed, steps, side):
    # A sparse arena: most queries find nobody and are answered from the nine-cell counts
    # alone; past 128 movers the movers' grid (and its counts) is rebuilt with numpy.
    _stop_start_place(n, seed, steps, side, moving=0.7)


def _stop_start_place(n: int, seed: int, steps: int, side: float, moving: float) -> None:
    """Stop, start and place a third of the robots per step (after starting a share
    ``moving`` of them), checking every robot's query against brute force."""
    rng = np.random.default_rng(seed)
    w = World(rng.uniform(0, side, (n, 2)), (side, side), max_speed=1.0, cell_range=0.65)
    for i in np.flatnonzero(rng.random(n) < moving):
        w.set_velocity(int(i), 0.0, *rng.uniform(-1, 1, 2))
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
                w.teleport(int(i), t, *rng.uniform(0, side, 2))
        for probe in (t, t + 0.01, t + 0.2):  # cached answers are reused at the next query time
            _assert_queries_match_brute_force(w, probe)
        _assert_counts_match_grids(w)


def _assert_queries_match_brute_force(w: World, t: float) -> None:
    """Every robot's query at ``t``: the ids within range, sorted, and their offsets."""
    pos = w.positions(t)
    for i in range(w.n):
        found = w.within(i, t, 0.65)
        ids = [f[0] for f in found]
        d = np.hypot(*(pos - pos[i]).T)
        assert ids == [j for j in range(w.n) if j != i and d[j] <= 0.65]
        rel = np.array([f[1:3] for f in found]).reshape(-1, 2)
        assert np.allclose(rel, pos[ids] - pos[i])


def _assert_counts_match_grids(w: World) -> None:
    """The nine-cell counts are exactly those of the grids' entries (an overcount would
    pass the brute-force checks and only slow queries down)."""
    static = [k for k, cell in w._sgrid.items() for _ in cell]
    listed = list(w._gkeys) + [k for k, cell in w._extra.items() for _ in cell]
    for counts, keys in ((w._snear, static), (w._mnear, listed)):
        expect = Counter((k + off) & w._nmask for k in keys for off in w._offsets)
        assert {j: c for j, c in enumerate(counts) if c} == dict(expect)


def test_an_arena_of_more_cells_than_counts_shares_counts_and_answers_exactly():
    # 3,400 cells a side is past the 4M counts: cells 2**22 keys apart share one count,
    # which may only overcount; queries must still match brute force.
    side = 2650.0
    w = World(np.array([[5.0, 5.0]]), (side, side), max_speed=1.0, cell_range=0.65)
    assert w._nmask + 1 == 1 << 22
    rows, cols = divmod(1 << 22, w._ncols)  # the cell 2**22 keys further on
    far = (5.0 + cols * w._cell, 5.0 + rows * w._cell)
    assert w._cell_key(*far) - w._cell_key(5.0, 5.0) == 1 << 22
    rng = np.random.default_rng(3)
    pos = np.vstack(
        [[5.0, 5.0], [5.3, 5.2], far, [far[0] + 0.2, far[1]], rng.uniform(0, side, (60, 2))]
    )
    w = World(pos, (side, side), max_speed=1.0, cell_range=0.65)
    here = w._cell_key(5.0, 5.0) & w._nmask
    assert w._snear[here] >= 3  # the two robots here and at least one far one share it
    for t in (0.0, 0.5, 1.0):
        for i in rng.choice(len(pos), size=len(pos) // 2, replace=False):
            w.set_velocity(int(i), t, *rng.uniform(-1, 1, 2))
        _assert_queries_match_brute_force(w, t)
