"""Observer-side measurements of loops (never given to robots).

An observer may read everything, but only to measure: these functions take the true
positions and the robots' declared loop neighbours and report what the robots cannot see
globally (the largest angle error, whether the loop is one cycle in role order, whether it
crosses itself, how many times it winds round).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarm_des.shapes import find_self_intersection

__all__ = ["angle_errors", "loop_cycle", "loop_is_simple", "roles_in_order", "turning_number"]


def angle_errors(
    positions: np.ndarray, left: Sequence[int], right: Sequence[int], targets: np.ndarray
) -> np.ndarray:
    """|wrap(theta_i - target_i)| for every robot i, from true positions.

    Parameters
    ----------
    positions : (N, 2) array
    left, right : sequence of int
        Each robot's loop neighbours.
    targets : (N,) array
        Each robot's target angle.
    """
    p = np.asarray(positions, dtype=float)
    tl = p[np.asarray(left)] - p
    tr = p[np.asarray(right)] - p
    cross = tr[:, 0] * tl[:, 1] - tr[:, 1] * tl[:, 0]
    theta = np.mod(np.arctan2(cross, np.sum(tr * tl, axis=1)), 2 * np.pi)
    return np.abs((theta - targets + np.pi) % (2 * np.pi) - np.pi)


def loop_cycle(right: Sequence[int | None], start: int = 0) -> list[int]:
    """Walk right from ``start``; return the robots visited until the walk closes or breaks."""
    seen: list[int] = []
    visited: set[int] = set()
    node: int | None = start
    while node is not None and node not in visited:
        visited.add(node)
        seen.append(node)
        node = right[node]
    return seen if node == start else []


def roles_in_order(cycle: Sequence[int], roles: Sequence[int], n: int) -> bool:
    """Whether roles rise by 1 (mod n) walking right along ``cycle`` of all n robots."""
    if len(cycle) != n:
        return False
    r = [roles[i] for i in cycle]
    return all((r[(k + 1) % n] - r[k]) % n == 1 for k in range(n))


def loop_is_simple(positions: np.ndarray, cycle: Sequence[int]) -> bool:
    """Whether the polygon of ``cycle``'s positions does not cross itself."""
    if len(cycle) < 3:
        return False
    return find_self_intersection(np.asarray(positions)[list(cycle)]) is None


def turning_number(positions: np.ndarray, cycle: Sequence[int]) -> int:
    """How many times the loop's direction turns round walking ``cycle`` once: 1 for a
    simple counter-clockwise loop, -1 clockwise, 0 for a figure eight, 2 for a loop that
    winds round twice. Only a loop of 1 can reach a catalogue shape by steering its angles
    (the total exterior angle is ``2 pi`` times this, and smooth steering keeps it).

    Examples
    --------
    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> turning_number(square, [0, 1, 2, 3]), turning_number(square, [3, 2, 1, 0])
    (1, -1)
    >>> bowtie = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    >>> turning_number(bowtie, [0, 1, 2, 3])
    0
    """
    if len(cycle) < 3:
        return 0
    p = np.asarray(positions, dtype=float)[list(cycle)]
    edge = np.roll(p, -1, axis=0) - p
    heading = np.arctan2(edge[:, 1], edge[:, 0])
    turn = np.angle(np.exp(1j * (np.roll(heading, -1) - heading)))  # each in (-pi, pi]
    return int(round(float(turn.sum()) / (2.0 * np.pi)))
