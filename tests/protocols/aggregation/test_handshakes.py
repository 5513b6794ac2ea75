"""Aggregation handshakes and group rules, one robot at a time with a fake context."""

from __future__ import annotations

import math

import pytest

from protocols.aggregation.chain import ChainAggregation
from protocols.aggregation.messages import (
    ACTIVE,
    CHAIN,
    DORMANT,
    JOINING,
    MEMBER,
    PAIRING,
    Beacon,
    Disband,
    GroupInfo,
    Insert,
    JoinAck,
    JoinNack,
    JoinReq,
    Leave,
    PairAck,
    PairNack,
    PairReq,
    live_count,
    make_gid,
    merge_group,
    slot_bit,
)
from protocols.aggregation.protocol import BROKEN, AggregationParams, AggregationProtocol
from tests.protocols.aggregation.fake import FakeCtx

N = 10
P = AggregationParams()


def active(robot: int, *, seed: bool = False, now: float = 5.0) -> tuple:
    proto = AggregationProtocol(P, seed=seed)
    ctx = FakeCtx(robot, robots=N, now=now)
    proto.on_init(ctx)
    proto.on_start(ctx)
    ctx.clear()
    return proto, ctx


def free_beacon(seed: bool = False, k: int = -1) -> Beacon:
    return Beacon(ACTIVE, seed, k, None)


def group(gid: int, members: list[tuple[int, int]], t0: float = 0.0, dom: bool = False):
    joined = 0
    for robot, k in members:
        joined |= slot_bit(robot, k, N)
    return GroupInfo(gid, t0, joined, 0, 0, dom)


def member_beacon(g: GroupInfo, k: int = 0) -> Beacon:
    return Beacon(MEMBER, False, k, g)


# ---- group record --------------------------------------------------------------------------
def test_merge_group_is_a_union_and_size_counts_live_slots():
    a = GroupInfo(7, 1.0, 0b0011, 0b0000, 0, False)
    b = GroupInfo(7, 0.5, 0b0110, 0b0010, 0, True)
    m = merge_group(a, b)
    assert (m.joined, m.left, m.t0, m.dominant) == (0b0111, 0b0010, 0.5, True)
    assert m.size == 2 == live_count(m.joined, m.left)
    assert merge_group(m, a) == m  # idempotent
    with pytest.raises(ValueError, match="different groups"):
        merge_group(a, GroupInfo(8, 0, 0, 0, 0, False))


def test_group_ids_are_unique_per_founder_and_counter():
    ids = {make_gid(f, c) for f in range(50) for c in range(1, 20)}
    assert len(ids) == 50 * 19


# ---- pairing -------------------------------------------------------------------------------
def test_a_seed_pairs_with_its_closest_free_neighbour():
    a, ca = active(1, seed=True)
    ca.place(2, 0.3, 0.0)
    ca.place(3, 0.5, 0.0)
    a.table[2] = (ca.now, free_beacon())
    a.on_message(ca, 3, free_beacon())  # hearing 3 triggers the choice; 2 is closer
    reqs = ca.take(PairReq)
    assert [to for to, _ in reqs] == [2]
    assert a.state == PAIRING and "handshake" in ca.timers


def test_two_non_seeds_never_pair():
    a, ca = active(1)
    ca.place(2, 0.3, 0.0)
    a.on_message(ca, 2, free_beacon(seed=False))
    assert ca.take(PairReq) == [] and a.state == ACTIVE


def test_pair_handshake_founds_one_group_of_two():
    a, ca = active(1, seed=True)
    b, cb = active(2)
    ca.place(2, 0.3, 0.0)
    cb.place(1, -0.3, 0.0)
    b.table[1] = (cb.now, free_beacon(seed=True))  # b knows a is a seed
    a.on_message(ca, 2, free_beacon())
    ((to, req),) = ca.take(PairReq)
    b.on_message(cb, 1, req)
    ((to_b, ack),) = cb.take(PairAck)
    assert to_b == 1 and b.state == MEMBER and b.groups_founded == 1
    a.on_message(ca, 2, ack)
    assert a.state == MEMBER and a.gid == b.gid >= 0
    assert a.size_estimate == b.size_estimate == 2
    assert a.deadline() == pytest.approx(ca.now + 10.0)


def test_pair_request_from_a_robot_that_is_not_my_closest_is_refused():
    b, cb = active(2)
    cb.place(1, 0.5, 0.0)
    cb.place(3, 0.2, 0.0)
    cb_beacons = [(3, free_beacon()), (1, free_beacon(seed=True))]
    for s, m in cb_beacons:
        b.table[s] = (cb.now, m)
    b.on_message(cb, 1, PairReq(0))
    assert [to for to, _ in cb.take(PairNack)] == [1] and b.state == ACTIVE


