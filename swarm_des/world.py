"""The arena: exact piecewise-linear motion, wall reflection, spatial index, sensing.

Each robot moves as ``p(t) = fold(p0 + v (t - t0))`` where ``fold`` reflects the unbounded
straight line into the arena ``[0, w] x [0, h]``, which is exactly specular reflection at
the walls. Positions are therefore exact at any event time with no global tick and no
wall-hit events; a velocity change re-bases ``(t0, p0, v)``.

Neighbour queries use two uniform grids whose cells are larger than the range. Robots at
rest sit in a *static* grid at their exact positions, moved in and out as they stop and
start; robots in motion sit in a *mover* grid, rebuilt from the movers only when one may
have moved farther than the slack since it was built. A query costs O(robots nearby), a
rebuild O(movers). The static part of a resting robot's answer is kept until a robot
enters or leaves one of the nine cells around it: a settled group then pays for its
movers only. Both grids also keep, for every cell, how many of their robots sit in the
nine cells around it, so a query with nobody else nearby (a sparse swarm's usual beacon)
costs two array reads.
"""

from __future__ import annotations

import math
from array import array
from bisect import bisect_left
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


def _count_near(near: array, key: int, offsets: tuple[int, ...], mask: int, step: int) -> None:
    """Add ``step`` to the nine-cell counts of the cells around ``key``."""
    for off in offsets:
        near[(key + off) & mask] += step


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


def _fold_scalar(u: float, size: float) -> float:
    if 0.0 <= u <= size:
        return u
    m = u % (2.0 * size)
    return 2.0 * size - m if m > size else m


_UNLISTED = -(2**62)  # no cell: the robot is not in the movers' index
_FEW_MOVERS = 128  # below this many movers a grid rebuild is cheaper in plain Python


def _scan_static(
    out: list[tuple[int, float, float, float]],
    members: list[int],
    x0: array,
    y0: array,
    x: float,
    y: float,
    radius: float,
    i: int,
) -> None:
    """Append the robots at rest of one cell within ``radius`` of ``(x, y)`` (not ``i``)."""
    r2 = radius * radius
    for j in members:
        dx = x0[j] - x
        if dx > radius or dx < -radius:
            continue
        dy = y0[j] - y
        d2 = dx * dx + dy * dy
        if d2 <= r2 and j != i:
            out.append((j, dx, dy, math.sqrt(d2)))


