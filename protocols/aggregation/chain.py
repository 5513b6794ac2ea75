"""Line and loop formations by merging, on the aggregation FSM.

They follow the reference's line_formation_2.py and loop_formation.py.
A chain member keeps two key neighbours, ``left`` and ``right`` (-1 for a line's end).  A
line's left is its low end; a loop is walked counter-clockwise to the right, as in the reference.

* **Founding.** A pair is a line ``F - P`` or a two-robot loop (``left = right = partner``:
  then every insertion changes one field on each side, and the reference's pair -> triangle
  -> loop progression is just the first two insertions).
* **Slots.** Slot ``(x, x.right)`` is owned by ``x``; a line's low end also owns its hanging
  slot ``(-1, x)``.  The owner arbitrates: one claim at a time, with a time-out (the
  reference's competing mechanism for line ends; concurrent claims on a slot go in turn).
* **Merging.** A free robot picks, among the open slots it can sense, the one whose
  destination is closest (line: the midpoint of the slot, or ``D`` beyond an end; loop: the
  outer apex ``des_solver``), asks its owner, moves there and sends ``Insert``.  Its two new
  neighbours update their keys on the ``Insert`` or, if that was lost, on its beacon: a
  neighbour whose slot ``(a, b)`` a beacon claims takes the sender in (idempotent, and stale
  beacons cannot undo a later insertion).
* **Shape keeping.** Line robots keep spacing ``D`` to their neighbours with a weaker
  straightening term (a 30-robot line is longer than the arena, so it must bend); loop robots
  aim at ``des_solver(left, right)`` and keep away from non-key members, as in the reference.
* **Broken links.** A key neighbour unseen for ``lost_after`` breaks the chain: the group
  disbands (flood with ``winner = BROKEN``), even when dominant.
"""

from __future__ import annotations

import math

import numpy as np

from protocols import rules
from protocols.aggregation.messages import (
    ACTIVE,
    CHAIN,
    DORMANT,
    MEMBER,
    Beacon,
    Insert,
    JoinAck,
    JoinReq,
    slot_bit,
)
from protocols.aggregation.protocol import BROKEN, AggregationParams, AggregationProtocol
from protocols.base import Context

__all__ = ["ChainAggregation"]

_RIGHT_SLOT = 0  # JoinReq.side: the owner's slot (owner, owner.right)
_LEFT_END = 1  # JoinReq.side: a line's hanging low end (-1, owner)


