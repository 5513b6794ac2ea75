"""Crash repair in loop formation, on a fake context: who presumes a crash, and what it does."""

from __future__ import annotations

import math

import pytest

from protocols.blocks.ring import RingToken
from protocols.loop_formation.protocol import (
    InsertNack,
    InsertReq,
    LoopBeacon,
    LoopBridge,
    LoopBridgeAck,
    LoopFormer,
    PairReq,
    SetLeft,
    SetLeftAck,
)
from swarm_des.testing import FakeContext
from tests.protocols.loop_formation.test_protocol import nb, on_loop

N = 30
#: the silence limit at N = 30: silence 3 s + the founder's wave time-out 2 + 0.1 N s
LIMIT = 3.0 + 2.0 + 0.1 * N


def kinds(ctx: FakeContext) -> list[str]:
    return [k for k, _ in ctx.records]


def test_left_side_bridges_a_silent_right_neighbour_whose_body_it_senses() -> None:
    ctx = FakeContext(id=1)
    me = on_loop(5, 0, 2, 9, ctx)
    me.message(ctx, 2, LoopBeacon(9, 1, 3, 12, 0b1111))  # 2's right is 3 (role 12)
    ctx.now = LIMIT - 0.1
    me.message(ctx, 0, LoopBeacon(4, 29, 1, 5, 0b1111))
    ctx.neighbours = (nb(0, -0.5, 0.0), nb(2, 0.5, 0.0))
    me.tick(ctx)
    assert me.right == 2 and "loop_crash_presumed" not in kinds(ctx)  # not silent long enough
    ctx.now = LIMIT + 0.1
    me.message(ctx, 0, LoopBeacon(4, 29, 1, 5, 0b1111))
    me.tick(ctx)
    assert "loop_crash_presumed" not in kinds(ctx)  # silent: its body must stay in range 3 s
    ctx.now = LIMIT + 3.2
    me.message(ctx, 0, LoopBeacon(4, 29, 1, 5, 0b1111))
    me.tick(ctx)
    assert "loop_crash_presumed" in kinds(ctx) and me.bridging == 2
    assert me.dead == 1 << 2
    assert LoopBridge(2) in ctx.broadcasts and "loop:bridge" in ctx.timers
    assert ctx.velocity[0] > 0  # it heads for the body
    # no climber may take the slot meanwhile, and no counting wave passes
    me.message(ctx, 7, InsertReq(6, 2))
    assert (7, InsertNack(2, 9)) in ctx.sent and not me._consistent(0)
    # robot 4 (not 3: someone climbed in after 2's last beacon) has 2 as its left; 3 does
    # not answer: after a second for others to answer, 4 is told
    me.message(ctx, 4, LoopBridgeAck(2, 11))
    assert me.bridging == 2
    ctx.now += 1.05
    me.timer(ctx, "loop:bridge", None)
    assert (me.right, me.right_role, me.bridging) == (4, 11, None)
    assert (4, SetLeft(1, 2, True)) in ctx.sent and me.set_left == (4, 2)
    assert 4 in ctx.links and 2 not in ctx.links and "loop_bridge" in kinds(ctx)


def test_the_robot_the_crashed_one_last_beaconed_is_bridged_to_at_once() -> None:
    ctx = FakeContext(id=1, neighbours=(nb(0, -0.5, 0.0), nb(2, 0.5, 0.0)))
    me = on_loop(5, 0, 2, 9, ctx)
    me.message(ctx, 2, LoopBeacon(9, 1, 3, 12, 0))
    me._presume_crashed(ctx, 2, (0.5, 0.0))
    me.message(ctx, 7, LoopBridgeAck(2, 10))  # still waits for a SetLeft from 3's side
    me.message(ctx, 3, LoopBridgeAck(2, 12))
    assert me.right == 3 and (3, SetLeft(1, 2, True)) in ctx.sent


def test_a_silent_neighbour_out_of_radio_range_is_sought_not_presumed_crashed() -> None:
    ctx = FakeContext(id=1)
    me = on_loop(5, 0, 2, 9, ctx)
    me.message(ctx, 2, LoopBeacon(9, 1, 3, 12, 0))
    ctx.now = 3 * LIMIT
    me.message(ctx, 0, LoopBeacon(4, 29, 1, 5, 0))
    ctx.neighbours = (nb(0, -0.5, 0.0), nb(2, 0.9, 0.0))  # sensed, but beyond radio range
    ctx.config = ctx.config.__class__(robots=N, sensing_range=1.0)
    me.tick(ctx)
    assert me.right == 2 and me.dead == 0


