"""Crash repair while reshaping, on a fake context: the bridge and the resize wave."""

from __future__ import annotations

from protocols.blocks.ring import RingAck, RingToken
from protocols.reshape.messages import Bridge, BridgeAck
from protocols.reshape.protocol import LoopReshaper, ReshapeParams
from swarm_des.testing import FakeContext
from swarm_des.world import Neighbour


def nb(i: int, dx: float, dy: float) -> Neighbour:
    return Neighbour(i, dx, dy, (dx * dx + dy * dy) ** 0.5)


def sizes(m: int) -> tuple[float, ...]:
    return tuple(float(m + k) for k in range(m))  # distinct per size, to see which is used


def kinds(ctx: FakeContext) -> list[str]:
    return [k for k, _ in ctx.records]


def test_unacknowledged_hop_to_a_sensed_body_starts_a_bridge() -> None:
    ctx = FakeContext(id=4, neighbours=(nb(3, -0.5, 0.0), nb(5, 0.5, 0.0)))
    me = LoopReshaper(3, 5, 2, sizes(6), ReshapeParams(), resize=sizes)
    me.start(ctx)
    me.message(ctx, 3, RingToken("reshape", 0, 1, "stretch", 1, 0.0, True))
    assert me.relay.pending is not None
    for k in range(1, 40):  # retransmissions every rto for 3.9 s, never acknowledged
        ctx.now = 0.1 * k
        me.timer(ctx, me.relay.timer_name, None)
        if me.bridging is not None:
            break
    assert me.bridging == 5 and "reshape_crash_presumed" in kinds(ctx)
    assert 3.0 <= ctx.now <= 3.2  # after ReshapeParams.silence and one second in range
    assert any(isinstance(m, Bridge) for m in ctx.broadcasts)
    # while bridging it heads for the body and no wave can end the stage
    me.tick(ctx)
    assert ctx.velocity[0] > 0 and me.window == float("inf")
    # robot 6 had 5 as its left: it answers; the held token goes on to it
    ctx.clear()
    me.message(ctx, 6, BridgeAck(5))
    assert me.right == 6 and me.bridging is None
    assert ctx.sent and ctx.sent[-1][0] == 6 and isinstance(ctx.sent[-1][1], RingToken)


def test_a_neighbour_out_of_radio_range_is_not_presumed_crashed() -> None:
    ctx = FakeContext(id=4, neighbours=(nb(3, -0.5, 0.0),))  # 5 not sensed: lost, not crashed
    me = LoopReshaper(3, 5, 2, sizes(6), ReshapeParams(), resize=sizes)
    me.start(ctx)
    me.message(ctx, 3, RingToken("reshape", 0, 1, "stretch", 1, 0.0, True))
    for k in range(1, 60):
        ctx.now = 0.1 * k
        me.timer(ctx, me.relay.timer_name, None)
    assert me.bridging is None


def test_robot_right_of_the_crash_takes_the_bridge_and_takes_over_from_the_initiator() -> None:
    ctx = FakeContext(id=6)
    me = LoopReshaper(5, 7, 1, sizes(6), ReshapeParams(), resize=sizes)
    me.start(ctx)
    me.message(ctx, 9, Bridge(8))  # not our left: ignored
    assert me.left == 5 and not ctx.sent
    me.message(ctx, 4, Bridge(5))
    assert me.left == 4 and (4, BridgeAck(5)) in ctx.sent
    # our left had role 0: the initiator crashed; we count the loop
    assert me.initiator and me.role == 0 and "reshape_takeover" in kinds(ctx)
    token = next(m for _, m in ctx.sent if isinstance(m, RingToken))
    assert token.kind == "size"
    me.message(ctx, 7, RingAck("reshape", 6, token.wave))
    # it comes back having visited 4 others: 5 robots; the resize wave renumbers them
    ctx.clear()
    me.message(ctx, 4, RingToken("reshape", 6, token.wave, "size", 4, 0.0, True))
    resize = next(m for _, m in ctx.sent if isinstance(m, RingToken))
    assert resize.kind == "resize" and resize.value == 5.0
    assert (me.role, me.n, me.targets) == (0, 5, sizes(5))
    # a token of the crashed initiator still in flight ends here
    ctx.clear()
    me.message(ctx, 4, RingToken("reshape", 5, 3, "reshape", 3, 0.0, True))
    assert all(isinstance(m, RingAck) for _, m in ctx.sent)


def test_resize_wave_gives_each_robot_its_position_and_the_shape_for_the_new_size() -> None:
    ctx = FakeContext(id=9)
    me = LoopReshaper(8, 10, 4, sizes(6), ReshapeParams(), resize=sizes)
    me.start(ctx)
    me.message(ctx, 8, RingToken("reshape", 0, 7, "resize", 2, 5.0, True))
    assert (me.role, me.n, me.targets) == (3, 5, sizes(5))  # three hops right of role 0
    assert ctx.sent[-1][0] == 10 and ctx.sent[-1][1].kind == "resize"


def test_initiator_resizes_when_a_wave_visits_fewer_robots() -> None:
    ctx = FakeContext(id=0, neighbours=(nb(5, -0.5, 0.0), nb(1, 0.5, 0.0)))
    me = LoopReshaper(5, 1, 0, sizes(6), ReshapeParams(stretch=False), resize=sizes)
    me.start(ctx)
    me.timer(ctx, "reshape:wave", None)
    token = next(m for _, m in ctx.sent if isinstance(m, RingToken))
    me.message(ctx, 1, RingAck("reshape", 0, token.wave))
    ctx.clear()
    me.message(ctx, 5, RingToken("reshape", 0, token.wave, "reshape", 4, 0.0, True))
    resize = next(m for _, m in ctx.sent if isinstance(m, RingToken))
    assert resize.kind == "resize" and resize.value == 5.0 and me.targets == sizes(5)
    assert me.phase == "reshape"  # the wave did not end the phase
