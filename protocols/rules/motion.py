"""Motion rules of aggregation and line and loop formation, after the reference's programs.

Pure geometry: vectors are numpy arrays or pairs of floats, headings are radians. No robot
state lives here. The scalar loop geometry of reshaping is in :mod:`protocols.rules.loop_geometry`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from protocols.rules.loop_geometry import cross, wrap


def unit(v: np.ndarray) -> np.ndarray:
    """Return ``v / |v|``, or a zero vector when ``|v|`` is zero."""
    v = np.asarray(v, dtype=float)
    n = float(np.hypot(v[0], v[1]))
    if n == 0.0:
        return np.zeros(2)
    return v / n


def rot90ccw(v: np.ndarray) -> np.ndarray:
    """Rotate a 2-vector by +90 degrees: ``(x, y) -> (-y, x)``."""
    return np.array([-float(v[1]), float(v[0])])


def heading_vector(heading: float, speed: float = 1.0) -> tuple[float, float]:
    """Velocity ``speed * (cos h, sin h)`` as a pair of floats."""
    return (speed * math.cos(heading), speed * math.sin(heading))


def orbit_heading(rel_centre: np.ndarray, radius: float, step: float, direction: int = 1) -> float:
    """Heading of one counter-clockwise (or clockwise) orbit step around a centre.

    The reference's "rotate around host" step: outside the band ``radius +- step`` head
    straight in or out, inside it the law of cosines gives the heading onto the circle.

    Parameters
    ----------
    rel_centre : array_like
        Position of the centre relative to the robot (``c - p``).
    radius : float
        Orbit radius ``D``.
    step : float
        Length of the step the robot takes before its next decision (``s``).
    direction : {1, -1}
        ``1`` for counter-clockwise (the reference), ``-1`` for clockwise.

    Returns
    -------
    float
        The heading: toward the centre when farther than ``radius + step``, away from it when
        nearer than ``radius - step``, otherwise the heading that lands exactly on the circle.
    """
    cx, cy = float(rel_centre[0]), float(rel_centre[1])
    d = math.hypot(cx, cy)
    to_centre = math.atan2(cy, cx)
    if d > radius + step:
        return to_centre
    theta = wrap(to_centre + math.pi)  # direction centre -> robot
    if d + step < radius or d == 0.0:
        return theta
    # Law of cosines; clamped: at the band edges |x| = 1 up to rounding, where the reference's
    # unclamped acos can raise a domain error.
    x = (d * d + step * step - radius * radius) / (2.0 * d * step)
    alpha = math.acos(min(1.0, max(-1.0, x)))
    return wrap(theta + direction * (math.pi - alpha))


def spring_sum(
    rel: Iterable[tuple[float, float]], spacing: float, gain: float = 0.5
) -> tuple[float, float]:
    """Multi-neighbour spring sum ``sum_j gain * (d_j - D) * unit(p_j - p)`` (demo_1's rule).

    Plain floats, no numpy: the protocols call it every control step with two to six
    neighbours, where numpy's per-call overhead would dominate. Neighbours at distance 0
    add nothing.

    Parameters
    ----------
    rel : iterable of (dx, dy)
        Relative positions of the neighbours.
    spacing : float
        Rest length ``D``.
    gain : float
        Spring gain (``mov_vec_ratio``, 0.5 in the reference).

    Returns
    -------
    (float, float)
        The spring vector.
    """
    mx = my = 0.0
    for dx, dy in rel:
        d = math.hypot(dx, dy)
        if d > 0.0:
            c = gain * (d - spacing) / d
            mx += c * dx
            my += c * dy
    return mx, my


def dead_zone(vec: np.ndarray, threshold: float) -> bool:
    """True when ``|vec| < threshold``: the reference's bang-bang rules stand still."""
    return math.hypot(vec[0], vec[1]) < threshold


def des_solver(p_left: np.ndarray, p_right: np.ndarray, leg: float) -> np.ndarray:
    """Apex of the isosceles triangle with legs ``leg`` on the outer side of ``left -> right``.

    As in the reference's loop_formation.py: for a CCW loop the outer side of the chord from
    ``left`` to ``right`` is ``rot90ccw(p_left - p_right)``.  When the chord is ``>= 2 leg`` (or
    degenerate) the midpoint is returned.

    Parameters
    ----------
    p_left, p_right : array_like
        Positions (any common origin) of the left and right neighbours.
    leg : float
        Leg length (the loop spacing).

    Returns
    -------
    numpy.ndarray, shape (2,)
        The destination, in the same frame as the inputs.
    """
    pl = np.asarray(p_left, dtype=float)
    pr = np.asarray(p_right, dtype=float)
    mid = 0.5 * (pl + pr)
    d = float(np.hypot(*(pl - pr)))
    if d >= 2.0 * leg or d <= 0.0:
        return mid
    return mid + rot90ccw(pl - pr) / d * float(np.sqrt(leg * leg - d * d / 4.0))


def deviate_from_normal(
    v: np.ndarray, normal: np.ndarray, threshold: float = np.pi / 18, deviation: float = np.pi / 9
) -> np.ndarray:
    """The reference demos' anti-perpendicular wall deviation, on an already reflected heading.

    A heading leaving a wall within ``threshold`` of its inward normal is turned a further
    ``deviation`` away from the normal, so that a robot cannot shuttle forever on one line.

    Parameters
    ----------
    v : array_like
        The velocity after the (specular) reflection; it points away from the wall.
    normal : array_like
        Inward unit normal of the wall.
    threshold, deviation : float
        The reference's 10 and 20 degrees.

    Returns
    -------
    numpy.ndarray, shape (2,)
        The deviated velocity (same speed), or ``v`` unchanged.
    """
    v = np.asarray(v, dtype=float)
    n = np.asarray(normal, dtype=float)
    speed = float(np.hypot(v[0], v[1]))
    if speed == 0.0:
        return v
    ang = float(np.arctan2(cross(n[0], n[1], v[0], v[1]), float(n @ v)))  # signed angle normal -> v
    if abs(ang) >= threshold:
        return v
    sign = 1.0 if ang >= 0.0 else -1.0
    h = float(np.arctan2(n[1], n[0])) + ang + sign * deviation
    return np.array(heading_vector(h, speed))


def turn_from_wall(
    v: tuple[float, float],
    normal: tuple[float, float],
    turn: float,
    limit: float = 4.0 * math.pi / 9.0,
) -> tuple[float, float]:
    """Turn a velocity that leaves a wall by ``turn`` radians, keeping it pointed inward.

    A straight path between specular walls is a billiard orbit: a heading of slope 1, 2 or
    1/2 closes on itself after a few bounces and can miss a region for ever. A random
    ``turn`` at each bounce (real robots never bounce exactly) makes the path visit the
    whole arena while keeping its long straight legs.

    Parameters
    ----------
    v : (float, float)
        Velocity after the reflection; ``v . normal >= 0``.
    normal : (float, float)
        Inward unit normal of the wall.
    turn : float
        Signed turn to add to the heading.
    limit : float
        The result makes at most this angle with the normal (below 90 degrees, so the robot
        leaves the wall instead of sliding along it).

    Returns
    -------
    (float, float)
        The turned velocity, same speed.
    """
    vx, vy = float(v[0]), float(v[1])
    speed = math.hypot(vx, vy)
    if speed == 0.0:
        return vx, vy
    nx, ny = float(normal[0]), float(normal[1])
    ang = math.atan2(nx * vy - ny * vx, nx * vx + ny * vy) + turn  # signed angle normal -> v
    ang = max(-limit, min(limit, ang))
    return heading_vector(math.atan2(ny, nx) + ang, speed)


def reflect(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Specular reflection of ``v`` at a wall with unit normal ``normal``."""
    v = np.asarray(v, dtype=float)
    n = np.asarray(normal, dtype=float)
    return v - 2.0 * float(v @ n) * n


def seek_velocity(rel_target: np.ndarray, speed: float, gain: float | None = None) -> np.ndarray:
    """Velocity toward a target: full ``speed``, or ``gain * distance`` capped at ``speed``."""
    rel = np.asarray(rel_target, dtype=float)
    d = float(np.hypot(rel[0], rel[1]))
    if d == 0.0:
        return np.zeros(2)
    mag = speed if gain is None else min(speed, gain * d)
    return rel / d * mag


# (end of motion rules)
