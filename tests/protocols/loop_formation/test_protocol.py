"""Tests of ordered loop formation by climbing: handshakes on a fake context, full runs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from protocols.blocks.ring import RingToken
from protocols.loop_formation.messages import NO_WALLS
from protocols.loop_formation.protocol import (
    InsertAck,
    InsertNack,
    InsertReq,
    LoopBeacon,
    LoopFormationParams,
    LoopFormer,
    PairAck,
    PairCancel,
    PairNack,
    PairReq,
    SetLeft,
    SetLeftAck,
)
from protocols.loop_formation.run import (
    loop_arena_side,
    loop_formed,
    packed_positions,
    run_loop_formation,
)
from swarm_des.config import RadioConfig, SwarmConfig
from swarm_des.testing import FakeContext
from swarm_des.world import Neighbour, Wall

N = 30


def on_loop(role: int, left: int, right: int, right_role: int, ctx: FakeContext) -> LoopFormer:
    stage = LoopFormer(role, N)
    stage.start(ctx)
    stage._join(ctx, left, right, right_role, 0)
    ctx.clear()
    return stage


def nb(i: int, dx: float, dy: float) -> Neighbour:
    return Neighbour(i, dx, dy, (dx * dx + dy * dy) ** 0.5)


# ---- arbitration of a slot -------------------------------------------------------------------


def test_key_lets_in_the_role_closest_after_its_own() -> None:
    # both climbers beside the slot from the key (origin) to its right 2, outside the loop
    ctx = FakeContext(id=1, neighbours=(nb(2, 0.45, 0.0), nb(10, 0.2, -0.45), nb(11, 0.25, -0.45)))
    key = on_loop(5, 0, 2, 9, ctx)
    key.message(ctx, 10, InsertReq(8, 2))
    key.message(ctx, 11, InsertReq(6, 2))
    assert "loop:arbitrate" in ctx.timers and not ctx.sent  # collects until its next tick
    key.timer(ctx, "loop:arbitrate", None)
    assert key.right == 11 and key.right_role == 6
    assert (11, InsertAck(2, 9)) in ctx.sent
    assert (10, InsertNack(11, 6)) in ctx.sent
    assert ctx.links >= {0, 11}
    # the winner's request repeated (our ack was lost): the same ack again
    ctx.clear()
    key.message(ctx, 11, InsertReq(6, 2))
    assert ctx.sent == [(11, InsertAck(2, 9))]


def test_key_refuses_a_stale_slot_and_a_role_outside_it() -> None:
    ctx = FakeContext(id=1)
    key = on_loop(5, 0, 2, 9, ctx)
    key.message(ctx, 10, InsertReq(7, 3))  # thinks our right is 3
    assert ctx.sent == [(10, InsertNack(2, 9))]
    ctx.clear()
    key.message(ctx, 12, InsertReq(20, 2))  # 20 is not between 5 and 9
    key.timer(ctx, "loop:arbitrate", None)
    assert key.right == 2 and ctx.sent == [(12, InsertNack(2, 9))]


def test_inserted_robot_tells_its_right_and_blocks_its_slot_until_acked() -> None:
    ctx = FakeContext(id=11)
    c = LoopFormer(6, N)
    c.start(ctx)
    c.state = "climbing"
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0b111))
    c.message(ctx, 1, InsertAck(2, 9))
    assert (c.state, c.left, c.right, c.right_role) == ("on-loop", 1, 2, 9)
    assert (2, SetLeft(11, 1)) in ctx.sent
    ctx.clear()
    c.message(ctx, 20, InsertReq(7, 2))  # our slot (11, 2) is not settled yet
    assert ctx.sent == [(20, InsertNack(2, 9))]
    c.message(ctx, 2, SetLeftAck(11))
    assert c.set_left is None and "loop:setleft" not in ctx.timers
    assert c.members & (1 << 11) and c.members & (1 << 1)


def test_set_left_applies_once_and_waits_for_order() -> None:
    ctx = FakeContext(id=2)
    r = on_loop(9, 1, 3, 10, ctx)
    r.message(ctx, 12, SetLeft(12, 11))  # from a later insertion; ours has not arrived
    assert r.left == 1 and ctx.sent == []
    r.message(ctx, 11, SetLeft(11, 1))
    assert r.left == 11 and ctx.sent == [(11, SetLeftAck(11))]
    r.message(ctx, 11, SetLeft(11, 1))  # duplicate: acknowledged again
    assert ctx.sent[-1] == (11, SetLeftAck(11))
    r.message(ctx, 12, SetLeft(12, 11))
    assert r.left == 12


# ---- climbing --------------------------------------------------------------------------------


def climber(
    role: int, ctx: FakeContext, key: int, params: LoopFormationParams | None = None
) -> LoopFormer:
    stage = LoopFormer(role, N, params)
    stage.start(ctx)
    stage.state, stage.key = "climbing", key
    ctx.clear()
    return stage


def test_climber_requests_its_slot_or_climbs_on() -> None:
    ctx = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0), nb(2, 0.3, -0.45)))
    c = climber(6, ctx, 1)
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0))
    c.tick(ctx)
    assert ctx.sent == [(1, InsertReq(6, 2))]
    assert ctx.velocity != (0.0, 0.0)  # orbiting
    ctx2 = FakeContext(id=8, neighbours=ctx.neighbours)
    c2 = climber(12, ctx2, 1)
    c2.message(ctx2, 1, LoopBeacon(5, 0, 2, 9, 0))
    c2.message(ctx2, 2, LoopBeacon(9, 1, 3, 14, 0))
    c2.tick(ctx2)
    assert ctx2.sent == [] and c2.key == 2  # 12 is not between 5 and 9: climb on
    c.message(ctx, 1, InsertNack(4, 7))
    assert c.request is None and c.seen[1].beacon.right == 4


def test_climber_respects_the_side_of_a_two_robot_loop() -> None:
    # key due east of the climber; a CCW orbit around the key heads south, so only a partner
    # south of the key can be reached (the loop key -> climber -> partner is then CCW)
    wrong = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0), nb(2, 0.3, 0.45)))
    c = climber(3, wrong, 1)
    c.message(wrong, 1, LoopBeacon(0, 2, 2, 9, 0))
    c.tick(wrong)
    assert wrong.sent == []
    right = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0), nb(2, 0.3, -0.45)))
    c = climber(3, right, 1)
    c.message(right, 1, LoopBeacon(0, 2, 2, 9, 0))
    c.tick(right)
    assert right.sent == [(1, InsertReq(3, 2))]


@pytest.mark.parametrize(
    ("partner", "asks"),
    [
        ((0.3, -0.45), True),  # beside the slot, outside the loop
        ((0.3, 0.45), False),  # the climber is inside the loop
        ((0.8, -0.2), False),  # behind the key: the foot falls before it
        ((0.6, 0.3), False),  # inside and behind
    ],
)
def test_climber_asks_for_its_slot_only_from_beside_it(partner, asks) -> None:
    # the key due east; its right neighbour at ``partner``, in a loop of 5 (not a pair)
    ctx = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0), nb(2, *partner)))
    c = climber(6, ctx, 1)
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0))
    c.tick(ctx)
    assert (ctx.sent == [(1, InsertReq(6, 2))]) is asks
    assert ctx.velocity != (0.0, 0.0) and c.key == 1  # orbits on round the same key
    off = FakeContext(id=7, neighbours=ctx.neighbours)
    c = climber(6, off, 1, LoopFormationParams(insert_beside=False))
    c.message(off, 1, LoopBeacon(5, 0, 2, 9, 0))
    c.tick(off)
    assert off.sent == [(1, InsertReq(6, 2))]  # the reference's rule: from anywhere


def test_key_lets_in_only_a_climber_still_beside_its_slot() -> None:
    # the key at the origin, its right 2 due east; 10 has orbited on past 2, 11 is inside the
    # loop, 12 is out of our sensing range; 13 is beside the slot but we sense no right
    # neighbour (the climber's own test stands)
    ctx = FakeContext(id=1, neighbours=(nb(2, 0.45, 0.0), nb(10, 0.55, -0.1), nb(11, 0.2, 0.4)))
    key = on_loop(5, 0, 2, 9, ctx)
    for c, role in ((10, 6), (11, 7), (12, 8)):
        key.message(ctx, c, InsertReq(role, 2))
    key.timer(ctx, "loop:arbitrate", None)
    assert key.right == 2
    assert sorted(ctx.sent) == [(c, InsertNack(2, 9)) for c in (10, 11, 12)]
    ctx.clear()
    ctx.neighbours = (nb(13, 0.2, -0.45),)
    key.message(ctx, 13, InsertReq(6, 2))
    key.timer(ctx, "loop:arbitrate", None)
    assert key.right == 13 and (13, InsertAck(2, 9)) in ctx.sent
    off = FakeContext(id=1, neighbours=(nb(2, 0.45, 0.0), nb(11, 0.2, 0.4)))
    key = on_loop(5, 0, 2, 9, off)
    key.params = LoopFormationParams(insert_beside=False)
    key.message(off, 11, InsertReq(7, 2))
    key.timer(off, "loop:arbitrate", None)
    assert key.right == 11  # the reference's rule


def test_pairing_handshake() -> None:
    fctx = FakeContext(id=4, neighbours=(nb(9, 0.4, 0.0), nb(3, 0.6, 0.0)))
    founder = LoopFormer(0, N)
    founder.start(fctx)
    founder.timer(fctx, "loop:wake", None)
    fctx.clear()
    founder.tick(fctx)
    assert fctx.sent == [(9, PairReq(0))]
    pctx = FakeContext(id=9)
    partner = LoopFormer(17, N)
    partner.start(pctx)
    partner.message(pctx, 4, PairReq(0))  # still dispersing: refuses
    assert pctx.sent[-1] == (4, PairNack())
    partner.timer(pctx, "loop:wake", None)
    partner.message(pctx, 4, PairReq(0))
    assert (partner.state, partner.left, partner.right) == ("on-loop", 4, 4)
    assert (4, PairAck(17)) in pctx.sent
    founder.message(fctx, 9, PairAck(17))
    assert (founder.state, founder.left, founder.right, founder.right_role) == ("on-loop", 9, 9, 17)


# ---- full runs -------------------------------------------------------------------------------


def test_loop_formed_predicate_catches_wrong_order() -> None:
    class S:
        def __init__(self, left: int, right: int) -> None:
            self.state, self.left, self.right = "on-loop", left, right

    stages = [S(2, 1), S(0, 2), S(1, 0)]
    assert loop_formed(stages, [0, 1, 2])
    assert not loop_formed(stages, [0, 2, 1])


def test_ordered_loop_n30() -> None:
    out = run_loop_formation(30, seed=0)
    assert out.completed and out.simple
    assert out.observer_time is not None and out.detect_time is not None
    assert out.observer_time <= out.detect_time <= out.end_time
    assert 0.35 < out.sides[0] and out.sides[2] < 0.65


def test_a_crowded_loop_robot_steers_out_of_the_loop() -> None:
    # A vertex at the circle's angle (no bend) with short, unequal sides (0.15 behind,
    # 0.3 ahead) on a loop whose order runs along +x, interior up (+y), so out is -y. The
    # springs pull it along the loop; their outward pull is small, so without the push
    # it slides along the loop and with it steers mostly out.
    beta = math.pi / N
    left, right = (
        nb(4, -0.15 * math.cos(beta), 0.15 * math.sin(beta)),
        nb(6, 0.3 * math.cos(beta), 0.3 * math.sin(beta)),
    )
    for expand, outward in ((0.0, (-0.5, 0.0)), (1.0, (-1.0, -0.8))):
        ctx = FakeContext(id=5, neighbours=(left, right))
        stage = LoopFormer(5, N, LoopFormationParams(expand=expand))
        stage.start(ctx)
        stage._join(ctx, 4, 6, 6, 0)
        stage.members = (1 << N) - 1
        stage._steer_loop(ctx)
        vx, vy = ctx.velocity
        assert vx > 0.0 and outward[0] < vy / ctx.config.speed < outward[1], (expand, vx, vy)


def _at_rest_on_a_circle(ctx: FakeContext, side: float = 0.52) -> LoopFormer:
    """Robot 5 between 4 and 6 at the circle's angle with both sides ``side`` (at rest if
    0.52, crowded if short), interior up (+y)."""
    beta = math.pi / N
    c, s = side * math.cos(beta), side * math.sin(beta)
    ctx.neighbours = (nb(4, -c, s), nb(6, c, s))
    stage = on_loop(5, 4, 6, 6, ctx)
    stage.members = (1 << N) - 1
    return stage


def test_the_loop_drifts_off_a_wall_a_crowded_robot_was_pressed_against() -> None:
    drift = LoopFormationParams().drift
    ctx = FakeContext(id=5)
    me = _at_rest_on_a_circle(ctx)
    assert me._steer_loop(ctx) and ctx.velocity == (0.0, 0.0)  # at rest, nothing known
    # a wall in sensing range is not pressure while the sides are long: no stamp
    ctx.walls = (Wall(1.0, 0.0, 0.5),)
    me._steer_loop(ctx)
    assert me.walls == NO_WALLS
    # crowded beside the wall (inward normal +x): stamped, beaconed, drifting off it
    crowded_ctx = FakeContext(id=5, walls=(Wall(1.0, 0.0, 0.5),))
    crowded_ctx.now = 10.0
    crowded = _at_rest_on_a_circle(crowded_ctx, side=0.3)
    crowded._steer_loop(crowded_ctx)
    assert crowded.walls == (10.0, -math.inf, -math.inf, -math.inf)
    crowded._beacon(crowded_ctx)
    beacon = crowded_ctx.broadcasts[-1]
    assert beacon.walls == crowded.walls
    # a robot far from any wall hears of it and drifts the same way, at rest or not
    ctx.walls, ctx.now = (), 11.0
    me.message(ctx, 3, beacon)
    assert me.walls == beacon.walls
    assert me._steer_loop(ctx) and ctx.velocity == (drift, 0.0)
    # an older stamp never replaces a newer one; once drift_hold has passed it stops
    me.message(ctx, 3, LoopBeacon(3, 2, 4, 4, 0, walls=(5.0, -math.inf, 8.0, -math.inf)))
    assert me.walls == (10.0, -math.inf, 8.0, -math.inf)
    ctx.now = 10.0 + LoopFormationParams().drift_hold + 0.1
    assert me._steer_loop(ctx) and ctx.velocity == (0.0, 0.0)
    # not while a crash is known: the repair drives to the crashed body
    ctx.now = 11.0
    me.dead = 1 << 17
    assert me._steer_loop(ctx) and ctx.velocity == (0.0, 0.0)


@pytest.mark.parametrize("follow", [1.5, 0.0])
def test_the_drift_keeps_up_with_the_loop_s_growth(follow: float) -> None:
    params = LoopFormationParams(drift_follow=follow)
    ctx = FakeContext(id=5)
    me = LoopFormer(5, 200, params)
    me.start(ctx)
    me._join(ctx, 4, 6, 6, (1 << 10) - 1)  # 10 members when we first drift
    wall = (Wall(1.0, 0.0, 0.5),)  # pressed against the wall with inward normal +x
    assert me._drift(0.0, wall) == (params.drift, 0.0)  # no growth measured yet
    me.members = (1 << 40) - 1
    assert me._drift(10.0, ()) == (params.drift, 0.0)  # the count is read once a window
    # 30 robots joined in the 20 s window: 1.5 per second, a round loop's radius grows by
    # 1.5 * 0.52 / (2 pi) = 0.124 per second, and the drift is 1.5 times that
    dx, dy = me._drift(20.0, ())
    assert dy == 0.0
    assert dx == pytest.approx(max(params.drift, follow * 1.5 * 0.52 / (2 * math.pi)))
    # a loop that grows slowly (5 robots in the next 20 s) drifts at the floor
    me.members = (1 << 45) - 1
    assert me._drift(40.0, wall) == (params.drift, 0.0)


def test_packed_positions_are_a_triangular_grid_round_the_centre() -> None:
    at = packed_positions(61, (10.0, 20.0), rng=np.random.default_rng(1), noise=0.0)
    d = np.hypot(*(at[:, None, :] - at[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert at.shape == (61, 2) and d.min() == pytest.approx(0.52)
    assert np.allclose(d.min(axis=1), 0.52)  # every robot has a neighbour at the spacing
    # the closest grid points: a disc of the grid's area (0.52^2 sqrt(3)/2 per robot)
    radius = math.sqrt(61 * 0.52**2 * math.sqrt(3) / 2 / math.pi)
    assert np.hypot(*(at - (10.0, 20.0)).T).max() < radius + 0.52
    noisy = packed_positions(61, (10.0, 20.0), rng=np.random.default_rng(1))
    assert 0.0 < np.abs(noisy - at).max() < 0.1


def test_sampling_a_run_leaves_its_trace_alone() -> None:
    plain = run_loop_formation(30, seed=1)
    sampled = run_loop_formation(30, seed=1, sample_every=5.0)
    assert sampled.result.digest() == plain.result.digest() and not plain.samples
    times = [s.time for s in sampled.samples]
    assert times == sorted(times) and times[0] == pytest.approx(5.0)
    assert sampled.samples[-1].size == 30 and sampled.samples[-1].turning == 1
    sizes = [s.size for s in sampled.samples]
    assert sizes[0] == 0 and sizes == sorted(sizes)  # no loop at 5 s; then it only grows
    assert not sampled.samples[0].simple and sampled.samples[0].turning == 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 4, 6])
def test_a_loop_grown_in_the_middle_of_a_gathered_swarm_never_folds(seed: int) -> None:
    # 300 robots packed at the centre, as a mission's loop stage starts. Climbers come from
    # every side, inside the young loop too; letting them in from wherever they asked (the
    # reference's rule, insert_beside off) folded these loops within 40 s (turning 2, 0 or
    # -1 at some second), and at 1,000 robots such a fold stayed for good (turning 2).
    n, side = 300, 58.0
    positions = packed_positions(n, (side / 2, side / 2), rng=np.random.default_rng([seed, 7]))
    cfg = SwarmConfig(robots=n, arena=(side, side), dormant=(0.0, 0.0))
    out = run_loop_formation(
        n, seed=seed, config=cfg, positions=positions,
        params=LoopFormationParams(home_leash=1.0), until=40.0, sample_every=1.0,
    )  # fmt: skip
    grown = [s for s in out.samples if s.size > 2]
    assert [(s.turning, s.simple) for s in grown] == [(1, True)] * len(grown)
    assert len(out.samples) == 40 and out.samples[-1].size >= 15  # it did grow


@pytest.mark.slow
def test_a_loop_grown_in_a_corner_stays_simple() -> None:
    # 200 robots packed in a disc at (35.5, 4) in the 39.5-wide arena (where a mission's
    # network may gather): without the drift this loop folded (turning 2; seed 1 at (4,
    # 4): 3), pressed into the walls as it grew
    n, side = 200, 39.5
    positions = packed_positions(n, (35.5, 4.0), rng=np.random.default_rng([5, 7]))
    roles = np.random.default_rng([5, 0x100F]).permutation(n).tolist()
    cfg = SwarmConfig(robots=n, arena=(side, side), dormant=(0.0, 0.0))
    out = run_loop_formation(
        n, seed=5, config=cfg, roles=roles, positions=positions,
        params=LoopFormationParams(home_leash=1.0), until=900.0,
    )  # fmt: skip
    assert out.completed and out.simple and out.turning == 1
    assert out.sides[0] > 0.35


def test_a_growing_loop_of_100_keeps_its_sides() -> None:
    # Without the crowding push the sides of a 100-robot loop shrank to 0.28-0.38 while
    # it grew (300 robots: 0.2, and the loop crumpled); seeds not used to set the push.
    out = run_loop_formation(100, seed=11)
    assert out.completed and out.simple and out.turning == 1
    assert out.sides[1] > 0.4


def test_a_stopped_robot_gives_up_a_done_hop_whose_ack_cannot_come() -> None:
    # a 1,000-robot loop stopped with 5 sides just beyond the radio's range (0.650-0.661):
    # their done hops' acks were lost and the hops were retransmitted for ever
    ctx = FakeContext(id=4)
    stage = on_loop(5, 3, 6, 7, ctx)
    token = RingToken("loop", 0, 1, "done", 4, 30.0, True)
    stage.message(ctx, 3, token)
    assert stage.state == "done" and stage.hop_pending
    patience = stage.params.done_patience
    sent = 0
    while ctx.now < patience - 1e-9:
        ctx.now = round(ctx.now + stage.params.rto, 9)
        ctx.clear()
        stage.timer(ctx, "ring:loop", None)
        sent += 1
        if ctx.now < patience - 1e-9:
            assert stage.hop_pending and ctx.sent == [(6, replace(token, hops=5))]
    assert sent == round(patience / stage.params.rto)
    assert not stage.hop_pending and not ctx.sent and "ring:loop" not in ctx.timers
    assert ctx.records[-1] == ("loop_done_hop_abandoned", {"right": 6})


def test_a_robot_still_on_the_loop_never_gives_up_a_wave_hop() -> None:
    # a counting hop belongs to a loop still moving: its right neighbour comes back in range
    ctx = FakeContext(id=4)
    stage = on_loop(5, 3, 6, 7, ctx)
    stage.message(ctx, 3, RingToken("loop", 0, 1, "count", 4, 0.0, True))
    assert stage.state == "on-loop" and stage.hop_pending
    for k in range(1, 201):
        ctx.now = k * stage.params.rto
        stage.timer(ctx, "ring:loop", None)
    assert stage.hop_pending and ctx.now > 3 * stage.params.done_patience


@pytest.mark.parametrize("robots", [3, 12, 30, 60, 100])
def test_the_small_demos_keep_their_arena(robots: int) -> None:
    # their traces (and the README's figures) were measured in 8 (N/30)^(1/1.3)
    assert loop_arena_side(robots) == round(8.0 * (robots / 30.0) ** (1.0 / 1.3), 3)


@pytest.mark.parametrize("robots", [110, 240, 300, 1000, 3000, 10000])
def test_a_large_demo_arena_holds_a_round_loop_with_room(robots: int) -> None:
    # 8 (N/30)^(1/1.3) grows as N^0.77: at 1,000 robots it was 118.7 against a round loop
    # 165.5 across, and the loop formed there wound round twice
    spacing = LoopFormationParams().spacing
    diameter = robots * spacing / math.pi
    assert loop_arena_side(robots) >= 1.2 * diameter - 1e-3
    assert loop_arena_side(robots, spacing=2 * spacing) >= 2.4 * diameter - 1e-3


def test_ordered_loop_with_loss() -> None:
    cfg = SwarmConfig(robots=30, arena=(8.0, 8.0), dormant=(0.0, 0.0), radio=RadioConfig(loss=0.1))
    out = run_loop_formation(30, seed=1, config=cfg)
    assert out.completed
    assert out.result.metrics["messages_lost"] > 0


def test_loop_formation_same_seed_same_trace() -> None:
    a = run_loop_formation(12, seed=3)
    b = run_loop_formation(12, seed=3)
    assert a.completed and a.result.digest() == b.result.digest()


def test_time_cap_reports_failure() -> None:
    out = run_loop_formation(30, seed=0, until=20.0)
    assert not out.completed and out.end_time is None


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2, 7))
def test_ordered_loop_n30_seeds(seed: int) -> None:
    assert run_loop_formation(30, seed=seed).completed


def test_second_pair_ack_is_cancelled() -> None:
    # the founder asked robot 9, then robot 3 (9 seemed gone); both accepted
    fctx = FakeContext(id=4)
    founder = LoopFormer(0, N)
    founder.start(fctx)
    founder.timer(fctx, "loop:wake", None)
    founder.message(fctx, 3, PairAck(12))
    assert (founder.left, founder.right) == (3, 3)
    fctx.clear()
    founder.message(fctx, 9, PairAck(17))
    assert fctx.sent == [(9, PairCancel())] and founder.right == 3
    # robot 9 goes back to wandering
    pctx = FakeContext(id=9)
    partner = LoopFormer(17, N)
    partner.start(pctx)
    partner.timer(pctx, "loop:wake", None)
    partner.message(pctx, 4, PairReq(0))
    assert partner.state == "on-loop"
    partner.message(pctx, 4, PairCancel())
    assert partner.state == "free" and partner.left == partner.right == -1
    # had the cancel been lost, its beacon makes the founder repeat it
    fctx.clear()
    founder.message(fctx, 9, LoopBeacon(17, 4, 4, 0, 0))
    assert fctx.sent == [(9, PairCancel())]


def test_lone_pair_member_leaves() -> None:
    ctx = FakeContext(id=9)
    stage = on_loop(17, 4, 4, 0, ctx)
    ctx.now = 10.0
    stage.tick(ctx)  # partner not sensed for 10 s > lost_pair
    assert stage.state == "free"


# ---- searching around home (missions) ---------------------------------------------------------


def test_free_robot_searches_out_and_back_around_home() -> None:
    from protocols.loop_formation.protocol import LoopFormationParams

    params = LoopFormationParams(home_leash=1.0, disperse=(0.0, 0.0))
    reach = N * params.spacing / (2 * 3.141592653589793)
    ctx = FakeContext(id=3, config=SwarmConfig(robots=N, arena=(100.0, 100.0)))
    stage = LoopFormer(5, N, params)
    stage.start(ctx)
    stage.timer(ctx, "loop:wake", None)
    assert stage.state == "free"
    x = y = 0.0  # the true position relative to home (the fake world has no walls)
    far, back = 0.0, 0
    for _ in range(2000):
        vx, vy = ctx.velocity
        ctx.now += params.poll
        x, y = x + vx * params.poll, y + vy * params.poll
        stage.tick(ctx)
        # dead reckoning is exact without walls
        assert abs(stage.home[0] + x) < 1e-9 and abs(stage.home[1] + y) < 1e-9
        dist = (x * x + y * y) ** 0.5
        far = max(far, dist)
        back += dist < 2 * params.spacing
    # out-and-back: never beyond the longest excursion (8 x the loop's radius), often home
    assert reach < far <= 8 * reach + params.poll
    assert back > 10
    # a loop robot sensed: it becomes home, and the excursions start short again
    stage._on_beacon(ctx, 7, LoopBeacon(1, 2, 3, 4, 0))
    ctx.neighbours = (nb(7, 0.5, 0.1),)
    stage.tick(ctx)
    assert stage.state == "climbing" and stage.home == (0.0, 0.0) and stage._trips == 0


def test_home_search_is_off_by_default() -> None:
    ctx = FakeContext(id=3, config=SwarmConfig(robots=N, arena=(100.0, 100.0)))
    stage = LoopFormer(5, N)
    stage.start(ctx)
    stage.timer(ctx, "loop:wake", None)
    for _ in range(50):
        ctx.now += 0.15
        stage.tick(ctx)
    assert stage._excursion is None and stage._trips == 0


def test_a_robot_that_lost_the_loop_searches_where_it_sensed_it() -> None:
    # without home_leash (the stand-alone scenario) a robot wanders until it first senses
    # the loop; from then on it searches round that place: a climber whose key drove out
    # of range used to drive off on the orbit's tangent, and at 100 robots (seeds 4, 5, 6)
    # such robots were still wandering when the founder presumed them crashed
    ctx = FakeContext(id=7, neighbours=(nb(1, 0.52, 0.0),))
    c = LoopFormer(6, N)
    c.start(ctx)
    c.state = "free"
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0))
    c.tick(ctx)
    assert c.state == "climbing" and c.key == 1
    ctx.neighbours = ()  # the key is out of range: chased, not found, free again
    while c.state == "climbing" and ctx.now < 6.0:
        ctx.now = round(ctx.now + 0.05, 2)
        c.tick(ctx)
    assert c.state == "free"
    c.home = (4.0, 3.0)  # it has driven 5 away since (dead reckoning)
    ctx.now += 0.15
    c.tick(ctx)
    vx, vy = ctx.velocity
    hx, hy = c.home  # (moved a little since, by its own odometry)
    assert abs(math.atan2(vy, vx) - math.atan2(hy, hx)) < 1e-9  # heading home
    assert abs(math.atan2(vy, vx) - math.atan2(3.0, 4.0)) < 0.1  # (not the orbit's -pi/2)


def test_a_robot_that_never_sensed_the_loop_wanders() -> None:
    ctx = FakeContext(id=7)
    c = LoopFormer(6, N)
    c.start(ctx)
    c.state = "free"
    c.home = (4.0, 3.0)
    heading = c.heading
    ctx.now = 0.2
    c.tick(ctx)
    assert math.isclose(math.atan2(*reversed(ctx.velocity)), math.atan2(heading[1], heading[0]))


def test_a_climber_whose_key_drove_out_of_range_heads_where_it_was() -> None:
    # a growing loop's robots move as fast as a climber: a key escapes its orbit; the
    # climber heads for where it last sensed the key (0.6 east) and climbs on once it
    # senses it again, instead of wandering off and starting its climb afresh
    ctx = FakeContext(id=7, neighbours=(nb(1, 0.6, 0.0),))
    c = climber(6, ctx, 1)
    c.message(ctx, 1, LoopBeacon(5, 0, 2, 9, 0))
    c.tick(ctx)
    ctx.neighbours = ()
    ctx.now = 0.05
    c.tick(ctx)
    assert c.state == "climbing" and c.key == 1
    vx, vy = ctx.velocity
    assert vx > 0.99 * ctx.config.speed and abs(vy) < 1e-9  # due east, at full speed
    ctx.now = 0.1
    ctx.neighbours = (nb(1, 0.55, 0.1),)
    c.tick(ctx)
    assert c.state == "climbing" and c.key == 1
    ctx.neighbours = ()
    ctx.now = 0.15 + c.params.lost_pair + 0.1  # out of time: wander
    c.tick(ctx)
    assert c.state == "free" and c.key == -1