def test_crossing_pair_requests_the_lower_id_founds():
    hi, chi = active(5, seed=True)
    chi.place(3, 0.3, 0.0)
    hi.on_message(chi, 3, free_beacon(seed=True))
    assert hi.state == PAIRING and hi.pending == 3
    chi.clear()
    hi.on_message(chi, 3, PairReq(0))  # 3 asked me at the same time: 3 founds, I wait
    assert chi.sent == [] and chi.broadcasts == [] and hi.state == PAIRING


def test_late_pair_ack_is_cancelled_with_leave():
    a, ca = active(1, seed=True)
    ca.place(2, 0.3, 0.0)
    a.on_message(ca, 2, free_beacon())
    ((_, req),) = ca.take(PairReq)
    a.on_timer(ca, "handshake", 2)  # time-out
    assert a.state == ACTIVE
    g = group(make_gid(2, 1), [(2, 0), (1, req.k)])
    a.on_message(ca, 2, PairAck(g, req.k))
    ((to, leave),) = ca.take(Leave)
    assert to == 2 and leave.k == req.k and a.state == ACTIVE


def test_pair_nack_returns_to_active():
    a, ca = active(1, seed=True)
    ca.place(2, 0.3, 0.0)
    a.on_message(ca, 2, free_beacon())
    a.on_message(ca, 2, PairNack())
    assert a.state == ACTIVE and "handshake" not in ca.timers


# ---- joining -------------------------------------------------------------------------------
def test_join_goes_to_the_closest_member_of_the_largest_group_and_notifies_the_smaller():
    a, ca = active(1)
    big = group(make_gid(4, 1), [(4, 0), (5, 0), (6, 0)])
    small = group(make_gid(7, 1), [(7, 0), (8, 0)])
    ca.place(4, 0.6, 0.0)
    ca.place(5, 0.4, 0.1)
    ca.place(7, 0.2, 0.0)
    a.table[4] = (ca.now, member_beacon(big))
    a.table[7] = (ca.now, member_beacon(small))
    a.on_message(ca, 5, member_beacon(big))
    sent = ca.sent[:] + [(None, m) for m in ca.broadcasts]
    joins = [(to, m) for to, m in sent if isinstance(m, JoinReq)]
    disbands = [(to, m) for to, m in sent if isinstance(m, Disband)]
    assert [to for to, _ in joins] == [5] and joins[0][1].gid == big.gid
    assert [to for to, _ in disbands] == [7] and disbands[0][1].winner == big.gid
    assert a.state == JOINING


def test_host_adds_the_joiner_slot_and_the_joiner_adopts_the_group():
    host = AggregationProtocol(P)
    ch = FakeCtx(4, robots=N, now=20.0)
    host.state, host.k = MEMBER, 0
    host._adopt(group(make_gid(4, 1), [(4, 0), (5, 0)], t0=15.0))
    host.on_message(ch, 1, JoinReq(host.gid, 3))
    ((to, ack),) = ch.take(JoinAck)
    assert to == 1 and ack.group.joined & slot_bit(1, 3, N)
    assert host.deadline() == pytest.approx(15.0 + 10.0 + 5.0)  # +5 s per joiner
    host.on_message(ch, 2, JoinReq(make_gid(9, 9), 0))
    assert [to for to, _ in ch.take(JoinNack)] == [2]
    host.on_message(ch, 1, Leave(host.gid, 3))
    assert host.size_estimate == 2


def test_late_join_ack_of_an_old_request_is_refused():
    a, ca = active(1)
    g = group(make_gid(4, 1), [(4, 0), (5, 0)])
    ca.place(4, 0.4, 0.0)
    a.on_message(ca, 4, member_beacon(g))
    ((_, req),) = ca.take(JoinReq)
    a.on_timer(ca, "handshake", 4)
    a.on_message(ca, 4, member_beacon(g))  # asks again, with a new slot
    ((_, req2),) = ca.take(JoinReq)
    assert req2.k == req.k + 1
    a.on_message(ca, 4, JoinAck(g, req.k))  # the answer to the first request
    assert a.state == JOINING
    assert [m.k for _, m in ca.take(Leave)] == [req.k]


