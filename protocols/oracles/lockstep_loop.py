"""Lock-step engines of decision making and role assignment on a loop (the reference's demo_2.py).

Robot i sits at loop order i: its left neighbour is i-1 and its right neighbour i+1 (mod N).
Groups are maximal arcs (equal argmax for decisions; argmax increasing by one to the right
for roles), the host weight is 1, and the spread is taken on the snapshot. With
``tie_break`` a deterministic bonus makes equal arcs asymmetric, which removes the
equal-split stalemate the reference suffers from.

Examples
--------
>>> out = run_loop_consensus(31, 11, rng=np.random.default_rng(0))
>>> out.converged
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocols import rules

__all__ = ["LoopOutcome", "arc_sizes", "run_loop_consensus"]


def arc_sizes(dec: np.ndarray, roles: bool) -> np.ndarray:
    """Size of the arc (group) of every robot on the loop, as the reference walks it."""
    n = len(dec)
    link = np.array([rules.loop_consistent(dec[i], dec[(i + 1) % n], n, roles) for i in range(n)])
    if link.all():
        return np.full(n, n)
    label = np.zeros(n, dtype=np.int64)
    arc = 0
    for i in range(1, n):
        if not link[i - 1]:
            arc += 1
        label[i] = arc
    if link[n - 1]:  # the arc ending at robot 0's left neighbour joins the first arc
        label[label == arc] = 0
    sizes = np.bincount(label)
    return sizes[label]


@dataclass(frozen=True)
class LoopOutcome:
    """Result of a loop run.

    Attributes
    ----------
    steps : int
        Iterations until every robot was consistent with both neighbours.
    converged : bool
    decisions : tuple of int
        Final argmax of every robot (for roles: its role).
    offset : int
        ``(D_i - i) mod N`` common to all robots (roles), or the decision (decisions); -1 if
        not converged.
    bijection : bool
        For roles: whether the final roles are a permutation.
    """

    steps: int
    converged: bool
    decisions: tuple[int, ...]
    offset: int
    bijection: bool


def run_loop_consensus(
    n: int,
    d: int | None = None,
    *,
    roles: bool = False,
    rng: np.random.Generator | None = None,
    preferences: np.ndarray | None = None,
    tie_break: bool = False,
    max_steps: int = 3000,
) -> LoopOutcome:
    """Run decision making (``roles=False``, d options) or role assignment (``roles=True``,
    d = N roles) on a loop of ``n`` robots, lock-step.
    """
    d = n if roles else d
    if d is None or d < 2:
        raise ValueError(f"d: must be >= 2, got {d}")
    if preferences is None:
        gen = rng if rng is not None else np.random.default_rng(0)
        preferences = rules.initial_preferences(gen, n, d)
    p = np.array(preferences, dtype=float)
    t = 0
    while True:
        dec = p.argmax(axis=1)
        g = arc_sizes(dec, roles)
        if _loop_iteration(p, dec, g, roles, tie_break):
            converged = True
            break
        t += 1
        if t >= max_steps:
            converged = False
            break
    final = tuple(int(x) for x in dec)
    offset = -1
    if converged:
        offset = int((dec[0] - 0) % n) if roles else int(dec[0])
    return LoopOutcome(t, converged, final, offset, sorted(final) == list(range(n)))


def _loop_iteration(
    p: np.ndarray, dec: np.ndarray, g: np.ndarray, roles: bool, tie_break: bool
) -> bool:
    n, d = p.shape
    snap = p.copy()
    all_ok = True
    for i in range(n):
        left, right = (i - 1) % n, (i + 1) % n
        rows = neighbour_rows(snap[left], snap[right], roles)
        ok = rules.loop_consistent(dec[left], dec[i], n, roles) and rules.loop_consistent(
            dec[i], dec[right], n, roles
        )
        all_ok = all_ok and ok
        weights = [float(g[left]), float(g[right])]
        if tie_break:
            keys = (
                [(dec[left] - left) % n, (dec[right] - right) % n] if roles else dec[[left, right]]
            )
            weights = rules.loop_tie_break(weights, [int(k) for k in keys])
        p[i] = rules.consensus_update(snap[i], rows, ok, 1.0, weights)[0]
    return all_ok


def neighbour_rows(left: np.ndarray, right: np.ndarray, roles: bool) -> list[np.ndarray]:
    """The left and right neighbours' vectors as the host uses them (shifted for roles)."""
    if roles:
        return [rules.shift_left(left), rules.shift_right(right)]
    return [np.asarray(left), np.asarray(right)]
