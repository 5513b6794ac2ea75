"""Tests of loop reshaping: geometry rules, the wave relay, the protocol, full runs, the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from protocols.blocks.ring import RingAck, RingRelay, RingToken
from protocols.reshape.protocol import LoopReshaper, ReshapeParams
from protocols.reshape.run import (
    _centred,
    default_arena,
    initial_loop,
    run_reshape,
    shape_arena,
    start_loop,
)
from protocols.rules import loop_geometry as G
from swarm_des.cli import main
from swarm_des.errors import ConfigError
from swarm_des.shapes import CATALOGUE, catalogue_shape, get_shape, load_shape
from swarm_des.testing import FakeContext
from swarm_des.world import Neighbour

LOOP_DATA = Path(__file__).resolve().parents[2] / "data" / "loop-data"  # tests/data


# ---- geometry rules --------------------------------------------------------------------------


def test_interior_angle_convention() -> None:
    assert G.interior_angle(0.0, 1.0, 1.0, 0.0) == pytest.approx(math.pi / 2)
    # swapping the neighbours gives the reflex complement
    assert G.interior_angle(1.0, 0.0, 0.0, 1.0) == pytest.approx(3 * math.pi / 2)
    assert G.interior_angle(-1.0, 0.0, 1.0, 0.0) == pytest.approx(math.pi)


def test_sma_bend_term_opens_a_too_small_angle() -> None:
    # right angle, target 2.5 rad: the robot must move so that its angle grows
    lx, ly, rx, ry = 0.0, 0.52, 0.52, 0.0
    fb = G.sma_feedback(lx, ly, rx, ry, 2.5, 0.52)
    step = 0.01
    moved = G.interior_angle(
        lx - step * fb.fx, ly - step * fb.fy, rx - step * fb.fx, ry - step * fb.fy
    )
    assert fb.angle == pytest.approx(math.pi / 2)
    assert moved > fb.angle


def test_sma_springs_pull_to_spacing() -> None:
    # straight line at the right angle but sides too long: pulled towards... both, cancel
    fb = G.sma_feedback(-1.0, 0.0, 1.0, 0.0, math.pi, 0.52)
    assert fb.fx == pytest.approx(0.0) and fb.fy == pytest.approx(0.0)
    # one side long, one at spacing: move towards the far neighbour
    fb = G.sma_feedback(-1.0, 0.0, 0.52, 0.0, math.pi, 0.52)
    assert fb.fx < 0 and fb.fy == pytest.approx(0.0)


def test_sma_guard_fades_bending() -> None:
    free = G.sma_feedback(0.0, 0.63, 0.63, 0.0, 2.5, 0.52)
    guarded = G.sma_feedback(0.0, 0.63, 0.63, 0.0, 2.5, 0.52, guard=(0.55, 0.62))
    springs = G.sma_feedback(0.0, 0.63, 0.63, 0.0, math.pi / 2, 0.52)
    assert (guarded.fx, guarded.fy) == pytest.approx((springs.fx, springs.fy))
    assert (free.fx, free.fy) != pytest.approx((springs.fx, springs.fy))


def test_orbit_velocity_is_ccw_and_keeps_radius() -> None:
    # key straight to the east at the orbit radius: move north... no: CCW around the key
    # seen from the key we are to the west, so CCW goes south
    vx, vy = G.orbit_velocity(0.52, 0.0, 0.52, 1.0)
    assert (vx, vy) == pytest.approx((0.0, -1.0))
    far = G.orbit_velocity(2.0, 0.0, 0.52, 1.0)
    near = G.orbit_velocity(0.2, 0.0, 0.52, 1.0)
    assert far == pytest.approx((1.0, 0.0)) and near == pytest.approx((-1.0, 0.0))


def test_between_and_slot_offset() -> None:
    assert G.between(3, 5, 9, 30) and not G.between(3, 3, 9, 30)
    assert G.between(28, 29, 2, 30) and G.between(28, 0, 2, 30) and not G.between(28, 5, 2, 30)
    assert G.slot_offset(2, 28, 30) == 4
    assert G.wrap(3 * math.pi) == pytest.approx(-math.pi)


# ---- the wave relay --------------------------------------------------------------------------


def test_ring_relay_acks_dedups_and_retransmits() -> None:
    a, b = FakeContext(id=1), FakeContext(id=2)
    ra, rb = RingRelay("t", 0.1), RingRelay("t", 0.1)
    tok = RingToken("t", 0, 1, "probe", 0, 0.5, True)
    got = ra.receive(a, 0, tok)
    assert got is not None and got.hops == 1
    assert a.sent[-1] == (0, RingAck("t", 0, 1))
    assert ra.receive(a, 0, tok) is None  # duplicate: acked again, not acted on
    assert a.sent[-1] == (0, RingAck("t", 0, 1))
    ra.forward(a, 2, got)
    assert "ring:t" in a.timers
    ra.retransmit(a, 7)  # the right neighbour changed meanwhile: resend to the new one
    assert a.sent[-1] == (7, got)
    assert rb.receive(b, 1, got) is not None
    ra.receive(a, 2, RingAck("t", 0, 1))
    assert ra.pending is None and "ring:t" not in a.timers
    assert ra.receive(a, 0, RingToken("u", 0, 2, "probe")) is None  # other channel


def test_ring_initiator_gets_its_wave_back_once() -> None:
    ctx = FakeContext(id=5)
    relay = RingRelay("t", 0.1)
    tok = relay.start(ctx, 6, "probe", 0.0)
    back = RingToken("t", 5, tok.wave, "probe", 3, 0.2, True)
    assert relay.receive(ctx, 4, back) == back
    assert relay.receive(ctx, 4, back) is None


# ---- the stage on a fake context -------------------------------------------------------------


def neighbours(left: tuple[float, float], right: tuple[float, float]) -> tuple[Neighbour, ...]:
    return (
        Neighbour(1, left[0], left[1], math.hypot(*left)),
        Neighbour(2, right[0], right[1], math.hypot(*right)),
    )


def test_reshaper_tick_moves_along_feedback_and_tracks_error() -> None:
    targets = [math.pi / 2] * 4
    stage = LoopReshaper(1, 2, 0, targets, ReshapeParams(stretch=False))
    ctx = FakeContext(id=0, neighbours=neighbours((0.0, 0.52), (0.52, 0.0)))
    stage.start(ctx)
    assert "reshape:wave" in ctx.timers and ctx.links == {1, 2}
    stage.tick(ctx)
    assert stage.error == pytest.approx(0.0)
    assert ctx.velocity == pytest.approx((0.0, 0.0))
    ctx.neighbours = neighbours((0.0, 0.52), (0.45, 0.26))  # angle 60 degrees: too sharp
    stage.tick(ctx)
    assert stage.error == pytest.approx(math.pi / 6, abs=1e-3)
    assert stage.window == pytest.approx(math.pi / 6, abs=1e-3)
    assert ctx.velocity != (0.0, 0.0)


def test_reshaper_lost_neighbour_blocks_termination() -> None:
    stage = LoopReshaper(1, 2, 3, [2.0] * 4)
    ctx = FakeContext(id=0, neighbours=neighbours((0.0, 0.52), (0.52, 0.0))[:1])
    stage.tick(ctx)
    assert math.isinf(stage.error) and math.isinf(stage.window)


def test_reshaper_wave_switches_phases_and_stops() -> None:
    stage = LoopReshaper(1, 2, 3, [2.0] * 4)
    ctx = FakeContext(id=0, neighbours=neighbours((0.0, 0.52), (0.52, 0.0)))
    stage.tick(ctx)
    assert stage.phase == "stretch"
    stage.message(ctx, 1, RingToken("reshape", 9, 1, "reshape", 2, 0.01, True))
    assert stage.phase == "reshape" and ctx.state == "reshape:reshape"
    fwd = ctx.sent[-1]
    assert fwd[0] == 2 and fwd[1].value >= 0.01 and fwd[1].hops == 3
    stage.message(ctx, 1, RingToken("reshape", 9, 2, "done", 2, 0.0, True))
    assert stage.finished and ctx.velocity == (0.0, 0.0)
    assert ("reshape_done", {"role": 3, "error": stage.error}) in ctx.records
    assert not stage.message(ctx, 1, "unrelated")


def test_initiator_declares_done_only_below_detect() -> None:
    stage = LoopReshaper(1, 2, 0, [math.pi / 2] * 4, ReshapeParams(stretch=False))
    ctx = FakeContext(id=0, neighbours=neighbours((0.0, 0.52), (0.52, 0.0)))
    stage.start(ctx)
    stage.tick(ctx)
    stage.timer(ctx, "reshape:wave", None)
    wave = ctx.sent[-1][1]
    stage.message(ctx, 1, RingToken("reshape", 0, wave.wave, "reshape", 3, 0.09, True))
    assert stage.phase == "reshape"  # 0.09 > detect 0.08: another wave
    stage.timer(ctx, "reshape:wave", None)
    wave = ctx.sent[-1][1]
    stage.message(ctx, 1, RingToken("reshape", 0, wave.wave, "reshape", 3, 0.05, True))
    assert stage.phase == "done" and ctx.sent[-1][1].kind == "done"


# ---- full simulations ------------------------------------------------------------------------


def test_initial_loop_is_a_permuted_simple_loop() -> None:
    pos, order = initial_loop(20, 0.52, (8.0, 8.0), np.random.default_rng(0))
    assert sorted(order) == list(range(20))
    loop = pos[order]
    sides = np.hypot(*(np.roll(loop, -1, 0) - loop).T)
    assert sides.max() < 0.65 and sides.min() > 0.35


def test_an_initial_loop_larger_than_the_arena_is_refused_by_name() -> None:
    with pytest.raises(ConfigError, match=r"arena: the initial loop of 20 robots spans .* 3 x 3"):
        initial_loop(20, 0.52, (3.0, 3.0), np.random.default_rng(0))


@pytest.mark.slow
def test_the_default_arena_grows_to_hold_a_long_initial_loop() -> None:
    # `run reshape --robots 300 --shape airplane --seed 1` failed: its random loop spans
    # 53.3 units, the arena sized for the shape and the loop's circle 52.656
    shape = catalogue_shape("airplane", 300)
    params = ReshapeParams()
    loop, order = start_loop(300, params.spacing, 1)
    span = float(np.max(loop.max(axis=0) - loop.min(axis=0)))
    assert span > shape_arena(shape, params)[0]  # the arena it had before
    arena = default_arena(shape, params, 1)
    assert arena[0] >= span + 3.0
    pos, _ = _centred(loop, order, arena)
    assert pos.min() > 0.0 and pos.max() < arena[0]


@pytest.mark.parametrize("name", ["star", "K"])
def test_reshape_to_catalogue_shape_n30(name: str) -> None:
    out = run_reshape(catalogue_shape(name, 30), seed=3)
    assert out.completed, out
    assert out.final_angle_error < 0.1
    assert out.observer_time is not None and out.detect_time is not None
    assert out.observer_time <= out.detect_time <= out.end_time


def test_reshape_to_user_csv(tmp_path: Path) -> None:
    # a user's shape: a random equilateral polygon written as CSV (16 nodes, arbitrary side)
    from swarm_des.shapes import random_loop

    pts = random_loop(16, np.random.default_rng(5), roughness=0.6).points * 2.5
    path = tmp_path / "blob.csv"
    path.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in pts.tolist()))
    out = run_reshape(load_shape(path, robots=16), seed=1)
    assert out.completed and out.final_angle_error < 0.1


def test_reshape_survives_message_loss() -> None:
    from swarm_des.config import RadioConfig, SwarmConfig

    shape = catalogue_shape("triangle", 30)
    cfg = SwarmConfig(
        robots=30, arena=(11.0, 11.0), dormant=(0.0, 0.0), radio=RadioConfig(loss=0.2)
    )
    out = run_reshape(shape, seed=2, config=cfg)
    assert out.completed
    assert out.result.metrics["messages_lost"] > 0


def test_reshape_same_seed_same_trace() -> None:
    shape = catalogue_shape("square", 30)
    a = run_reshape(shape, seed=4)
    b = run_reshape(shape, seed=4)
    c = run_reshape(shape, seed=5)
    assert a.result.digest() == b.result.digest()
    assert a.result.digest() != c.result.digest()


def test_reshape_fails_honestly_when_unreachable() -> None:
    # the time cap is far too short: the run must report failure, not success
    out = run_reshape(catalogue_shape("hand", 30), seed=0, until=5.0)
    assert not out.completed and out.end_time is None


@pytest.mark.slow
@pytest.mark.parametrize("name", CATALOGUE)
def test_reshape_every_catalogue_shape_n30(name: str) -> None:
    out = run_reshape(catalogue_shape(name, 30), seed=11)
    assert out.completed, (name, out.final_angle_error)


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["30-1", "30-4", "30-7"])
def test_reshape_to_reference_random_polygons(stem: str) -> None:
    path = LOOP_DATA / f"{stem}.csv"
    out = run_reshape(get_shape(path, 30), seed=2)
    assert out.completed


# ---- CLI -------------------------------------------------------------------------------------


def test_cli_reshape_json_and_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(
        [
            "run",
            "reshape",
            "--robots",
            "20",
            "--shape",
            "square",
            "--json",
            "--quiet",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    summary = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert summary["completed"] is True and summary["shape"] == "square"
    assert summary["final_angle_error"] < 0.1
    for key in ("robots", "seed", "messages_sent", "wall_s", "observer_goal_s"):
        assert key in summary
    files = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"summary.json", "trace.jsonl", "snapshots.parquet", "final_shape.png"} <= files


def test_cli_reshape_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "reshape", "--robots", "30", "--shape", "blob", "--quiet"]) == 2
    assert "neither a catalogue name" in capsys.readouterr().err
    path = tmp_path / "tri.csv"
    path.write_text("x,y\n0,0\n1,0\n0.5,0.8660254\n")
    assert main(["run", "reshape", "--robots", "30", "--shape", str(path), "--quiet"]) == 2
    assert "wrong count" in capsys.readouterr().err