def test_a_neighbour_back_in_range_after_a_long_silence_gets_time_to_speak() -> None:
    # out of range (and so silent) for longer than the limit, then back: it beacons within
    # the next 3 s and is not presumed crashed
    ctx = FakeContext(id=1)
    me = on_loop(5, 0, 2, 9, ctx)
    me.message(ctx, 2, LoopBeacon(9, 1, 3, 12, 0))
    ctx.neighbours = (nb(0, -0.5, 0.0), nb(2, 0.5, 0.0))
    for k in range(int(10 * LIMIT) + 25):  # ticks every 0.1 s until 2.4 s past the limit
        ctx.now = 0.1 * k
        me.message(ctx, 0, LoopBeacon(4, 29, 1, 5, 0))
        ctx.neighbours = (
            (nb(0, -0.5, 0.0),) if ctx.now < LIMIT else (nb(0, -0.5, 0.0), nb(2, 0.5, 0.0))
        )
        me.tick(ctx)
    me.message(ctx, 2, LoopBeacon(9, 1, 3, 12, 0))
    ctx.now += 5.0
    me.tick(ctx)
    assert me.dead == 0 and me.bridging is None


def test_right_side_answers_the_bridge_and_waits_to_be_told() -> None:
    ctx = FakeContext(id=2)
    me = on_loop(1, 17, 3, 2, ctx)
    me.message(ctx, 17, LoopBeacon(0, 20, 2, 1, 0, founder=True))
    ctx.neighbours = (nb(17, -0.5, 0.0), nb(3, 0.5, 0.0))
    for now in (LIMIT + 0.1, LIMIT + 3.2):
        ctx.now = now
        me.message(ctx, 3, LoopBeacon(2, 2, 4, 3, 0))
        me.tick(ctx)
    # it presumes its left crashed, but only the robot bridged to takes over the founder
    assert me.dead == 1 << 17 and not me.founder
    ctx.clear()
    assert me.left == 17  # the left side of the gap closes it
    me.message(ctx, 9, LoopBridge(5))  # not our left: no answer
    me.message(ctx, 20, LoopBridge(17))
    assert ctx.sent == [(20, LoopBridgeAck(17, 1))] and me.left == 17
    me.message(ctx, 20, SetLeft(20, 17, True))
    assert me.left == 20 and (20, SetLeftAck(20)) in ctx.sent


def test_founder_counts_the_live_robots_and_the_done_wave_renumbers() -> None:
    ctx = FakeContext(id=17)
    f = on_loop(0, 29, 2, 1, ctx)
    f.members = (1 << N) - 1
    f.dead = 1 << 5
    f._count(ctx)
    token = next(m for _, m in ctx.sent if isinstance(m, RingToken))
    assert token.kind == "count"
    ctx.clear()
    back = RingToken(token.channel, 17, token.wave, "count", N - 2, 0.0, True)
    f.message(ctx, 29, back)  # visited N - 2 others: N - 1 live robots in all
    assert f.formed_at is not None and "loop:grace" in ctx.timers
    ctx.clear()
    f.timer(ctx, "loop:grace", None)
    done = next(m for _, m in ctx.sent if isinstance(m, RingToken))
    assert done.kind == "done" and done.value == N - 1
    assert (f.new_role, f.size) == (0, N - 1)
    # a robot three hops right of the founder: new role 3 of N - 1
    r = on_loop(4, 9, 11, 5, FakeContext(id=10))
    rctx = FakeContext(id=10)
    r.message(rctx, 9, RingToken(done.channel, 17, done.wave, "done", 2, done.value, True))
    assert (r.new_role, r.size, r.finished) == (3, N - 1, True)


def test_founder_presumes_never_counted_robots_crashed_after_the_absent_time() -> None:
    ctx = FakeContext(id=17)
    f = on_loop(0, 29, 2, 1, ctx)
    f.members = ((1 << N) - 1) & ~(1 << 8)  # robot 8 never joined
    f._count(ctx)
    ctx.now = f.params.absent - 1.0
    f._count(ctx)
    assert f.dead == 0
    ctx.now = f.params.absent + 1.0
    f._count(ctx)
    assert f.dead == 1 << 8
    assert ("loop_absent_presumed", {"robots": [8]}) in ctx.records


def test_a_robot_asking_for_its_slot_restarts_the_founders_wait() -> None:
    # robot 8 asked robot 5 for a slot just before the founder's wait ran out (a gathered
    # 100-robot start: the founder presumed it crashed 0.1 s before it joined); the beacons
    # tell the founder it has reached the loop, and the wait starts again from then
    ctx = FakeContext(id=17)
    f = on_loop(0, 29, 2, 1, ctx)
    f.members = ((1 << N) - 1) & ~(1 << 8)
    f._count(ctx)
    kctx = FakeContext(id=5)
    key = on_loop(4, 4, 6, 5, kctx)
    key.message(kctx, 8, InsertReq(12, 6))
    assert key.reached == 1 << 8
    ctx.now = f.params.absent - 1.0
    f.message(ctx, 2, LoopBeacon(1, 17, 3, 2, f.members, reached=key.reached))
    f._count(ctx)
    ctx.now = f.params.absent + 1.0
    f._count(ctx)
    assert f.dead == 0  # alive and on its way in: not presumed crashed
    ctx.now = 2 * f.params.absent  # still not joined one whole wait later: presumed
    f._count(ctx)
    assert f.dead == 1 << 8


