"""The motion rules of protocols.rules (the reference's orbit, spring, SMA and wall rules)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocols import rules
from protocols.rules import loop_geometry as G

D = 0.52
S = 0.05


@given(st.floats(-50, 50))
def test_wrap_range_and_direction(a):
    w = G.wrap(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(st.floats(0.0, 2 * math.pi), st.floats(D - S + 1e-6, D + S - 1e-6))
def test_orbit_step_lands_on_the_circle_counter_clockwise(bearing, d):
    centre = np.array([d * math.cos(bearing), d * math.sin(bearing)])  # centre rel. to me
    h = rules.orbit_heading(centre, D, S)
    step = S * np.array([math.cos(h), math.sin(h)])
    assert np.hypot(*(step - centre)) == pytest.approx(D, abs=1e-9)
    assert G.cross(-centre[0], -centre[1], step[0], step[1]) > 0  # CCW about the centre


def test_orbit_closes_in_backs_off_and_goes_clockwise_on_request():
    assert rules.orbit_heading((1.0, 0.0), D, S) == pytest.approx(0.0)
    assert abs(rules.orbit_heading((0.2, 0.0), D, S)) == pytest.approx(math.pi)
    h = rules.orbit_heading((D, 0.0), D, S, direction=-1)
    assert math.sin(h) > 0  # clockwise around a centre to the east: move north


def test_spring_sum_is_zero_at_rest_length_and_pulls_or_pushes():
    assert np.allclose(rules.spring_sum([(D, 0.0), (0.0, -D)], D), 0.0)
    assert rules.spring_sum([(1.0, 0.0)], D)[0] > 0  # far: pulled toward
    assert rules.spring_sum([(0.2, 0.0)], D)[0] < 0  # near: pushed away
    assert rules.spring_sum([], D) == (0.0, 0.0)
    assert rules.spring_sum([(0.0, 0.0)], D) == (0.0, 0.0)  # a neighbour on top adds nothing
    assert rules.dead_zone(rules.spring_sum([(0.6, 0.0)], D), 0.08)  # 0.04 < 0.08
    assert not rules.dead_zone(rules.spring_sum([(0.75, 0.0)], D), 0.08)


def regular_polygon(n: int, side: float = D) -> np.ndarray:
    r = side / (2 * math.sin(math.pi / n))
    a = 2 * math.pi * np.arange(n) / n
    return np.column_stack((r * np.cos(a), r * np.sin(a)))  # counter-clockwise


@pytest.mark.parametrize("n", [3, 5, 30])
def test_interior_angles_of_a_ccw_polygon(n):
    p = regular_polygon(n)
    total = 0.0
    for i in range(n):
        left, right = p[i - 1] - p[i], p[(i + 1) % n] - p[i]
        theta = G.interior_angle(*left, *right)
        assert theta == pytest.approx(math.pi - 2 * math.pi / n)
        fb = G.sma_feedback(*left, *right, math.pi - 2 * math.pi / n, D)
        assert (fb.fx, fb.fy) == pytest.approx((0.0, 0.0), abs=1e-9)
        bent = G.sma_feedback(*left, *right, math.pi, D)  # wants a straighter angle
        assert float(np.dot((bent.fx, bent.fy), -p[i])) > 0  # pushed towards the centre
        total += theta
    assert total == pytest.approx((n - 2) * math.pi)


def test_interior_angle_reflex_when_clockwise():
    assert G.interior_angle(1.0, 0.0, 0.0, 1.0) == pytest.approx(1.5 * math.pi)


def test_des_solver_apex_is_outside_a_ccw_chord_with_equal_legs():
    left, right = np.array([0.0, 0.0]), np.array([0.4, 0.0])
    apex = rules.des_solver(left, right, D)
    assert np.hypot(*(apex - left)) == pytest.approx(D)
    assert np.hypot(*(apex - right)) == pytest.approx(D)
    assert apex[1] < 0  # rot90ccw(left - right) = (0, -0.4): below the chord
    assert np.allclose(rules.des_solver(left, [2.0, 0.0], D), [1.0, 0.0])  # too far: midpoint


def test_wall_deviation_turns_near_perpendicular_headings_only():
    n = np.array([1.0, 0.0])  # left wall, inward normal +x
    v = rules.reflect(np.array([-1.0, 0.05]), n)
    assert v[0] > 0
    out = rules.deviate_from_normal(v, n)
    ang = math.atan2(out[1], out[0])
    assert ang == pytest.approx(math.atan2(0.05, 1.0) + math.pi / 9)
    assert np.hypot(*out) == pytest.approx(np.hypot(*v))
    oblique = np.array([0.5, 0.8])
    assert np.allclose(rules.deviate_from_normal(oblique, n), oblique)


def test_seek_velocity_is_capped():
    assert np.allclose(rules.seek_velocity([3.0, 4.0], 1.0), [0.6, 0.8])
    assert np.allclose(rules.seek_velocity([0.03, 0.04], 1.0, gain=10.0), [0.3, 0.4])
    assert np.allclose(rules.seek_velocity([0.0, 0.0], 1.0), 0.0)


_COORD = st.floats(-0.65, 0.65, allow_subnormal=False)


@given(st.lists(st.tuples(_COORD, _COORD), min_size=0, max_size=8))
def test_spring_sum_agrees_with_the_vector_formula(rel):
    fast = rules.spring_sum(rel, D)
    r = np.array(rel, dtype=float).reshape(-1, 2)
    d = np.hypot(r[:, 0], r[:, 1])
    ok = d > 0.0
    slow = (0.5 * (d[ok] - D) / d[ok])[:, None] * r[ok]
    assert np.allclose(fast, slow.sum(axis=0), atol=1e-12)
