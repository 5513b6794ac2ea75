"""Free robots of the aggregation FSM: looking for a group, pairing and join handshakes.

A mixin of :class:`~protocols.aggregation.protocol.AggregationProtocol`, with handshakes in
place of the reference's instantaneous transitions: a free robot joins the closest member of
the largest group it hears, else asks its closest free neighbour to pair (only pairs with a
seed may found a group).  Every request carries the
requester's fresh join slot ``k``, so an answer to an older request is recognised and
cancelled with ``Leave``, and requests time out.
"""

from __future__ import annotations

import math
from typing import Any

from protocols.aggregation.messages import (
    ACTIVE,
    CHAIN,
    JOINING,
    MEMBER,
    PAIRING,
    STATE_LABELS,
    Beacon,
    Disband,
    JoinAck,
    JoinNack,
    JoinReq,
    Leave,
    PairAck,
    PairNack,
    PairReq,
    make_gid,
    slot_bit,
)
from protocols.base import Context

__all__ = ["HandshakeMixin"]

_IN_GROUP = (MEMBER, CHAIN)


class HandshakeMixin:
    """Free-robot decisions and the pairing / join handshakes (state lives in the protocol)."""

    p: Any
    state: int

    # ---- free robots ---------------------------------------------------------------------
    def _become_active(self, ctx: Context) -> None:
        self.state = ACTIVE
        self.pending = -1
        self.pending_gid = -1
        ctx.cancel_timer("handshake")
        ctx.pause_ticks()
        ctx.set_state(STATE_LABELS[ACTIVE])
        v = ctx.velocity
        if v[0] == 0.0 and v[1] == 0.0:
            self._random_heading(ctx)

    def _survey(self, ctx: Context) -> tuple[dict[int, list[tuple[float, int, Beacon]]], list]:
        """Groups and free robots around me, from sensing and fresh beacons."""
        now = ctx.now
        fresh = now - self.p.beacon_stale
        groups: dict[int, list[tuple[float, int, Beacon]]] = {}
        free: list[tuple[float, int, bool]] = []
        table = self.table
        for nb in ctx.sense():
            e = table.get(nb.id)
            if e is None or e[0] < fresh:
                continue
            b = e[1]
            if b.state in _IN_GROUP:
                gid = b.group.gid
                if gid != self.gid and not self._is_dead(gid, now):
                    groups.setdefault(gid, []).append((nb.dist, nb.id, b))
            elif b.state == ACTIVE or b.state == PAIRING:
                free.append((nb.dist, nb.id, b.seed))
        return groups, free

    @staticmethod
    def _largest(groups: dict[int, list[tuple[float, int, Beacon]]]) -> tuple[int, int]:
        """(gid, size) of the largest group heard: estimates, ties broken by id."""
        best = (-1, -1)
        for gid, members in groups.items():
            size = max(m[2].group.size for m in members)
            if (size, gid) > (best[1], best[0]):
                best = (gid, size)
        return best

    def _notify_smaller(self, ctx: Context, groups: dict, winner: int, size_w: int) -> None:
        """Ask the groups smaller than ``winner`` to disband (a free robot sees both)."""
        now = ctx.now
        for gid in sorted(groups):
            if gid == winner or now - self.notified.get(gid, -math.inf) < 1.0:
                continue
            members = groups[gid]
            size = max(m[2].group.size for m in members)
            if (size, gid) < (size_w, winner):
                self.notified[gid] = now
                ctx.send(min(members)[1], Disband(gid, winner, size_w, size))

    def _free_decide(self, ctx: Context) -> None:
        if self.state != ACTIVE or ctx.now - self.last_heard > self.p.beacon_stale:
            return  # nobody heard recently: nothing to decide (and no sensing to pay for)
        groups, free = self._survey(ctx)
        if groups:
            gid, size = self._largest(groups)
            if len(groups) > 1:
                self._notify_smaller(ctx, groups, gid, size)
            choice = self._choose_join(ctx, gid, groups[gid])
            if choice is None:
                return
            host, side = choice
            self.k += 1
            self._await(ctx, JOINING, host, gid)
            ctx.send(host, JoinReq(gid, self.k, side))
            return
        if free:
            dist, j, seed = min(free)
            if not (self.seed or seed):
                return
            self.k += 1
            self._await(ctx, PAIRING, j, -1)
            ctx.send(j, PairReq(self.k))

    def _await(self, ctx: Context, state: int, target: int, gid: int) -> None:
        self.state = state
        self.pending = target
        self.pending_gid = gid
        ctx.set_timer("handshake", self.p.handshake_timeout, target)

    # ---- pairing -------------------------------------------------------------------------
    def _closest_free(self, ctx: Context, include: int) -> int:
        fresh = ctx.now - self.p.beacon_stale
        best = (math.inf, -1)
        for nb in ctx.sense():
            e = self.table.get(nb.id)
            ok = nb.id == include or (
                e is not None and e[0] >= fresh and e[1].state in (ACTIVE, PAIRING)
            )
            if ok and (nb.dist, nb.id) < best:
                best = (nb.dist, nb.id)
        return best[1]

    def _on_pair_req(self, ctx: Context, s: int, m: PairReq) -> None:
        crossing = self.state == PAIRING and self.pending == s
        if crossing and ctx.id > s:
            return  # crossing requests: the lower id founds; wait for its ack
        e = self.table.get(s)
        seed_ok = self.seed or (e is not None and e[1].seed)
        ok = (self.state == ACTIVE or crossing) and seed_ok and self._closest_free(ctx, s) == s
        if not ok:
            ctx.send(s, PairNack())
            return
        self._found(ctx, s, m.k)

    def _found(self, ctx: Context, partner: int, partner_k: int) -> None:
        n = ctx.config.robots
        self.counter += 1
        self.k += 1
        self.gid = make_gid(ctx.id, self.counter)
        self.t0 = ctx.now
        self.joined = slot_bit(ctx.id, self.k, n) | slot_bit(partner, partner_k, n)
        self.left = 0
        self.chain = 0
        self.dominant = False
        self.groups_founded += 1
        self.partner_k = partner_k
        ctx.record("group_formed", gid=self.gid, partner=partner)
        ack = PairAck(self.group_info(), partner_k)
        self._become_member(ctx)
        self._on_founded(ctx, partner)
        ctx.send(partner, ack)

    def _on_pair_ack(self, ctx: Context, s: int, m: PairAck) -> None:
        if self.state == PAIRING and self.pending == s and m.k == self.k:
            self._adopt(m.group)
            self._become_member(ctx)
            self._on_paired(ctx, s)
        else:
            ctx.send(s, Leave(m.group.gid, m.k))

    def _on_pair_nack(self, ctx: Context, s: int, m: PairNack) -> None:
        if self.state == PAIRING and self.pending == s:
            self._become_active(ctx)

    # ---- joining -------------------------------------------------------------------------
    def _on_join_req(self, ctx: Context, s: int, m: JoinReq) -> None:
        if self.state not in _IN_GROUP or m.gid != self.gid:
            ctx.send(s, JoinNack(m.gid))
            return
        slot = self._accept_join(ctx, s, m)
        if slot is None:
            ctx.send(s, JoinNack(m.gid))
            return
        self.joined |= slot_bit(s, m.k, ctx.config.robots)
        ctx.send(s, JoinAck(self.group_info(), m.k, slot[0], slot[1]))

    def _on_join_ack(self, ctx: Context, s: int, m: JoinAck) -> None:
        current = self.pending == s and m.group.gid == self.pending_gid and m.k == self.k
        if self.state == JOINING and current:
            if self._is_dead(m.group.gid, ctx.now):
                ctx.send(s, Leave(m.group.gid, m.k))
                self._become_active(ctx)
                return
            self._adopt(m.group)
            self._become_member(ctx)
            self._on_joined(ctx, s, m)
        else:
            ctx.send(s, Leave(m.group.gid, m.k))

    def _on_join_nack(self, ctx: Context, s: int, m: JoinNack) -> None:
        if self.state == JOINING and self.pending == s:
            self._become_active(ctx)

    def _on_leave(self, ctx: Context, s: int, m: Leave) -> None:
        if self.state in _IN_GROUP and m.gid == self.gid:
            self.left |= self.joined & slot_bit(s, m.k, ctx.config.robots)

    def _become_member(self, ctx: Context) -> None:
        ctx.cancel_timer("handshake")
        ctx.cancel_timer("wake")
        ctx.cancel_timer("wall")
        self.state = MEMBER
        self.pending = -1
        self.lost_since = None
        self.full_since = None
        ctx.set_state(STATE_LABELS[MEMBER])
        ctx.set_velocity(0.0, 0.0)
        self._set_polling(ctx, 0.0)