def test_climber_leaves_a_key_that_stopped_beaconing() -> None:
    ctx = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0),))
    c = LoopFormer(6, N)
    c.start(ctx)
    c.state, c.key = "climbing", 1
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0))
    ctx.now = 1.0
    c.tick(ctx)
    assert c.state == "climbing"
    ctx.now = LIMIT + 0.1  # its body is still there, but it is silent
    c.tick(ctx)
    assert c.state == "free" and c.key == -1 and "loop_key_lost" in kinds(ctx)


def test_climber_gives_a_key_it_heard_long_ago_the_silence_time_from_taking_it() -> None:
    # the climber heard robot 2 beacon long ago (further round the loop); when robot 1's
    # fresh beacon sends it on to 2, 2's last beacon it holds is older than the silence
    # limit: presuming 2 crashed at once (as before) sent a climber of a 100-robot loop
    # from key to key, free each time, and it never joined (loop-formation, seed 1)
    ctx = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0), nb(2, 0.6, 0.3)))
    c = LoopFormer(12, N)
    c.start(ctx)
    c.message(ctx, 2, LoopBeacon(9, 1, 3, 14, 0))  # at t = 0
    c.state, c.key = "climbing", 1
    ctx.now = LIMIT + 1.0
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0))
    c.tick(ctx)
    assert c.key == 2  # 12 is not between 5 and 9: climb on
    ctx.now += 0.05
    c.tick(ctx)
    assert c.state == "climbing" and c.key == 2 and "loop_key_lost" not in kinds(ctx)
    ctx.now += LIMIT  # silent for the whole limit since we took it: crashed
    c.tick(ctx)
    assert c.state == "free" and "loop_key_lost" in kinds(ctx)


def test_free_founder_stops_asking_a_robot_that_never_answers() -> None:
    ctx = FakeContext(id=17, neighbours=(nb(4, 0.3, 0.0), nb(9, 0.6, 0.0)))
    f = LoopFormer(0, N)
    f.start(ctx)
    f.state = "free"
    for k in range(12):  # every retry period, for 3.3 s
        ctx.now = 0.3 * k
        f._ask_pair(ctx)
    asked = [to for to, m in ctx.sent if isinstance(m, PairReq)]
    assert set(asked) == {4, 9} and asked[-1] == 9  # gave up on 4, asks the next one
    assert f.dead == 1 << 4


def test_the_robot_bridged_to_takes_over_from_a_crashed_founder() -> None:
    ctx = FakeContext(id=2)
    me = on_loop(1, 17, 3, 2, ctx)
    me.message(ctx, 17, LoopBeacon(0, 20, 2, 1, 0, founder=True))
    me.message(ctx, 20, SetLeft(20, 17, True))
    assert me.left == 20 and me.founder and "loop:count" in ctx.timers
    assert "loop_founder_takeover" in kinds(ctx)
    # an insertion's SetLeft next to a founder is no takeover
    other = on_loop(1, 17, 3, 2, FakeContext(id=4))
    octx = FakeContext(id=4)
    other.message(octx, 17, LoopBeacon(0, 20, 4, 1, 0, founder=True))
    other.message(octx, 9, SetLeft(9, 17))
    assert other.left == 9 and not other.founder


def test_a_right_neighbour_the_beacons_say_crashed_is_bridged_at_once() -> None:
    # its other neighbour presumed it crashed first; we were just inserted next to it and
    # still owe it our SetLeft: no need to wait out the silence ourselves
    ctx = FakeContext(id=20)
    me = on_loop(3, 25, 27, 4, ctx)
    me.set_left = (27, 25)
    me.message(ctx, 13, LoopBeacon(5, 27, 19, 6, 0, dead=1 << 27))
    me.tick(ctx)
    assert me.bridging == 27 and me.set_left is None and LoopBridge(27) in ctx.broadcasts


def test_the_founders_wait_for_absent_robots_grows_with_the_swarm() -> None:
    # 60 s at 30 robots (the longest wait between two joins there was 18 s); at 300 robots
    # it covers twice a search of the mission's arena plus a climb round the whole loop,
    # which alone took climbers more than 60 s
    from protocols.loop_formation.protocol import LoopFormationParams, absent_wait
    from swarm_des.config import SwarmConfig

    params = LoopFormationParams()
    assert absent_wait(params, SwarmConfig(robots=30, arena=(8.668, 8.668)), 30) == 60.0
    big = SwarmConfig(robots=300, arena=(58.154, 58.154))
    wait = absent_wait(params, big, 300)
    climb = 300 * params.spacing / big.speed
    search = 58.154**2 / (big.speed * (2 * big.sensing_range + 300 * params.spacing / math.pi))
    assert wait == pytest.approx(2.0 * (climb + search)) and wait > 2 * climb > 300.0
