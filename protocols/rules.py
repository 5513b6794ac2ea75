"""Pure numerical rules shared by the asynchronous protocols and the lock-step engines.

Every function here is a pure function over numbers or numpy arrays: no simulator, no
robot state, no randomness except through an explicit ``numpy.random.Generator`` argument.
Keeping the rules in one place means the asynchronous protocols and the lock-step oracle
(:mod:`protocols.lockstep`) mean exactly the same thing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

# ---- consensus and role-assignment rules -------------------------------------------------
# Probabilistic consensus (spec consensus_and_roles.md, 2.2-2.5 and 5.1-5.2) and one-to-one
# role assignment (3.5, 3.8).  Rows are preference distributions over d options.

#: L1 spread below which a locally agreeing robot sharpens (the reference's theta).
SHARPEN_THRESHOLD = 0.3
#: Exponent applied to spread/threshold (the reference's gamma).
SHARPEN_POWER = 0.3


def initial_preferences(
    rng: np.random.Generator, n: int, d: int, forced: dict[int, int] | None = None
) -> np.ndarray:
    """Reference initial distributions: i.i.d. uniform [0, 1) rows, each divided by its sum.

    Parameters
    ----------
    rng : numpy.random.Generator or numpy.random.RandomState
        Source of the uniforms (one ``rng.random((n, d))`` draw).
    n, d : int
        Number of robots and of options.
    forced : dict of int to int, optional
        Forced robots (spec 2.7): ``P[i][option] = 1`` before normalisation.

    Returns
    -------
    numpy.ndarray
        ``(n, d)`` rows summing to 1 (not uniform on the simplex).
    """
    raw = np.array(rng.random((n, d)), dtype=float)
    for i, option in sorted((forced or {}).items()):
        raw[i, option] = 1.0
    return raw / raw.sum(axis=1, keepdims=True)


def force_option(row: np.ndarray, option: int) -> np.ndarray:
    """Set ``row[option] = 1`` and renormalise (forced and stubborn robots, spec 2.7)."""
    out = np.array(row, dtype=float)
    out[option] = 1.0
    return out / out.sum()


def dominant(p: np.ndarray) -> int:
    """Dominant decision: the argmax, lowest index on ties."""
    return int(np.argmax(p))


def entropy(p: np.ndarray) -> float:
    """Discrete entropy in bits, skipping zero entries."""
    q = np.asarray(p, dtype=float)
    q = q[q > 0]
    return float(-(q * np.log2(q)).sum())


def l1_spread(rows: list[np.ndarray]) -> float:
    """Largest pairwise L1 distance among ``rows`` (0 for a single row)."""
    if len(rows) < 2:
        return 0.0
    m = np.asarray(rows, dtype=float)
    return float(np.abs(m[:, None, :] - m[None, :, :]).sum(axis=-1).max())


def sharpening_multipliers(
    delta: float, d: int, threshold: float = SHARPEN_THRESHOLD, power: float = SHARPEN_POWER
) -> np.ndarray:
    """Multipliers by ascending rank q = 0..d-1: ``lo + q (hi - lo) / (d - 1)``.

    With ``rho = delta / threshold``, ``lo = rho**power / d`` and ``hi = 2/d - lo`` (mean 1/d).

    Examples
    --------
    >>> m = sharpening_multipliers(0.15, 30)
    >>> round(float(m[0]), 6), round(float(m[-1]), 6)
    (0.027075, 0.039592)
    """
    if d < 2:
        raise ValueError(f"d: sharpening needs at least 2 options, got {d}")
    lo = (delta / threshold) ** power / d
    hi = 2.0 / d - lo
    ranks = _RANKS.get(d)
    if ranks is None:
        ranks = _RANKS[d] = np.arange(d)
        ranks.flags.writeable = False
    return lo + ranks * ((hi - lo) / (d - 1))


_RANKS: dict[int, np.ndarray] = {}  # np.arange(d) by d (a memo, not state)


def sharpen(
    p: np.ndarray, delta: float, threshold: float = SHARPEN_THRESHOLD, power: float = SHARPEN_POWER
) -> np.ndarray:
    """Uncertainty reduction: scale entries by rank (stable ascending order) and renormalise.

    Keeps the order of entries, so the argmax survives (an exact tie at the top goes to the
    higher index, which gets the higher rank). Returns ``p`` unchanged if ``delta >= threshold``.
    """
    if delta >= threshold:
        return p
    out = np.array(p, dtype=float)
    order = out.argsort(kind="stable")
    out[order] *= sharpening_multipliers(delta, len(p), threshold, power)
    return out / np.add.reduce(out)


def equal_average(own: np.ndarray, neighbours: list[np.ndarray]) -> np.ndarray:
    """Normalised sum of the closed neighbourhood, in the given (ascending id) order."""
    v = np.array(own, dtype=float)
    for row in neighbours:
        v = v + row
    return v / v.sum()


def weighted_average(
    own: np.ndarray, own_weight: float, neighbours: list[np.ndarray], weights: list[float]
) -> np.ndarray:
    """Normalised ``own_weight*own + sum(w_j * row_j)`` (group-size weighted averaging)."""
    v = own_weight * np.asarray(own, dtype=float)
    for w, row in zip(weights, neighbours, strict=True):
        v = v + w * row
    return v / v.sum()


def tie_break_weight(size: float, decision: int, d: int) -> float:
    """Group weight with the deterministic tie-break bonus ``0.5 (d - D)/d`` (spec 5.1), so two
    equal-size groups are never symmetric."""
    return size + 0.5 * (d - decision) / d


def loop_tie_break(weights: list[float], keys: list[int], factor: float = 1.5) -> list[float]:
    """Break an exact tie between a loop robot's two neighbour arcs deterministically.

    If both arcs have the same size but different keys (decision, or role offset), the arc
    with the lower key is weighted ``factor`` times more. The additive bonus of
    :func:`tie_break_weight` is too small to move the symmetric 15/15 fixed point of a
    30-robot loop; this rule removes it and leaves unequal arcs untouched.
    """
    if len(weights) == 2 and weights[0] == weights[1] and keys[0] != keys[1]:
        out = list(weights)
        out[0 if keys[0] < keys[1] else 1] *= factor
        return out
    return list(weights)


def consensus_update(
    own: np.ndarray,
    neighbours: list[np.ndarray],
    agree: bool,
    own_weight: float,
    weights: list[float],
    *,
    sharpen_allowed: bool = True,
) -> tuple[np.ndarray, bool]:
    """One robot's consensus update from a snapshot of its closed neighbourhood (spec 2.3).

    Agreeing (every neighbour has the robot's argmax): equal average, then sharpening if the
    snapshot spread is below the threshold. Otherwise group-size weighted averaging.

    Parameters
    ----------
    own : numpy.ndarray
        The robot's distribution.
    neighbours : list of numpy.ndarray
        Neighbour distributions, ascending id order.
    agree : bool
        Whether every neighbour's argmax equals the robot's.
    own_weight, weights : float
        Weights of the robot and of each neighbour for the disagreeing branch.
    sharpen_allowed : bool
        False where the caller's freshness rule forbids sharpening.

    Returns
    -------
    tuple of (numpy.ndarray, bool)
        New distribution and whether it was sharpened.
    """
    rows = np.array([own, *neighbours], dtype=float)
    w = [own_weight, *weights] if not agree else None
    return consensus_update_stacked(rows, agree, w, sharpen_allowed=sharpen_allowed)


def consensus_update_stacked(
    rows: np.ndarray,
    agree: bool,
    weights: list[float] | None,
    *,
    sharpen_allowed: bool = True,
) -> tuple[np.ndarray, bool]:
    """:func:`consensus_update` over the closed neighbourhood stacked in one array.

    The sums run row by row in order (own row first), so the result is bit for bit that of
    :func:`equal_average`, :func:`weighted_average` and :func:`l1_spread` on the same rows;
    it only avoids building one small array per row (the asynchronous robots call it tens
    of thousands of times per run).

    Parameters
    ----------
    rows : numpy.ndarray
        ``(k, d)``: the robot's distribution, then its neighbours' in ascending id order.
    agree, sharpen_allowed : bool
        As for :func:`consensus_update`.
    weights : list of float or None
        Weight of every row (own first) for the disagreeing branch; unused if ``agree``.

    Returns
    -------
    (new distribution, whether it was sharpened)

    Examples
    --------
    >>> rows = np.array([[0.6, 0.4], [0.7, 0.3]])
    >>> new, sharpened = consensus_update_stacked(rows, True, None)
    >>> sharpened, bool(new[0] > 0.65)
    (True, True)
    """
    add = np.add.reduce  # the ufunc itself: same sums as .sum(), without the wrapper
    if not agree:
        if weights is None:
            raise ValueError("weights: the disagreeing branch needs one weight per row")
        v = add(np.asarray(weights, dtype=float)[:, None] * rows, axis=0)
        return v / add(v), False
    v = add(rows, axis=0)
    avg = v / add(v)
    if not sharpen_allowed:
        return avg, False
    if len(rows) < 2:
        delta = 0.0
    else:
        delta = float(np.maximum.reduce(add(np.abs(rows[:, None, :] - rows), axis=-1), axis=None))
    if delta >= SHARPEN_THRESHOLD:
        return avg, False
    return sharpen(avg, delta), True


def shift_left(row: np.ndarray) -> np.ndarray:
    """A left loop neighbour preferring r implies r+1: ``out[k] = row[k-1]`` (spec 5.2)."""
    return np.roll(row, 1)


def shift_right(row: np.ndarray) -> np.ndarray:
    """A right loop neighbour preferring r implies r-1: ``out[k] = row[k+1]`` (spec 5.2)."""
    return np.roll(row, -1)


def claim_beats(value_a: float, id_a: int, value_b: float, id_b: int) -> bool:
    """Whether claim (value_a, id_a) beats (value_b, id_b): lexicographic, so exactly one
    of two claimants of a role yields (the reference's ``>=`` made both yield on ties)."""
    return (value_a, id_a) > (value_b, id_b)


def best_free_role(pref: np.ndarray, taken: np.ndarray) -> int:
    """Argmax of ``pref`` over roles not ``taken`` (lowest index on ties); -1 if none."""
    masked = np.where(taken, -np.inf, np.asarray(pref, dtype=float))
    r = int(np.argmax(masked))
    return -1 if taken[r] else r


# (end of consensus and role-assignment rules)

# ---- motion rules (aggregation, loops, reshaping) ----------------------------------------
# Pure geometry of the formation spec (sections 0 and 2): vectors are numpy arrays or pairs of
# floats, headings are radians.  No robot state lives here.


def wrap_angle(a: float) -> float:
    """Wrap an angle into ``[-pi, pi)``.

    Parameters
    ----------
    a : float
        Angle in radians.

    Returns
    -------
    float
        The same direction, in ``[-pi, pi)``.

    Examples
    --------
    >>> round(wrap_angle(3 * np.pi / 2), 6) == round(-np.pi / 2, 6)
    True
    """
    return (a + math.pi) % (2.0 * math.pi) - math.pi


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


def cross2(a: np.ndarray, b: np.ndarray) -> float:
    """The z component of the cross product ``a x b`` of two 2-vectors."""
    return float(a[0] * b[1] - a[1] * b[0])


def heading_vector(heading: float, speed: float = 1.0) -> tuple[float, float]:
    """Velocity ``speed * (cos h, sin h)`` as a pair of floats."""
    return (speed * math.cos(heading), speed * math.sin(heading))


def orbit_heading(rel_centre: np.ndarray, radius: float, step: float, direction: int = 1) -> float:
    """Heading of one counter-clockwise (or clockwise) orbit step around a centre (spec 2.4).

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
    theta = wrap_angle(to_centre + math.pi)  # direction centre -> robot
    if d + step < radius or d == 0.0:
        return theta
    # Law of cosines; clamped because the band edges give |x| = 1 up to rounding (quirk 12.2).
    x = (d * d + step * step - radius * radius) / (2.0 * d * step)
    alpha = math.acos(min(1.0, max(-1.0, x)))
    return wrap_angle(theta + direction * (math.pi - alpha))


def spring_vector(rel: np.ndarray, spacing: float, gain: float = 0.5) -> np.ndarray:
    """Multi-neighbour spring sum ``sum_j gain * (d_j - D) * unit(p_j - p)`` (spec 2.5).

    Parameters
    ----------
    rel : array_like, shape (k, 2)
        Relative positions of the neighbours (``p_j - p``).
    spacing : float
        Rest length ``D``.
    gain : float
        Spring gain (``mov_vec_ratio``, 0.5 in the reference).

    Returns
    -------
    numpy.ndarray, shape (2,)
        The spring vector; zero for no neighbours.
    """
    rel = np.asarray(rel, dtype=float).reshape(-1, 2)
    if rel.shape[0] == 0:
        return np.zeros(2)
    d = np.hypot(rel[:, 0], rel[:, 1])
    ok = d > 0.0
    if not np.any(ok):
        return np.zeros(2)
    coef = gain * (d[ok] - spacing) / d[ok]
    return (coef[:, None] * rel[ok]).sum(axis=0)


def spring_sum(
    rel: Iterable[tuple[float, float]], spacing: float, gain: float = 0.5
) -> tuple[float, float]:
    """:func:`spring_vector` for a handful of neighbours, in plain floats (no numpy).

    The asynchronous protocols call it every control step with two to six neighbours,
    where numpy's per-call overhead would dominate.

    Parameters
    ----------
    rel : iterable of (dx, dy)
        Relative positions of the neighbours.
    spacing, gain : float
        As for :func:`spring_vector`.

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
    """True when ``|vec| < threshold``: the bang-bang rules stand still (spec 2.5, 2.6)."""
    return math.hypot(vec[0], vec[1]) < threshold


def interior_angle(rel_left: np.ndarray, rel_right: np.ndarray) -> float:
    """Interior angle at a loop robot, swept CCW from the ray to right to the ray to left (§0).

    Parameters
    ----------
    rel_left, rel_right : array_like
        Positions of the left and right neighbours relative to the robot.

    Returns
    -------
    float
        The angle in ``[0, 2 pi)``; a simple CCW loop's angles sum to ``(n - 2) pi``.
    """
    ul = unit(rel_left)
    ur = unit(rel_right)
    c = min(1.0, max(-1.0, float(ul @ ur)))
    theta = float(np.arccos(c))
    if cross2(ur, ul) < 0.0:
        theta = 2.0 * np.pi - theta
    return theta


def inward_axis(rel_left: np.ndarray, rel_right: np.ndarray) -> np.ndarray:
    """``rot90ccw(p_r - p_l) / |p_r - p_l|``: points into a CCW polygon (§0)."""
    return unit(rot90ccw(np.asarray(rel_right, float) - np.asarray(rel_left, float)))


def sma_feedback(
    rel_left: np.ndarray,
    rel_right: np.ndarray,
    target_angle: float,
    spacing: float,
    k_linear: float = 1.0,
    k_bend: float = 0.8,
) -> np.ndarray:
    """Shape-memory-alloy feedback vector of a loop robot (spec 2.6).

    ``fb = k_lin (d_l - D) u_l + k_lin (d_r - D) u_r + k_bend (theta* - theta) u_in``.

    Parameters
    ----------
    rel_left, rel_right : array_like
        Neighbour positions relative to the robot.
    target_angle : float
        Target interior angle ``theta*`` (``pi - 2 pi / n`` for a regular polygon).
    spacing : float
        Rest length ``D`` of the linear springs.
    k_linear, k_bend : float
        Gains of the linear springs and of the torsion spring.

    Returns
    -------
    numpy.ndarray, shape (2,)
        The feedback vector; the robot moves along it (fixed step or proportionally).
    """
    rl = np.asarray(rel_left, dtype=float)
    rr = np.asarray(rel_right, dtype=float)
    dl = float(np.hypot(rl[0], rl[1]))
    dr = float(np.hypot(rr[0], rr[1]))
    fb = k_linear * (dl - spacing) * unit(rl) + k_linear * (dr - spacing) * unit(rr)
    theta = interior_angle(rl, rr)
    return fb + k_bend * (target_angle - theta) * inward_axis(rl, rr)


def des_solver(p_left: np.ndarray, p_right: np.ndarray, leg: float) -> np.ndarray:
    """Apex of the isosceles triangle with legs ``leg`` on the outer side of ``left -> right``.

    Spec 2.7: for a CCW loop the outer side of the chord from ``left`` to ``right`` is
    ``rot90ccw(p_left - p_right)``.  When the chord is ``>= 2 leg`` (or degenerate) the
    midpoint is returned.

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


def line_end_destination(p_end: np.ndarray, p_inner: np.ndarray, spacing: float) -> np.ndarray:
    """Hanging-end slot beyond a line end: ``p_end + D * unit(p_end - p_inner)`` (spec 5)."""
    pe = np.asarray(p_end, dtype=float)
    return pe + spacing * unit(pe - np.asarray(p_inner, dtype=float))


def deviate_from_normal(
    v: np.ndarray, normal: np.ndarray, threshold: float = np.pi / 18, deviation: float = np.pi / 9
) -> np.ndarray:
    """Anti-perpendicular wall deviation (spec 2.3), on an already reflected heading.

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
    ang = float(np.arctan2(cross2(n, v), float(n @ v)))  # signed angle normal -> v
    if abs(ang) >= threshold:
        return v
    sign = 1.0 if ang >= 0.0 else -1.0
    h = float(np.arctan2(n[1], n[0])) + ang + sign * deviation
    return np.array(heading_vector(h, speed))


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
