"""The arena: exact piecewise-linear motion, wall reflection, spatial index, sensing.

Each robot moves as ``p(t) = fold(p0 + v (t - t0))`` where ``fold`` reflects the unbounded
straight line into the arena ``[0, w] x [0, h]``, which is exactly specular reflection at
the walls. Positions are therefore exact at any event time with no global tick and no
wall-hit events; a velocity change re-bases ``(t0, p0, v)``.

Neighbour queries use a uniform grid whose cells are larger than the range by a slack.
The grid is rebuilt only when robots may have moved farther than the slack since it was
built, so a query costs O(robots nearby) and a rebuild O(N); static swarms never rebuild.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["Neighbour", "Wall", "World"]


class Neighbour(NamedTuple):
    """One sensed robot: its id and relative position (other minus self)."""

    id: int
    dx: float
    dy: float
    dist: float


class Wall(NamedTuple):
    """A sensed wall: inward unit normal and distance to it."""

    nx: float
    ny: float
    dist: float


def _fold(u: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Reflect coordinates ``u`` into ``[0, size]``; also return the direction sign."""
    m = np.mod(u, 2.0 * size)
    back = m > size
    return np.where(back, 2.0 * size - m, m), np.where(back, -1.0, 1.0)


def _fold1(u: float, size: float) -> tuple[float, float]:
    m = u % (2.0 * size)
    if m > size:
        return 2.0 * size - m, -1.0
    return m, 1.0