class ChainAggregation(AggregationProtocol):
    """Aggregation into one line or one loop (``params.formation`` is "line" or "loop")."""

    def __init__(self, params: AggregationParams, *, seed: bool = False) -> None:
        super().__init__(params, seed=seed)
        self.loop = params.formation == "loop"
        self.cl = -1  # left key neighbour
        self.cr = -1  # right key neighbour
        self.claims: dict[int, tuple[int, float]] = {}  # side -> (merger, time)
        self.key_seen: dict[int, float] = {}
        self.key_k: dict[int, int] = {}  # the slot a key neighbour holds, when known
        self.key_since: dict[int, float] = {}  # when each key neighbour became one
        self.slot_dir: np.ndarray | None = None  # remembered direction of a hanging slot
        self.merge_since = 0.0
        self.gain = 2.0 / params.spacing  # proportional gains, per second, capped by speed

    # ---- state --------------------------------------------------------------------------
    def _leave_group(self, ctx: Context) -> None:
        super()._leave_group(ctx)
        self.cl = self.cr = -1
        self.claims.clear()
        self.key_seen.clear()
        self.key_k.clear()
        self.key_since.clear()
        self.slot_dir = None

    def _set_keys(self, ctx: Context, left: int, right: int) -> None:
        self.cl, self.cr = left, right
        now = ctx.now
        self.key_seen = {j: now for j in (left, right) if j >= 0}
        self.key_since = {j: self.key_since.get(j, now) for j in (left, right) if j >= 0}
        if self.state == CHAIN:
            self._update_links(ctx, [j for j in (left, right) if j >= 0])

    def _become_chain(self, ctx: Context, left: int, right: int) -> None:
        ctx.record("chain_insert", left=left, right=right)
        self.state = CHAIN
        self.chain |= slot_bit(ctx.id, self.k, ctx.config.robots)
        ctx.set_state("loop" if self.loop else "line")
        self._set_keys(ctx, left, right)

    def _stage_complete(self, size: int, n: int) -> bool:
        live_chain = (self.chain & ~self.left).bit_count()
        return self.state == CHAIN and live_chain == self._expected(n)

    # ---- beacons ------------------------------------------------------------------------
    def _beacon_msg(self) -> Beacon:
        if self.state == CHAIN:
            return Beacon(
                self.state, self.seed, self.k, self.group_info(), self.cl, self.cr, self._open()
            )
        if self.state == MEMBER:
            return Beacon(self.state, self.seed, self.k, self.group_info(), self.cl, self.cr)
        return super()._beacon_msg()

    def _open(self) -> int:
        bits = 0
        if self._claim_free(_RIGHT_SLOT):
            bits |= 1
        if not self.loop and self.cl < 0 and self._claim_free(_LEFT_END):
            bits |= 2
        return bits

    def _claim_free(self, side: int) -> bool:
        c = self.claims.get(side)
        return c is None or self._now - c[1] > self.p.merge_timeout

    _now = 0.0

    def _member_hears(self, ctx: Context, s: int, b: Beacon) -> None:
        super()._member_hears(ctx, s, b)
        if self.state == CHAIN and b.state == CHAIN and b.group is not None:
            if b.group.gid == self.gid:
                self._adopt_neighbour(ctx, s, b.left, b.right, b.k)
        if s in self.key_seen:
            self.key_seen[s] = ctx.now
            if self.state == CHAIN and self._left_me(s, b):
                ctx.record("chain_broken", gid=self.gid, lost=s)
                self._disband(ctx, BROKEN, 0)

    def _left_me(self, s: int, b: Beacon) -> bool:
        """Whether key neighbour ``s``'s beacon says it is no longer in my group.

        A beacon older than the neighbour's slot (a join or pair request still in flight
        when it was sent) proves nothing: only a newer slot, or the same slot outside any
        request, does (act on fresh information only).
        """
        if b.group is not None and b.group.gid == self.gid:
            return False
        k = self.key_k.get(s, -1)
        return b.k > k or (b.k == k and b.state in (ACTIVE, DORMANT))

    def _adopt_neighbour(self, ctx: Context, m: int, left: int, right: int, k: int) -> None:
        """Take ``m`` in if it claims to sit in my slot (beacon or Insert; idempotent)."""
        me = ctx.id
        changed = False
        if left == me and right == self.cr and m != self.cr and (right >= 0 or not self.loop):
            self.cr = m
            self.claims.pop(_RIGHT_SLOT, None)
            changed = True
        if right == me and left == self.cl and m != self.cl:
            if left < 0:
                self.claims.pop(_LEFT_END, None)
            self.cl = m
            changed = True
        if changed:
            ctx.record("chain_adopt", merger=m, left=self.cl, right=self.cr)
            self._set_keys(ctx, self.cl, self.cr)
            self.key_k[m] = k

    def _on_insert(self, ctx: Context, s: int, m: Insert) -> None:
        if self.state == CHAIN and m.gid == self.gid:
            self.joined |= slot_bit(s, m.k, ctx.config.robots)
            self.chain |= slot_bit(s, m.k, ctx.config.robots)
            self._adopt_neighbour(ctx, s, m.left, m.right, m.k)

    # ---- founding -----------------------------------------------------------------------
    def _on_founded(self, ctx: Context, partner: int) -> None:
        self.chain = self.joined  # both founders are in the chain from the start
        if self.loop:
            self._become_chain(ctx, partner, partner)
        else:
            self._become_chain(ctx, -1, partner)
        self.key_k[partner] = self.partner_k

    def _on_paired(self, ctx: Context, founder: int) -> None:
        if self.loop:
            self._become_chain(ctx, founder, founder)
        else:
            self._become_chain(ctx, founder, -1)
        n = ctx.config.robots
        self.key_k[founder] = max(
            (k for k in range(64) if self.joined & slot_bit(founder, k, n)), default=-1
        )

    # ---- joining ------------------------------------------------------------------------
    def _choose_join(self, ctx: Context, gid: int, members: list) -> tuple[int, int] | None:
        """The open slot of ``gid`` whose destination is closest to me, if any."""
        sensed = {nb.id: np.array((nb.dx, nb.dy)) for nb in ctx.sense()}
        best: tuple[float, int, int, np.ndarray | None] | None = None
        for _dist, x, b in members:
            if b.state != CHAIN or not b.open_:
                continue
            px = sensed[x]
            for side in (_RIGHT_SLOT, _LEFT_END):
                if not b.open_ & (1 << side):
                    continue
                dest, u = self._slot_destination(px, b, side, sensed)
                if dest is None:
                    continue
                d = float(np.hypot(*dest))
                if best is None or (d, x, side) < best[:3]:
                    best = (d, x, side, u)
        if best is None:
            return None
        self.slot_dir = best[3]
        return best[1], best[2]

    def _slot_destination(
        self, px: np.ndarray, b: Beacon, side: int, sensed: dict[int, np.ndarray]
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Destination (relative to me) of a slot, and the hanging direction if any."""
        D = self.p.spacing
        if side == _LEFT_END:
            if b.right not in sensed:
                return None, None
            u = rules.unit(px - sensed[b.right])
            return px + D * u, u
        if b.right < 0:  # a line's hanging high end
            if b.left not in sensed:
                return None, None
            u = rules.unit(px - sensed[b.left])
            return px + D * u, u
        if b.right not in sensed:
            return None, None
        pr = sensed[b.right]
        if self.loop:
            return rules.des_solver(px, pr, D), None
        if float(np.hypot(*(px - pr))) < 0.7 * D:  # merge_min_dist: no room in this gap
            return None, None
        return 0.5 * (px + pr), None

    def _accept_join(self, ctx: Context, s: int, m: JoinReq) -> tuple[int, int] | None:
        self._now = ctx.now
        if self.state != CHAIN:
            return None
        if m.side == _LEFT_END:
            if self.loop or self.cl >= 0 or not self._claim_free(_LEFT_END):
                return None
            self.claims[_LEFT_END] = (s, ctx.now)
            return (-1, ctx.id)
        if not self._claim_free(_RIGHT_SLOT):
            return None
        self.claims[_RIGHT_SLOT] = (s, ctx.now)
        return (ctx.id, self.cr)

    def _on_joined(self, ctx: Context, host: int, m: JoinAck) -> None:
        self.cl, self.cr = m.left, m.right
        self.key_seen = {j: ctx.now for j in (m.left, m.right) if j >= 0}
        self.merge_since = ctx.now

    # ---- members ------------------------------------------------------------------------
    def _group_neighbours(self, ctx: Context) -> list:
        keys = (self.cl, self.cr)
        return [nb for nb in ctx.sense() if nb.id in keys]

    def _member_motion(self, ctx: Context, loc: list) -> float:
        self._now = ctx.now
        now = ctx.now
        for nb in loc:
            self.key_seen[nb.id] = now
        rel = {nb.id: np.array((nb.dx, nb.dy)) for nb in loc}
        if self.state == MEMBER:
            return self._merge_step(ctx, rel)
        for j, t in self.key_seen.items():
            heard = self.table.get(j)
            last = max(heard[0] if heard is not None else -math.inf, self.key_since.get(j, now))
            silent = now - last > self.p.silent_after  # sensed but mute: crashed
            if silent and j in rel:
                self.mute |= 1 << j
            if (j not in rel and now - t > self.p.lost_after) or silent:
                ctx.record("chain_broken", gid=self.gid, lost=j)
                self._disband(ctx, BROKEN, 0)
                return 0.0
        if self.loop:
            v = self._loop_velocity(ctx, rel)
        else:
            v = self._line_velocity(rel)
        return self._drive(ctx, v)

    def _drive(self, ctx: Context, v: np.ndarray) -> float:
        speed = float(np.hypot(v[0], v[1]))
        if speed < 0.01:
            ctx.set_velocity(0.0, 0.0)
            return self.p.settled_poll
        cap = ctx.config.speed
        if speed > cap:
            v = v * (cap / speed)
        ctx.set_velocity(float(v[0]), float(v[1]))
        return self.p.moving_poll

    def _merge_step(self, ctx: Context, rel: dict[int, np.ndarray]) -> float:
        """Move to the slot; on arrival, insert."""
        if ctx.now - self.merge_since > self.p.merge_timeout:
            self._abandon(ctx)
            return 0.0
        dest = self._merge_destination(rel)
        if dest is None:  # a slot robot is out of sight: wait (the time-out bounds it)
            ctx.set_velocity(0.0, 0.0)
            return 0.0
        d = float(np.hypot(dest[0], dest[1]))
        if d < self.p.tolerance:
            ctx.set_velocity(0.0, 0.0)
            msg = Insert(self.gid, self.cl, self.cr, self.k)
            for j in sorted({self.cl, self.cr}):
                if j >= 0:
                    ctx.send(j, msg)
            self._become_chain(ctx, self.cl, self.cr)
            return self.p.moving_poll
        v = rules.seek_velocity(dest, ctx.config.speed, 0.5 / ctx.config.control_period)
        ctx.set_velocity(float(v[0]), float(v[1]))
        return 0.0

    def _merge_destination(self, rel: dict[int, np.ndarray]) -> np.ndarray | None:
        D = self.p.spacing
        a, b = self.cl, self.cr
        if a >= 0 and b >= 0:
            if a not in rel or b not in rel:
                return None
            if self.loop:
                return rules.des_solver(rel[a], rel[b], D)
            return 0.5 * (rel[a] + rel[b])
        end = a if a >= 0 else b
        if end not in rel or self.slot_dir is None:
            return None
        return rel[end] + D * self.slot_dir

    def _abandon(self, ctx: Context) -> None:
        ctx.record("merge_abandoned", gid=self.gid)
        self.dead[self.gid] = ctx.now
        self._leave_group(ctx)
        self._become_active(ctx)

    def _line_velocity(self, rel: dict[int, np.ndarray]) -> np.ndarray:
        D = self.p.spacing
        keys = [j for j in (self.cl, self.cr) if j >= 0]
        seen = [rel[j] for j in keys if j in rel]
        if not seen:
            return np.zeros(2)
        v = np.zeros(2)
        for r in seen:
            d = float(np.hypot(r[0], r[1]))
            if d > 0:
                v += (d - D) * r / d
        if len(seen) == 2:  # straighten, more weakly than the springs keep the spacing
            v += 0.1 * 0.5 * (seen[0] + seen[1])
        return self.gain * 0.5 * v

    def _loop_velocity(self, ctx: Context, rel: dict[int, np.ndarray]) -> np.ndarray:
        D = self.p.spacing
        a, b = self.cl, self.cr
        if a not in rel or b not in rel:
            return np.zeros(2)
        if a == b:  # two-robot loop: a spring to distance D
            r = rel[a]
            d = float(np.hypot(r[0], r[1]))
            return self.gain * 0.5 * (d - D) * r / d if d > 0 else np.zeros(2)
        v = self.gain * 0.5 * rules.des_solver(rel[a], rel[b], D)
        near = self._closest_non_key(ctx)
        if near is not None:  # keep off members that are not my neighbours (as in the reference)
            speed = float(np.hypot(v[0], v[1]))
            v = -rules.unit(near) * max(speed, 0.2)
        return v

    def _closest_non_key(self, ctx: Context) -> np.ndarray | None:
        fresh = ctx.now - self.p.beacon_stale
        best = None
        for nb in ctx.sense():
            if nb.id in (self.cl, self.cr) or nb.dist > 0.7 * self.p.spacing:
                continue
            e = self.table.get(nb.id)
            if e is None or e[0] < fresh or e[1].group is None or e[1].group.gid != self.gid:
                continue
            if e[1].state != CHAIN:
                continue
            if best is None or nb.dist < best[0]:
                best = (nb.dist, np.array((nb.dx, nb.dy)))
        return None if best is None else best[1]

    def _leave_heading(self, ctx: Context) -> float | None:
        """Loop members leave outward, as in the reference: ``rot90ccw(p_left - p_right)``."""
        if not self.loop or self.cl < 0 or self.cl == self.cr:
            return None
        rel = {nb.id: (nb.dx, nb.dy) for nb in ctx.sense()}
        if self.cl not in rel or self.cr not in rel:
            return None
        out = rules.rot90ccw(np.subtract(rel[self.cl], rel[self.cr]))
        if not np.any(out):
            return None
        return math.atan2(out[1], out[0])
