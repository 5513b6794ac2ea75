"""Consensus and role-assignment rules (the reference's trigridnet programs and demo_2.py).

Rows are preference distributions over d options. Pure functions over numbers and numpy
arrays; randomness only through an explicit ``numpy.random.Generator``. The asynchronous
robots and the lock-step oracles (:mod:`protocols.oracles`) share these, so both mean the
same thing.
"""

from __future__ import annotations

import numpy as np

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
        Forced robots (the reference's experiment): ``P[i][option] = 1`` before normalisation.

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
    """Set ``row[option] = 1`` and renormalise (the reference's forced and stubborn robots)."""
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
    """Group weight with the deterministic tie-break bonus ``0.5 (d - D)/d``, so two equal-size
    groups are never symmetric (the fix for the reference's equal-split loop stalemate)."""
    return size + 0.5 * (d - decision) / d


def stalemate_weights(weights: list[float], keys: list[int], final: list[bool]) -> list[float]:
    """Weights of a boundary that has been stuck too long: only the strongest group counts.

    Rows are the robot's own first, then its neighbours'. The strongest row is a *final*
    one (a stubborn robot, or a group led by one: it can never give way, so agreement can
    only be on its decision), else the one of largest weight (group size plus the
    tie-break bonus, which orders equal sizes by decision). Rows of the strongest row's key
    keep their weights; every other row gets 0, so the robot averages only distributions
    whose argmax is that key and takes it. The reference's rule can hold a boundary for
    ever: with exact sizes, a 6-robot clique at the end of a path from an 11-robot group
    keeps its boundary (three clique rows outweigh one row of the larger group) in 13 of
    40 lock-step runs at d = 2, and an 18-robot path split 9/9 sits on a fixed point the
    additive bonus never moves. Under this rule a stuck robot joins the larger group, the
    largest group only grows, and the stalemate ends.

    Examples
    --------
    >>> stalemate_weights([6.25, 11.0, 6.25, 6.25], [0, 1, 0, 0], [False] * 4)
    [0.0, 11.0, 0.0, 0.0]
    >>> stalemate_weights([9.0, 9.5, 3.0], [1, 0, 1], [False, False, True])
    [9.0, 0.0, 3.0]
    """
    best = max(range(len(weights)), key=lambda i: (final[i], weights[i], -keys[i]))
    win = keys[best]
    return [w if k == win else 0.0 for w, k in zip(weights, keys, strict=True)]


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
    """The reference's consensus update of one robot from a snapshot of its closed neighbourhood.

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
    k = len(rows)
    if k < 2:
        delta = 0.0
    else:
        # each unordered pair once (|a - b| == |b - a| exactly, and every pair's row of
        # differences is summed as one contiguous row, as in l1_spread): half the work
        first, second = _pairs(k)
        diff = rows[first] - rows[second]
        np.abs(diff, out=diff)
        delta = float(np.maximum.reduce(add(diff, axis=-1)))
    if delta >= SHARPEN_THRESHOLD:
        return avg, False
    return _sharpen_own(avg, delta), True


def _pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays of the pairs ``i < j`` of ``k`` rows (memoised by k: read-only)."""
    pairs = _PAIRS.get(k)
    if pairs is None:
        first, second = np.triu_indices(k, 1)
        first.flags.writeable = second.flags.writeable = False
        pairs = _PAIRS[k] = (first, second)
    return pairs


_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # triu_indices by k (a memo, not state)


def _sharpen_own(avg: np.ndarray, delta: float) -> np.ndarray:
    """:func:`sharpen` of a fresh array the caller owns (``delta`` below the threshold):
    scaled in place instead of copied first; the same products in the same order."""
    order = avg.argsort(kind="stable")
    avg[order] *= sharpening_multipliers(delta, len(avg))
    return avg / np.add.reduce(avg)


def shift_left(row: np.ndarray) -> np.ndarray:
    """A left loop neighbour preferring r implies r+1: ``out[k] = row[k-1]`` (as in demo_2)."""
    return np.roll(row, 1)


def shift_right(row: np.ndarray) -> np.ndarray:
    """A right loop neighbour preferring r implies r-1: ``out[k] = row[k+1]`` (as in demo_2)."""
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


def group_sizes(edges: np.ndarray, decisions: np.ndarray) -> tuple[np.ndarray, int]:
    """Size of the same-decision component of every node, and the number of components.

    Parameters
    ----------
    edges : numpy.ndarray
        ``(E, 2)`` edge array.
    decisions : numpy.ndarray
        Decision of every node.
    """
    # scipy.sparse costs a third of a second to import: only the observers that count
    # groups need it, so every other run (missions, reshaping) is spared it
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(decisions)
    keep = decisions[edges[:, 0]] == decisions[edges[:, 1]] if len(edges) else np.zeros(0, bool)
    e = edges[keep]
    mat = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    count, labels = connected_components(mat, directed=False)
    return np.bincount(labels)[labels], int(count)


def loop_consistent(d_left: int, d_right: int, n: int, roles: bool) -> bool:
    """Whether a robot with argmax ``d_right`` is consistent with its left neighbour's."""
    return d_right == ((d_left + 1) % n if roles else d_left)