class World:
    """Kinematics and spatial queries of ``n`` point robots in a rectangular arena.

    Parameters
    ----------
    positions : ndarray, shape (n, 2)
        Initial positions, inside the arena.
    arena : tuple of float
        Width and height.
    max_speed : float
        Velocities are clipped to this norm.
    cell_range : float
        The largest query range the grid is tuned for.
    """

    def __init__(
        self, positions: np.ndarray, arena: tuple[float, float], max_speed: float, cell_range: float
    ) -> None:
        pos = np.asarray(positions, dtype=float)
        self.n = len(pos)
        self.width, self.height = float(arena[0]), float(arena[1])
        self.max_speed = float(max_speed)
        self._p0 = pos.copy()
        self._t0 = np.zeros(self.n)
        self._v = np.zeros((self.n, 2))
        self._moving = np.zeros(self.n, dtype=bool)
        self._range = float(cell_range)
        self._slack = 0.25 * self._range
        self._cell = self._range + 2.0 * self._slack
        self._grid: dict[int, np.ndarray] = {}
        self._grid_time = -math.inf
        self._grid_speed = 0.0  # fastest speed any robot has had since the grid was built
        self._ncols = max(1, int(math.ceil(self.width / self._cell)) + 1)
        self.rebuilds = 0
        self.moved_since: np.ndarray = np.zeros(self.n, dtype=bool)

    @property
    def moving(self) -> np.ndarray:
        """Boolean mask of the robots with a non-zero velocity."""
        return self._moving

    # -- kinematics --------------------------------------------------------------------
    def position(self, i: int, t: float) -> tuple[float, float]:
        """Exact position of robot ``i`` at time ``t``."""
        p0 = self._p0[i]
        if not self._moving[i]:
            return float(p0[0]), float(p0[1])
        v = self._v[i]
        dt = t - self._t0[i]
        x, _ = _fold1(p0[0] + v[0] * dt, self.width)
        y, _ = _fold1(p0[1] + v[1] * dt, self.height)
        return float(x), float(y)

    def positions(self, t: float, idx: np.ndarray | None = None) -> np.ndarray:
        """Exact positions at time ``t`` of all robots, or of the robots ``idx``."""
        if idx is None:
            p0, t0, v = self._p0, self._t0, self._v
        else:
            p0, t0, v = self._p0[idx], self._t0[idx], self._v[idx]
        raw = p0 + v * (t - t0)[:, None]
        x, _ = _fold(raw[:, 0], self.width)
        y, _ = _fold(raw[:, 1], self.height)
        return np.column_stack((x, y))

    def velocity(self, i: int, t: float) -> tuple[float, float]:
        """Actual velocity of robot ``i`` at ``t`` (its sign flipped by past reflections)."""
        if not self._moving[i]:
            return 0.0, 0.0
        v = self._v[i]
        dt = t - self._t0[i]
        _, sx = _fold1(self._p0[i, 0] + v[0] * dt, self.width)
        _, sy = _fold1(self._p0[i, 1] + v[1] * dt, self.height)
        return float(v[0] * sx), float(v[1] * sy)

    def set_velocity(self, i: int, t: float, vx: float, vy: float) -> None:
        """Re-base robot ``i`` at time ``t`` and give it velocity ``(vx, vy)`` (clipped)."""
        speed = math.hypot(vx, vy)
        if speed > self.max_speed:
            scale = self.max_speed / speed
            vx, vy, speed = vx * scale, vy * scale, self.max_speed
        x, y = self.position(i, t)
        self._p0[i, 0], self._p0[i, 1] = x, y
        self._t0[i] = t
        self._v[i, 0], self._v[i, 1] = vx, vy
        self._moving[i] = speed > 0.0
        self.moved_since[i] = True
        if speed > self._grid_speed:
            self._grid_speed = speed

    def teleport(self, i: int, t: float, x: float, y: float) -> None:
        """Place robot ``i`` at ``(x, y)`` at time ``t`` (used by scenario set-up only)."""
        if not (0.0 <= x <= self.width and 0.0 <= y <= self.height):
            raise ValueError(f"robot {i}: position ({x}, {y}) is outside the arena")
        self._p0[i] = (x, y)
        self._t0[i] = t
        self._grid_time = -math.inf
        self.moved_since[i] = True

    # -- spatial index -----------------------------------------------------------------
    def _refresh(self, t: float) -> None:
        if self._grid_speed * (t - self._grid_time) <= self._slack:
            return
        pos = self.positions(t)
        cols = (pos[:, 0] // self._cell).astype(np.int64)
        rows = (pos[:, 1] // self._cell).astype(np.int64)
        keys = rows * self._ncols + cols
        order = np.argsort(keys, kind="stable")
        sorted_keys = keys[order]
        bounds = np.flatnonzero(np.diff(sorted_keys)) + 1
        starts = np.concatenate(([0], bounds))
        ends = np.concatenate((bounds, [self.n]))
        self._grid = {int(sorted_keys[s]): order[s:e] for s, e in zip(starts, ends, strict=True)}
        self._grid_time = t
        self._grid_speed = float(np.max(np.hypot(self._v[:, 0], self._v[:, 1]))) if self.n else 0.0
        self.rebuilds += 1

    def _candidates(self, x: float, y: float) -> np.ndarray:
        c, r = int(x // self._cell), int(y // self._cell)
        grid, ncols = self._grid, self._ncols
        parts = []
        for rr in (r - 1, r, r + 1):
            base = rr * ncols
            for cc in (c - 1, c, c + 1):
                cell = grid.get(base + cc)
                if cell is not None:
                    parts.append(cell)
        if not parts:
            return np.empty(0, dtype=np.int64)
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def within(self, i: int, t: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Ids (sorted) and relative positions of robots within ``radius`` of robot ``i``.

        ``radius`` must not exceed the ``cell_range`` the world was built with.
        """
        if radius > self._range:
            raise ValueError(f"query radius {radius} exceeds the indexed range {self._range}")
        self._refresh(t)
        x, y = self.position(i, t)
        cand = self._candidates(x, y)
        if len(cand) == 0:
            return cand, np.empty((0, 2))
        rel = self.positions(t, cand) - (x, y)
        d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
        keep = (d2 <= radius * radius) & (cand != i)
        ids, rel = cand[keep], rel[keep]
        order = np.argsort(ids)
        return ids[order], rel[order]

    def walls_near(self, i: int, t: float, radius: float) -> tuple[Wall, ...]:
        """Walls within ``radius`` of robot ``i``, as inward normals and distances."""
        x, y = self.position(i, t)
        walls = []
        for nx, ny, d in (
            (1.0, 0.0, x),
            (-1.0, 0.0, self.width - x),
            (0.0, 1.0, y),
            (0.0, -1.0, self.height - y),
        ):
            if d <= radius:
                walls.append(Wall(nx, ny, d))
        return tuple(walls)