# ---- group life ----------------------------------------------------------------------------
def member(robot: int, g: GroupInfo, k: int = 0, now: float = 1.0, cls=AggregationProtocol):
    proto = cls(P)
    ctx = FakeCtx(robot, robots=N, now=now)
    proto._adopt(g)
    proto.state, proto.k = MEMBER, k
    return proto, ctx


def test_an_expired_group_disbands_by_flood_and_its_robots_go_dormant():
    g = group(make_gid(1, 1), [(1, 0), (2, 0), (3, 0)], t0=0.0)
    m, c = member(1, g, now=15.1)  # deadline 0 + 10 + 5
    c.place(2, 0.5, 0.0)
    m.table[2] = (c.now, member_beacon(g))
    m.on_tick(c)
    ((to, d),) = c.take(Disband)
    assert to is None and d.gid == g.gid and d.winner == -1
    assert m.state == DORMANT and "wake" in c.timers and m.disbands_started == 1


def test_a_dominant_group_never_expires_refuses_disbands_but_not_a_broken_chain():
    members = [(i, 0) for i in range(6)]  # 6 of 10 > N/2
    g = group(make_gid(0, 1), members, t0=0.0)
    m, c = member(0, g, now=100.0)
    c.place(1, 0.5, 0.0)
    m.table[1] = (c.now, member_beacon(g))
    m.on_tick(c)
    assert m.dominant and m.deadline() == math.inf and m.state == MEMBER
    m.on_message(c, 1, Disband(g.gid, -1, 0, 6))  # refused; the sender is tombstoned
    assert m.size_estimate == 5
    m.on_tick(c)  # 5 of 10 is not a majority any more: the group is mortal again
    assert not m.dominant and m.state == DORMANT

    m2, c2 = member(0, g, now=100.0)
    c2.place(1, 0.5, 0.0)
    m2.table[1] = (c2.now, member_beacon(g))
    m2.on_tick(c2)
    m2.on_message(c2, 9, Disband(g.gid, make_gid(9, 1), 9, 6))  # 9 is not a member
    assert m2.state == MEMBER and m2.size_estimate == 6
    m2.on_message(c2, 1, Disband(g.gid, BROKEN, 0, 6))
    assert m2.state == DORMANT


def test_smaller_group_disband_is_accepted_only_by_members_that_think_they_are_smaller():
    g = group(make_gid(1, 1), [(1, 0), (2, 0), (3, 0)])
    winner = make_gid(7, 1)
    m, c = member(1, g)
    m.on_message(c, 2, Disband(g.gid, winner, 2, 2))  # my estimate 3 > 2: refuse
    assert m.state == MEMBER and c.take(Disband) == []
    assert m.size_estimate == 2  # ... but the sender has left: it is no longer counted
    m.on_message(c, 3, Disband(g.gid, winner, 4, 3))
    assert m.state == DORMANT
    ((to, d),) = c.take(Disband)
    assert to is None and d.winner == winner  # re-broadcast once


def test_member_meeting_a_larger_group_disbands_its_own():
    mine = group(make_gid(1, 1), [(1, 0), (2, 0)])
    theirs = group(make_gid(5, 1), [(5, 0), (6, 0), (7, 0)])
    m, c = member(1, mine)
    m.on_message(c, 5, member_beacon(theirs))
    ((_, d),) = c.take(Disband)
    assert d.gid == mine.gid and d.winner == theirs.gid and d.size_winner == 3
    assert m.state == DORMANT


def test_beacons_merge_membership_and_tombstone_robots_that_left():
    g = group(make_gid(1, 1), [(1, 0), (2, 0)])
    m, c = member(1, g)
    bigger = group(g.gid, [(1, 0), (2, 0), (3, 0), (4, 1)])
    m.on_message(c, 2, member_beacon(bigger))
    assert m.size_estimate == 4
    m.on_message(c, 3, Beacon(DORMANT, False, 0, None))  # 3 left the group
    assert m.size_estimate == 3
    m.on_message(c, 4, Beacon(JOINING, False, 2, None))  # 4 asks elsewhere with slot 2
    assert m.size_estimate == 2


def test_member_tombstoned_by_mistake_takes_a_fresh_slot():
    g = group(make_gid(1, 1), [(1, 0), (2, 0)])
    m, c = member(1, g)
    wrong = GroupInfo(g.gid, 0.0, g.joined, slot_bit(1, 0, N), 0, False)
    m.on_message(c, 2, member_beacon(wrong))
    assert m.k == 1 and m.size_estimate == 2


