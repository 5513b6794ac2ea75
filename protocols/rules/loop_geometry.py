"""Pure motion and ordering math for loops: interior angle, SMA feedback, orbiting, slots.

Everything here works on *relative* positions (other minus self), as a robot senses them, and
on plain floats: a control tick handles two or three vectors, where numpy's per-call cost
would dominate.

Conventions, as in the reference: a loop robot's left neighbour is its predecessor and its right
neighbour its successor; walking right goes counter-clockwise and the role rises by 1 (mod N).
The interior angle is swept counter-clockwise from the ray to the right neighbour to the ray
to the left one, in [0, 2*pi).
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = [
    "Feedback",
    "beside_gap",
    "between",
    "circle_angle",
    "crowding_push",
    "cross",
    "interior_angle",
    "orbit_velocity",
    "seek_remembered",
    "slot_offset",
    "sma_feedback",
    "spring_velocity",
    "wrap",
]

TWO_PI = 2.0 * math.pi


def wrap(a: float) -> float:
    """Map an angle into [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


def cross(ax: float, ay: float, bx: float, by: float) -> float:
    """z component of the cross product a x b."""
    return ax * by - ay * bx


def circle_angle(n: int) -> float:
    """Interior angle of the regular n-gon, pi - 2*pi/n (the stretch-phase target)."""
    return math.pi - TWO_PI / n


def interior_angle(lx: float, ly: float, rx: float, ry: float) -> float:
    """Interior angle at a robot whose left / right neighbours are at (lx, ly) / (rx, ry).

    Relative positions (neighbour minus self). Returns the angle swept counter-clockwise
    from the ray to the right neighbour to the ray to the left one, in [0, 2*pi).

    Examples
    --------
    >>> round(interior_angle(0.0, 1.0, 1.0, 0.0), 4)   # corner of a CCW square
    1.5708
    """
    return math.atan2(cross(rx, ry, lx, ly), rx * lx + ry * ly) % TWO_PI


class Feedback(NamedTuple):
    """SMA feedback: the displacement direction (fx, fy) and the current interior angle."""

    fx: float
    fy: float
    angle: float


def sma_feedback(
    lx: float,
    ly: float,
    rx: float,
    ry: float,
    target: float,
    spacing: float,
    k_lin: float = 1.0,
    k_bend: float = 0.8,
    guard: tuple[float, float] | None = None,
) -> Feedback:
    """Shape-memory-alloy feedback of a loop robot (the reference's SMA springs).

    ``fb = k_lin (d_l - D) u_l + k_lin (d_r - D) u_r + k_bend (target - theta) u_in``: each
    neighbour is a linear spring of rest length D, and the angle error a torsion spring along
    the inward axis ``u_in = rot90ccw(p_r - p_l) / |p_r - p_l|``. Moving along +u_in *opens*
    the interior angle (towards the chord between the neighbours, and beyond it for a reflex
    vertex), so an angle smaller than its target is pushed inwards.

    Parameters
    ----------
    lx, ly, rx, ry : float
        Relative positions of the left and right neighbours.
    target : float
        Target interior angle (radians).
    spacing : float
        Rest length D of the sides.
    k_lin, k_bend : float
        Spring constants (reference 1.0 and 0.8).
    guard : (float, float), optional
        Side guard ``(start, end)``: the bending term fades linearly to zero as the longer
        side grows from ``start`` to ``end``. Bending stretches the sides; without the guard
        they exceed the sensing range while a circle folds into a sharp shape, and a robot
        that cannot sense a neighbour cannot steer.
    """
    dl = math.hypot(lx, ly) or 1e-12
    dr = math.hypot(rx, ry) or 1e-12
    theta = interior_angle(lx, ly, rx, ry)
    cx, cy = rx - lx, ry - ly
    dc = math.hypot(cx, cy)
    if dc > 1e-12:
        inx, iny = -cy / dc, cx / dc
    else:  # both neighbours at one point: any axis; pick the bisector's normal
        inx, iny = -(lx / dl + rx / dr), -(ly / dl + ry / dr)
    bend = k_bend * wrap(target - theta)
    if guard is not None:
        start, end = guard
        bend *= min(1.0, max(0.0, (end - max(dl, dr)) / (end - start)))
    sl, sr, sb = k_lin * (dl - spacing) / dl, k_lin * (dr - spacing) / dr, bend
    return Feedback(sl * lx + sr * rx + sb * inx, sl * ly + sr * ry + sb * iny, theta)


def crowding_push(
    lx: float, ly: float, rx: float, ry: float, spacing: float, gain: float
) -> tuple[float, float]:
    """Push of a crowded loop robot out of the loop, to make room.

    ``gain * (spacing - mean side)`` along the outward normal, ``-u_in`` of
    :func:`sma_feedback` (the loop's interior lies left of ``p_r - p_l``); zero when the
    sides are not shorter than ``spacing`` on average or the neighbours coincide.

    Examples
    --------
    >>> crowding_push(-0.2, 0.0, 0.2, 0.0, 0.52, 1.0)  # interior up: out is down
    (0.0, -0.32)
    """
    cx, cy = rx - lx, ry - ly
    dc = math.hypot(cx, cy)
    push = gain * (spacing - 0.5 * (math.hypot(lx, ly) + math.hypot(rx, ry)))
    if dc <= 1e-12 or push <= 0.0:
        return 0.0, 0.0
    return push * cy / dc, -push * cx / dc


def spring_velocity(px: float, py: float, spacing: float, gain: float) -> tuple[float, float]:
    """Velocity that brings the robot to distance ``spacing`` from a partner at (px, py)."""
    d = math.hypot(px, py)
    if d < 1e-12:
        return 0.0, 0.0
    s = gain * (d - spacing) / d
    return s * px, s * py


def orbit_velocity(kx: float, ky: float, radius: float, speed: float) -> tuple[float, float]:
    """Counter-clockwise orbit around a key robot at relative position (kx, ky).

    The continuous form of the reference's law-of-cosines orbit step, as a velocity:
    the radial part ``speed * clamp((radius - d) / step, -1, 1)`` with a step of one tick at
    ``speed`` (0.05), the rest of the speed tangential, so the robot closes in from far away,
    backs off when too close, and circles at ``radius`` in between.
    """
    d = math.hypot(kx, ky)
    if d < 1e-12:
        return speed, 0.0
    ox, oy = -kx / d, -ky / d  # outward unit vector (from the key to this robot)
    radial = max(-1.0, min(1.0, (radius - d) / 0.05))
    tangential = math.sqrt(max(0.0, 1.0 - radial * radial))
    tx, ty = -oy, ox  # counter-clockwise tangent around the key
    return speed * (radial * ox + tangential * tx), speed * (radial * oy + tangential * ty)


def seek_remembered(
    x: float, y: float, speed: float, dt: float, arrive: float = 0.05
) -> tuple[float, float, float, float]:
    """Head for a remembered point (x, y), relative, when a neighbour is out of sensing range.

    Returns the velocity and the remembered point after one control period of it (dead
    reckoning on the robot's own motion), so a robot that has lost a neighbour goes to the
    point and stops there instead of driving on for ever. Callers remember the midpoint
    between themselves and the neighbour: the neighbour, which has lost them too, heads for
    the same point.
    """
    d = math.hypot(x, y)
    if d < arrive:
        return 0.0, 0.0, x, y
    s = min(speed, d / dt) / d
    vx, vy = s * x, s * y
    return vx, vy, x - vx * dt, y - vy * dt


def slot_offset(role: int, left_role: int, n: int) -> int:
    """(role - left_role) mod n: how far after the slot's left end a role falls."""
    return (role - left_role) % n


def beside_gap(
    kx: float, ky: float, nx: float, ny: float, px: float, py: float, margin: float
) -> bool:
    """Whether a climber at (px, py) sits beside the gap from key K (kx, ky) to its right
    neighbour Nx (nx, ny), outside the loop: the climber's foot on the line K-Nx falls
    strictly between the two, and the climber is right of K -> Nx (walking right goes
    counter-clockwise, so the loop's inside is on the left) by more than ``margin`` (a
    cross product, as the 2-robot side test has always used). All three positions are
    relative to the same robot, whichever one senses them.

    Only from there does an insertion leave the loop as it was plus one dent outwards. A
    climber behind K, beyond Nx or inside the loop joins with a hairpin or across other
    sides, and the loop may then wind round twice (issue 14: a 1,000-robot loop grown in
    the middle of the gathered swarm).

    Examples
    --------
    >>> beside_gap(0.0, 0.0, 1.0, 0.0, 0.5, -0.3, 0.01)  # below the gap: outside
    True
    >>> beside_gap(0.0, 0.0, 1.0, 0.0, 0.5, 0.3, 0.01)  # above: inside the loop
    False
    >>> beside_gap(0.0, 0.0, 1.0, 0.0, 1.2, -0.3, 0.01)  # beyond Nx
    False
    """
    ex, ey = nx - kx, ny - ky
    wx, wy = px - kx, py - ky
    along = ex * wx + ey * wy
    return 0.0 < along < ex * ex + ey * ey and cross(wx, wy, ex, ey) > margin


def between(left_role: int, role: int, right_role: int, n: int) -> bool:
    """Whether ``role`` falls strictly between the roles of a slot's two ends, going right.

    The slot wraps past role n-1 when ``right_role`` is not above ``left_role`` (the reference's
    climbing test).

    Examples
    --------
    >>> between(3, 5, 9, 30), between(28, 1, 2, 30), between(3, 10, 9, 30)
    (True, True, False)
    """
    if right_role > left_role:
        return left_role < role < right_role
    return role > left_role or role < right_role