class World:
    """Kinematics and spatial queries of ``n`` point robots in a rectangular arena.

    The per-robot state is kept in plain Python lists: neighbour queries touch a few
    dozen robots each, and scalar arithmetic on lists beats numpy's per-call overhead
    there by a factor of two or more (see ``bench/kernel.py``). Whole-swarm operations
    (:meth:`positions`, index rebuilds) are vectorised.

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
        self._x0 = array("d", pos[:, 0].tolist())
        self._y0 = array("d", pos[:, 1].tolist())
        self._t0 = array("d", bytes(8 * self.n))
        self._vx = array("d", bytes(8 * self.n))
        self._vy = array("d", bytes(8 * self.n))
        # Flags kept as bytes (cheap to set per velocity change on the hot path) with
        # numpy views for the vectorised readers (CommGraph).
        self._moving_b = bytearray(self.n)
        self._moving = np.frombuffer(self._moving_b, dtype=bool)
        self._range = float(cell_range)
        self._slack = 0.1 * self._range
        self._cell = self._range + 2.0 * self._slack
        # The movers' grid, as of ``_grid_time``: their cell keys sorted, and their ids in
        # that order (a rebuild is then a few whole-array operations, with no Python list
        # per cell; a query finds a row's three cells by bisection). Robots that started
        # moving since are in ``_extra`` by the cell they started in; robots that stopped
        # since stay listed and are skipped (they are in the static grid).
        self._gkeys: list[int] = []
        self._gids: list[int] = []
        self._indexed = bytes(self.n)  # listed in ``_gids``
        self._extra: dict[int, list[int]] = {}
        self._grid_time = -math.inf
        self._grid_speed = 0.0  # fastest speed any robot has had since the grid was built
        self._ncols = max(1, int(math.ceil(self.width / self._cell)) + 1)
        self.rebuilds = 0
        self._moved_b = bytearray(self.n)
        self.moved_since: np.ndarray = np.frombuffer(self._moved_b, dtype=bool)
        # While no robot moves, neighbourhoods cannot change: queries are memoised until
        # the next velocity change or teleport (the ``epoch``). Static networks then cost
        # O(fan-out) per broadcast instead of a grid search.
        self._moving_count = 0
        self._epoch = 0
        self._memo: dict[tuple[int, float], list[tuple[int, float, float, float]]] = {}
        self._memo_epoch = 0
        self._placed = 0  # teleports so far: they move robots without a velocity
        self._last: list[tuple[float, float, int, list[tuple[int, float, float, float]]] | None]
        self._last = [None] * self.n
        # Robots at rest, by the cell of their exact position, and for each cell the newest
        # change stamp of the nine cells around it (a robot stopped, started or was placed
        # there): a cached static answer is good while its cell's stamp is not newer.
        self._sgrid: dict[int, list[int]] = {}
        self._scell = [0] * self.n
        self._bstamp: dict[int, int] = {}
        self._stamp = 0
        self._scache: list[tuple[float, float, float, int, list] | None] = [None] * self.n
        # How many entries each grid holds in the nine cells around a cell, static grid
        # and movers' (listed and ``_extra``) apart: a query whose nine cells hold nobody
        # but the querier is answered without scanning them (in a sparse swarm most
        # beacons of a moving robot reach nobody).  A cell's count sits at its key modulo
        # a power of two: as long as the arena's keys span no more (up to 4M cells) the
        # counts are exact; past that, cells far apart share a count, which only ever
        # overcounts, and an overcount merely sends a query to the full scan.
        ncols = self._ncols
        self._offsets = tuple(r + c for r in (-ncols, 0, ncols) for c in (-1, 0, 1))
        span = (int(self.height // self._cell) + 3) * ncols + 2  # rows -1 .. last + 1
        size = 1 << min(max(span - 1, 1).bit_length(), 22)
        self._nmask = size - 1
        self._snear = array("i", bytes(4 * size))
        self._mnear = array("i", bytes(4 * size))
        self._mnear_np = np.frombuffer(self._mnear, dtype=np.int32)  # (same memory)
        # The cell each mover is counted at in ``_mnear`` (listed or in ``_extra``), or
        # ``_UNLISTED``: a rebuild recounts only the robots whose cell changed.
        self._ncell = np.full(self.n, _UNLISTED, dtype=np.int64)
        for i in range(self.n):
            self._static_add(i, self._x0[i], self._y0[i])

    def _cell_key(self, x: float, y: float) -> int:
        return int(y // self._cell) * self._ncols + int(x // self._cell)

    def _static_add(self, i: int, x: float, y: float) -> None:
        key = self._cell_key(x, y)
        self._scell[i] = key
        self._sgrid.setdefault(key, []).append(i)
        self._touch(key)
        _count_near(self._snear, key, self._offsets, self._nmask, 1)

    def _static_remove(self, i: int) -> None:
        key = self._scell[i]
        cell = self._sgrid[key]
        cell.remove(i)
        if not cell:
            del self._sgrid[key]
        self._touch(key)
        _count_near(self._snear, key, self._offsets, self._nmask, -1)

    def _touch(self, key: int) -> None:
        """Stamp a change of the static cell ``key`` on the nine blocks that contain it."""
        self._stamp = stamp = self._stamp + 1
        stamps, ncols = self._bstamp, self._ncols
        for row in (key - ncols, key, key + ncols):
            stamps[row - 1] = stamps[row] = stamps[row + 1] = stamp

    @property
    def moving(self) -> np.ndarray:
        """Boolean mask of the robots with a non-zero velocity."""
        return self._moving

    # -- kinematics --------------------------------------------------------------------
    def position(self, i: int, t: float) -> tuple[float, float]:
        """Exact position of robot ``i`` at time ``t``."""
        if self._vx[i] == 0.0 and self._vy[i] == 0.0:
            return self._x0[i], self._y0[i]  # at rest: no fold needed
        dt = t - self._t0[i]
        return (
            _fold_scalar(self._x0[i] + self._vx[i] * dt, self.width),
            _fold_scalar(self._y0[i] + self._vy[i] * dt, self.height),
        )

    def positions(self, t: float, idx: np.ndarray | None = None) -> np.ndarray:
        """Exact positions at time ``t`` of all robots, or of the robots ``idx``."""
        x0, y0 = np.frombuffer(self._x0), np.frombuffer(self._y0)
        t0, vx, vy = np.frombuffer(self._t0), np.frombuffer(self._vx), np.frombuffer(self._vy)
        if idx is not None:
            x0, y0, t0, vx, vy = x0[idx], y0[idx], t0[idx], vx[idx], vy[idx]
        dt = t - t0
        x, _ = _fold(x0 + vx * dt, self.width)
        y, _ = _fold(y0 + vy * dt, self.height)
        return np.column_stack((x, y))

    def velocity(self, i: int, t: float) -> tuple[float, float]:
        """Actual velocity of robot ``i`` at ``t`` (its sign flipped by past reflections)."""
        vx, vy = self._vx[i], self._vy[i]
        if vx == 0.0 and vy == 0.0:
            return 0.0, 0.0
        dt = t - self._t0[i]
        _, sx = _fold1(self._x0[i] + vx * dt, self.width)
        _, sy = _fold1(self._y0[i] + vy * dt, self.height)
        return vx * sx, vy * sy

    def set_velocity(self, i: int, t: float, vx: float, vy: float) -> None:
        """Re-base robot ``i`` at time ``t`` and give it velocity ``(vx, vy)`` (clipped)."""
        if vx == 0.0 and vy == 0.0 and not self._moving_b[i]:
            # Already at rest (settled members re-assert it every poll): its position, the
            # grids, the caches and the link graph's view of it all stay as they are; a
            # robot at rest has no use for its time base.
            return
        speed = math.hypot(vx, vy)
        if speed > self.max_speed:
            scale = self.max_speed / speed
            vx, vy, speed = vx * scale, vy * scale, self.max_speed
        x, y = self.position(i, t)
        self._x0[i], self._y0[i], self._t0[i] = x, y, t
        self._vx[i], self._vy[i] = vx, vy
        now_moving = speed > 0.0
        if now_moving != self._moving_b[i]:
            self._moving_count += 1 if now_moving else -1
            self._moving_b[i] = now_moving
            if now_moving:  # from the static grid into the movers' at its cell of now
                self._static_remove(i)
                self._mover_add(i, x, y)
            else:
                self._mover_remove(i)
                self._static_add(i, x, y)
        self._epoch += 1
        self._moved_b[i] = 1
        if speed > self._grid_speed:
            self._grid_speed = speed

    def teleport(self, i: int, t: float, x: float, y: float) -> None:
        """Place robot ``i`` at ``(x, y)`` at time ``t`` (used by scenario set-up only)."""
        if not (0.0 <= x <= self.width and 0.0 <= y <= self.height):
            raise ValueError(f"robot {i}: position ({x}, {y}) is outside the arena")
        if not self._moving_b[i]:
            self._static_remove(i)
            self._static_add(i, float(x), float(y))
        self._x0[i], self._y0[i], self._t0[i] = float(x), float(y), t
        self._grid_time = -math.inf
        self._epoch += 1
        self._placed += 1
        self._moved_b[i] = 1

    # -- spatial index -----------------------------------------------------------------
    def _mover_add(self, i: int, x: float, y: float) -> None:
        """Index a robot that started moving.

        One still listed from the last rebuild needs nothing: it has moved at most
        ``_grid_speed`` times the time since, which is within the slack, so its listed
        cell still serves.
        """
        if self._indexed[i]:
            return
        key = self._cell_key(x, y)
        self._ncell[i] = key
        self._extra.setdefault(key, []).append(i)
        _count_near(self._mnear, key, self._offsets, self._nmask, 1)

    def _mover_remove(self, i: int) -> None:
        """Drop a robot that stopped from the movers' index (listed ones are skipped)."""
        if self._indexed[i]:
            return
        key = int(self._ncell[i])
        cell = self._extra.get(key)
        if cell is not None and i in cell:
            cell.remove(i)
            if not cell:
                del self._extra[key]
            _count_near(self._mnear, key, self._offsets, self._nmask, -1)
            self._ncell[i] = _UNLISTED

    def _refresh(self, t: float) -> None:
        """Rebuild the movers' grid once a mover may have left its cell's slack."""
        if self._grid_speed * (t - self._grid_time) <= self._slack:
            return
        movers = np.flatnonzero(self._moving)
        speed = 0.0
        keys: list[int] = []
        ids: list[int] = []
        cells = np.full(self.n, _UNLISTED, dtype=np.int64)  # each mover's listed cell
        if 0 < len(movers) <= _FEW_MOVERS:
            keys, ids, speed = self._cells_of(movers.tolist(), t)
            cells[ids] = keys
        elif len(movers):
            vx, vy = np.frombuffer(self._vx)[movers], np.frombuffer(self._vy)[movers]
            dt = t - np.frombuffer(self._t0)[movers]
            w2, h2 = 2.0 * self.width, 2.0 * self.height
            # Cells only: the reflection fold as ``size - |size - (u mod 2 size)|``, which
            # may differ from :meth:`positions` in the last bit; the slack absorbs that.
            x = self.width - np.abs(
                self.width - np.mod(np.frombuffer(self._x0)[movers] + vx * dt, w2)
            )
            y = self.height - np.abs(
                self.height - np.mod(np.frombuffer(self._y0)[movers] + vy * dt, h2)
            )
            inv = 1.0 / self._cell
            cell_keys = (y * inv).astype(np.int64) * self._ncols + (x * inv).astype(np.int64)
            cells[movers] = cell_keys
            order = np.argsort(cell_keys, kind="stable")
            keys = cell_keys[order].tolist()
            ids = movers[order].tolist()
            speed = math.sqrt(float((vx * vx + vy * vy).max()))
        self._recount_movers(cells)
        self._gkeys, self._gids = keys, ids
        self._indexed = bytes(self._moving_b)
        self._extra = {}
        self._grid_time = t
        self._grid_speed = speed
        self.rebuilds += 1

    def _recount_movers(self, cells: np.ndarray) -> None:
        """Move the nine-cell counts of the movers whose listed cell changed in a rebuild
        (a mover crosses a cell boundary only every few rebuilds) to ``cells``."""
        changed = np.flatnonzero(cells != self._ncell)
        if len(changed):
            offsets = np.array(self._offsets)
            was, now = self._ncell[changed], cells[changed]
            was, now = was[was != _UNLISTED], now[now != _UNLISTED]
            np.subtract.at(self._mnear_np, (was[:, None] + offsets).ravel() & self._nmask, 1)
            np.add.at(self._mnear_np, (now[:, None] + offsets).ravel() & self._nmask, 1)
        self._ncell = cells

    def _cells_of(self, movers: list[int], t: float) -> tuple[list[int], list[int], float]:
        """:meth:`_refresh`'s sorted cell keys, ids and top speed for a few movers, in plain
        Python (numpy's per-call overhead dominates below about a hundred)."""
        x0, y0, t0, vx, vy = self._x0, self._y0, self._t0, self._vx, self._vy
        w, h, ncols = self.width, self.height, self._ncols
        inv = 1.0 / self._cell
        pairs = []
        top = 0.0
        for j in movers:
            vxj, vyj = vx[j], vy[j]
            dt = t - t0[j]
            x = _fold_scalar(x0[j] + vxj * dt, w)
            y = _fold_scalar(y0[j] + vyj * dt, h)
            pairs.append((int(y * inv) * ncols + int(x * inv), j))
            v2 = vxj * vxj + vyj * vyj
            if v2 > top:
                top = v2
        pairs.sort()
        return [p[0] for p in pairs], [p[1] for p in pairs], math.sqrt(top)

    def within(self, i: int, t: float, radius: float) -> list[tuple[int, float, float, float]]:
        """Robots within ``radius`` of robot ``i`` at ``t``, sorted by id.

        Returns
        -------
        list of (id, dx, dy, dist)
            Relative position (other minus self) and distance.

        ``radius`` must not exceed the ``cell_range`` the world was built with.
        """
        if self._moving_count == 0:
            if self._memo_epoch != self._epoch:
                self._memo.clear()
                self._memo_epoch = self._epoch
            key = (i, radius)
            found = self._memo.get(key)
            if found is None:
                found = self._memo[key] = self._search(i, t, radius)
            return found
        # Moving swarm: a robot often senses and broadcasts at the same instant; positions
        # at ``t`` do not change when velocities change at ``t``, so one search serves both.
        last = self._last[i]
        if last is not None and last[0] == t and last[1] == radius and last[2] == self._placed:
            return last[3]
        found = self._search(i, t, radius)
        self._last[i] = (t, radius, self._placed, found)
        return found

    def relative(
        self, i: int, j: int, t: float, radius: float
    ) -> tuple[float, float, float] | None:
        """Robot ``j`` relative to robot ``i`` at ``t`` as ``(dx, dy, dist)``, or None if it
        is farther than ``radius``: the entry :meth:`within` would list for it, the same
        floats, without a search."""
        # :meth:`position` of both, inlined (the reshaper asks twice per tick per robot)
        w, h = self.width, self.height
        x0, y0, t0, vx, vy = self._x0, self._y0, self._t0, self._vx, self._vy
        xi, yi, vxi, vyi = x0[i], y0[i], vx[i], vy[i]
        if vxi != 0.0 or vyi != 0.0:
            dt = t - t0[i]
            xi, yi = _fold_scalar(xi + vxi * dt, w), _fold_scalar(yi + vyi * dt, h)
        xj, yj, vxj, vyj = x0[j], y0[j], vx[j], vy[j]
        if vxj != 0.0 or vyj != 0.0:
            dt = t - t0[j]
            xj, yj = _fold_scalar(xj + vxj * dt, w), _fold_scalar(yj + vyj * dt, h)
        dx, dy = xj - xi, yj - yi
        d2 = dx * dx + dy * dy
        if d2 <= radius * radius and j != i:
            return dx, dy, math.sqrt(d2)
        return None

    def _search(self, i: int, t: float, radius: float) -> list[tuple[int, float, float, float]]:
        if radius > self._range:
            raise ValueError(f"query radius {radius} exceeds the indexed range {self._range}")
        if not self._grid_speed * (t - self._grid_time) <= self._slack:  # (NaN: never built)
            self._refresh(t)
        w, h, cell = self.width, self.height, self._cell
        x0, y0, t0, vx, vy = self._x0, self._y0, self._t0, self._vx, self._vy
        vxi, vyi = vx[i], vy[i]
        if vxi == 0.0 and vyi == 0.0:  # :meth:`position`, inlined
            x, y = x0[i], y0[i]
        else:
            dt = t - t0[i]
            x = x0[i] + vxi * dt
            if not 0.0 <= x <= w:
                x = _fold_scalar(x, w)
            y = y0[i] + vyi * dt
            if not 0.0 <= y <= h:
                y = _fold_scalar(y, h)
        c, r = int(x // cell), int(y // cell)
        ncols = self._ncols
        gkeys, gids, extra = self._gkeys, self._gids, self._extra
        key = r * ncols + c
        movers_near = self._mnear[key & self._nmask]
        if not self._moving_b[i]:
            out = cached = self._search_static(i, x, y, radius, key)
            if not movers_near:
                return out
            sgrid = None
        else:
            # A mover is listed once among the movers, within the slack of where it is, so
            # within one cell: a count of one is myself.
            static_near = self._snear[key & self._nmask]
            if movers_near == 1:  # no other mover: nobody, or the static cells alone
                if not static_near:
                    return []
                out = self._scan_cells(i, x, y, radius, key)
                out.sort()
                return out
            # A mover's static answer is not cached: both grids are read in one pass over
            # the rows.
            out = []
            cached = None
            sgrid = self._sgrid if static_near else None
        n_found = len(out)
        r2 = radius * radius
        moving = self._moving_b
        for row in (r - 1, r, r + 1):
            first = row * ncols + c - 1  # the row's three cells are consecutive keys
            if sgrid is not None:
                for key in (first, first + 1, first + 2):
                    members = sgrid.get(key)
                    if members is not None:
                        _scan_static(out, members, x0, y0, x, y, radius, i)
            lo = bisect_left(gkeys, first)
            hi = bisect_left(gkeys, first + 3, lo)
            cand = gids[lo:hi]
            if extra:
                for key in (first, first + 1, first + 2):
                    members = extra.get(key)
                    if members is not None:
                        cand += members
            for j in cand:
                if j == i or not moving[j]:
                    continue  # myself, or stopped since the rebuild (the static grid has it)
                dt = t - t0[j]
                dx = x0[j] + vx[j] * dt
                if not 0.0 <= dx <= w:
                    dx = _fold_scalar(dx, w)
                dx -= x
                if dx > radius or dx < -radius:
                    continue
                dy = y0[j] + vy[j] * dt
                if not 0.0 <= dy <= h:
                    dy = _fold_scalar(dy, h)
                dy -= y
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    if out is cached:  # copied only when a mover joins the cached answer
                        out = list(cached)
                    out.append((j, dx, dy, math.sqrt(d2)))
        if len(out) > n_found or (sgrid is not None and len(out) > 1):
            out.sort()
        return out

    def _search_static(
        self, i: int, x: float, y: float, radius: float, key: int
    ) -> list[tuple[int, float, float, float]]:
        """Robots at rest within ``radius`` of resting robot ``i`` at ``(x, y)`` in cell ``key``.

        Sorted by id.  The answer is cached with the stamp it was computed at; it stays
        good until a robot stops, starts or is placed in one of the nine cells (the
        returned list is shared: callers must not change it).  The arithmetic is the
        moving case's with zero velocity, so the floats are the same.
        """
        hit = self._scache[i]
        if (
            hit is not None
            and hit[0] == radius
            and hit[1] == x
            and hit[2] == y
            and self._bstamp.get(key, 0) <= hit[3]
        ):
            return hit[4]
        out = self._scan_cells(i, x, y, radius, key)
        out.sort()
        self._scache[i] = (radius, x, y, self._stamp, out)
        return out

    def _scan_cells(
        self, i: int, x: float, y: float, radius: float, key: int
    ) -> list[tuple[int, float, float, float]]:
        """Robots at rest within ``radius`` of ``(x, y)`` in the nine cells around ``key``
        (not ``i``), unsorted."""
        grid, ncols = self._sgrid, self._ncols
        x0, y0 = self._x0, self._y0
        out: list[tuple[int, float, float, float]] = []
        for row in (key - ncols, key, key + ncols):
            for k in (row - 1, row, row + 1):
                members = grid.get(k)
                if members is not None:
                    _scan_static(out, members, x0, y0, x, y, radius, i)
        return out

    def walls_near(self, i: int, t: float, radius: float) -> tuple[Wall, ...]:
        """Walls within ``radius`` of robot ``i``, as inward normals and distances."""
        x, y = self.position(i, t)
        east, north = self.width - x, self.height - y
        if x > radius and y > radius and east > radius and north > radius:
            return ()  # the usual answer, without building the candidates
        walls = []
        for nx, ny, d in (
            (1.0, 0.0, x),
            (-1.0, 0.0, east),
            (0.0, 1.0, y),
            (0.0, -1.0, north),
        ):
            if d <= radius:
                walls.append(Wall(nx, ny, d))
        return tuple(walls)