def test_lost_member_leaves_after_the_timeout():
    g = group(make_gid(1, 1), [(1, 0), (2, 0), (3, 0)])
    m, c = member(1, g)
    m.on_tick(c)
    c.now += P.lost_after + 0.1
    m.on_tick(c)
    assert m.state == DORMANT and any(k == "lost" for k, _ in c.records)


def test_stage_end_needs_the_full_size_for_the_grace_period():
    g = group(make_gid(1, 1), [(i, 0) for i in range(N)], dom=True)
    m, c = member(1, g)
    c.place(2, 0.52, 0.0)
    c.place(3, 0.26, 0.45)
    m.table[2] = (c.now, member_beacon(g))
    m.table[3] = (c.now, member_beacon(g))
    m.on_tick(c)
    assert m.detected_at is None
    c.now += P.grace + 0.01
    m.table[2] = (c.now, member_beacon(g))
    m.table[3] = (c.now, member_beacon(g))
    m.on_tick(c)
    assert m.detected_at == pytest.approx(c.now)


# ---- motion in a group ---------------------------------------------------------------------
def test_single_neighbour_in_a_big_group_means_orbit_counter_clockwise():
    g = group(make_gid(1, 1), [(1, 0), (2, 0), (3, 0)])
    m, c = member(1, g)
    c.place(2, 0.52, 0.0)  # host to the east, on the orbit radius
    m.table[2] = (c.now, member_beacon(g))
    m.on_tick(c)
    vx, vy = c.velocity
    assert vy < 0 and abs(vx) < 0.2  # CCW around a host to the east: move south


def test_pair_keeps_still_inside_the_dead_zone():
    g = group(make_gid(1, 1), [(1, 0), (2, 0)])
    m, c = member(1, g)
    c.place(2, 0.55, 0.0)
    m.table[2] = (c.now, member_beacon(g))
    m.on_tick(c)
    assert c.velocity == (0.0, 0.0) and c.links == {2}


# ---- chains --------------------------------------------------------------------------------
def test_loop_merger_is_taken_in_by_both_sides_of_its_slot():
    lp = AggregationParams(formation="loop")
    g = group(make_gid(1, 1), [(1, 0), (2, 0), (3, 0)])
    a = ChainAggregation(lp)
    ca = FakeCtx(1, robots=N)
    a._adopt(g)
    a.state, a.k = CHAIN, 0
    a._set_keys(ca, 2, 2)  # two-robot loop 1 <-> 2
    b = ChainAggregation(lp)
    cb = FakeCtx(2, robots=N)
    b._adopt(g)
    b.state, b.k = CHAIN, 0
    b._set_keys(cb, 1, 1)
    slot = a._accept_join(ca, 3, JoinReq(g.gid, 0, 0))
    assert slot == (1, 2) and a._accept_join(ca, 4, JoinReq(g.gid, 0, 0)) is None
    ins = Insert(g.gid, 1, 2, 0)
    a.on_message(ca, 3, ins)
    b.on_message(cb, 3, ins)
    b.on_message(cb, 3, ins)  # duplicates change nothing
    assert (a.cl, a.cr) == (2, 3) and (b.cl, b.cr) == (3, 1)


def test_line_merger_at_the_low_end():
    lp = AggregationParams(formation="line")
    g = group(make_gid(1, 1), [(1, 0), (2, 0)])
    x = ChainAggregation(lp)
    cx = FakeCtx(1, robots=N)
    x._adopt(g)
    x.state, x.k = CHAIN, 0
    x._set_keys(cx, -1, 2)
    assert x._accept_join(cx, 5, JoinReq(g.gid, 0, 1)) == (-1, 1)
    x.on_message(cx, 5, Beacon(CHAIN, False, 0, g, -1, 1))  # the Insert was lost
    assert (x.cl, x.cr) == (5, 2) and cx.links == {5, 2}


def test_robots_sensed_mute_are_presumed_crashed_and_not_waited_for():
    g = group(make_gid(1, 1), [(i, 0) for i in range(N)])
    m, c = member(1, g, now=10.0)
    c.place(9, 0.3, 0.0)
    m.table[9] = (1.0, member_beacon(g))  # last heard at t = 1
    m._silent_repair(c)  # first sighting of the silence: only suspected
    assert m.size_estimate == N and m._expected(N) == N
    c.now += P.silent_after
    m._silent_repair(c)
    assert m.size_estimate == N - 1 and m._expected(N) == N - 1
    assert m.group_info().mute == 1 << 9
    m.on_message(c, 9, member_beacon(g, k=1))  # it was alive after all, with a new slot
    assert m.size_estimate == N and m._expected(N) == N
