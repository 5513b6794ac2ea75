"""Tests of the missions: stage contexts, transitions, full runs, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analysis.animation import animation_path
from protocols.blocks.ring import RingToken
from protocols.missions.protocol import (
    FULL,
    FULL_TREE,
    LOOP_FIRST,
    LOOP_FIRST_WAVE,
    Advance,
    MissionPlan,
    MissionRobot,
    StageContext,
)
from protocols.missions.run import mission_config, run_mission
from protocols.roles.ring import RingRoles
from swarm_des.cli import main
from swarm_des.config import RadioConfig
from swarm_des.shapes import CATALOGUE, catalogue_shape
from swarm_des.testing import FakeContext


@pytest.fixture(scope="module")
def shapes30() -> list:
    return [catalogue_shape(s, 30) for s in CATALOGUE]


def plan_for(shapes: list, stages: tuple[str, ...] = FULL) -> MissionPlan:
    from protocols.missions.protocol import shape_targets

    targets, names = shape_targets(shapes)
    return MissionPlan(targets=targets, names=names, stages=stages)


# ---- stage context ---------------------------------------------------------------------------


def test_stage_context_namespaces_timers_and_wraps_messages() -> None:
    ctx = FakeContext(id=3)
    wrap = MissionPlan(targets=((1.0,) * 3,), names=("x",)).envelopes()[1]
    sctx = StageContext(ctx, 1, wrap)
    sctx.set_timer("beacon", 0.5)
    assert "1:beacon" in ctx.timers and sctx.has_timer("beacon")
    sctx.send(4, "hello")
    sctx.broadcast("all")
    assert ctx.sent == [(4, wrap("hello"))] and ctx.broadcasts == [wrap("all")]
    assert type(ctx.sent[0][1]).__name__ == "DecideMsg"  # per-stage message counters
    sctx.link(7)
    sctx.close()
    assert "1:beacon" not in ctx.timers and 7 not in ctx.links
    sctx.set_velocity(1.0, 0.0)
    sctx.send(4, "late")
    assert ctx.velocity == (0.0, 0.0) and len(ctx.sent) == 1


def test_messages_for_a_later_stage_wait_and_laggards_are_told() -> None:
    plan = plan_for([catalogue_shape("square", 8)])
    robot = MissionRobot(plan, 5)
    ctx = FakeContext(id=5, config=mission_config(8, [catalogue_shape("square", 8)]))
    robot.on_init(ctx)
    robot.on_start(ctx)
    wraps = plan.envelopes()
    robot.on_message(ctx, 2, wraps[2]("claim for later"))
    assert robot.buffer == [(2, 2, "claim for later")]
    # a neighbour announces that the decision is made: jump to role assignment
    robot.on_message(ctx, 2, Advance(2, 0))
    assert robot.stage == "roles" and robot.decision == 0
    assert Advance(1, -1) in ctx.broadcasts and Advance(2, 0) in ctx.broadcasts
    ctx.clear()
    robot.on_message(ctx, 9, wraps[0]("old aggregation beacon"))
    assert ctx.sent == [(9, Advance(2, 0))]  # the laggard is told where the swarm is


def test_ring_roles_assign_loop_order() -> None:
    got: dict[int, int] = {}
    root_ctx = FakeContext(id=0)
    root = RingRoles(2, 1, True, lambda c, r: got.__setitem__(c.id, r))
    root.start(root_ctx)
    token = root_ctx.sent[-1][1]
    assert got == {0: 0} and root_ctx.sent[-1][0] == 1
    ctx1 = FakeContext(id=1)
    nxt = RingRoles(0, 2, False, lambda c, r: got.__setitem__(c.id, r))
    nxt.message(ctx1, 0, token)
    assert got[1] == 1 and ctx1.sent[-1][0] == 2
    last = RingRoles(1, 0, False, lambda c, r: got.__setitem__(c.id, r))
    ctx2 = FakeContext(id=2)
    last.message(ctx2, 1, ctx1.sent[-1][1])
    assert got[2] == 2
    assert all(not isinstance(m, RingToken) for _to, m in ctx2.sent)  # no hop back to root


# ---- full runs -------------------------------------------------------------------------------


def check_outcome(out, shapes: list) -> None:
    assert out.completed, out.stage_times
    assert out.roles_in_order and out.simple
    assert out.final_angle_error < 0.1
    assert out.shape == shapes[out.decided].name
    times = out.stage_times
    names = list(times)
    for a, b in zip(names, names[1:], strict=False):
        assert times[a]["first_detected"] <= times[b]["start"] + 1e-9
    for t in times.values():
        # the robots cannot know before the global predicate holds (the observer samples it
        # every control period, so it may see it up to one period late)
        assert t["observer_done"] is not None and t["observer_done"] <= t["end"] + 0.06


def test_full_mission_n30(shapes30: list) -> None:
    out = run_mission(shapes30, seed=1)
    check_outcome(out, shapes30)
    assert list(out.stage_times) == list(FULL)


def test_loop_first_mission_n30(shapes30: list) -> None:
    out = run_mission(shapes30, seed=0, mission="loop-first")
    check_outcome(out, shapes30)
    assert list(out.stage_times) == list(LOOP_FIRST)


def test_loop_first_wave_variant_n30(shapes30: list) -> None:
    out = run_mission(shapes30, seed=3, mission="loop-first-wave")
    check_outcome(out, shapes30)
    assert list(out.stage_times) == list(LOOP_FIRST_WAVE)


@pytest.mark.parametrize("seed", [1, 5])
def test_full_mission_with_the_tree_role_assignment_n30(shapes30: list, seed: int) -> None:
    # the tree-roles stage ends on Done (every robot knows its role), not on a robot's own
    # role: a final robot that left at once would drop the items it routes for others
    out = run_mission(shapes30, seed=seed, mission="full-tree")
    check_outcome(out, shapes30)
    assert list(out.stage_times) == list(FULL_TREE)
    assert out.result.metrics["messages_lost"] < 1000  # no link left retransmitting for ever


def test_the_tree_role_assignment_refuses_crashes_in_a_mission(shapes30: list) -> None:
    from swarm_des.config import Crash, FaultConfig
    from swarm_des.errors import ConfigError

    cfg = mission_config(30, shapes30, faults=FaultConfig(crashes=(Crash(robot=3, time=5.0),)))
    with pytest.raises(ConfigError, match="tree-roles stage does not survive crashes"):
        run_mission(shapes30, seed=1, config=cfg, mission="full-tree")


def test_mission_same_seed_same_trace() -> None:
    shapes = [catalogue_shape(s, 12) for s in ("square", "circle")]
    a = run_mission(shapes, seed=2)
    b = run_mission(shapes, seed=2)
    assert a.completed and a.result.digest() == b.result.digest()


def test_mission_time_cap_is_a_failure(shapes30: list) -> None:
    out = run_mission(shapes30, seed=1, until=100.0)
    assert not out.completed and out.result.stop_reason == "until"


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3, 4])
def test_full_mission_n30_seeds(shapes30: list, seed: int) -> None:
    check_outcome(run_mission(shapes30, seed=seed), shapes30)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_loop_first_n30_seeds(shapes30: list, seed: int) -> None:
    check_outcome(run_mission(shapes30, seed=seed, mission="loop-first"), shapes30)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2])
def test_full_mission_with_loss(shapes30: list, seed: int) -> None:
    # The acceptance is statistical (>= 16 of 20 seeds); seed 1 is the one known failure of
    # seeds 0-19: its loop formed in a corner, the wall guard squeezed it and it tangled.
    cfg = mission_config(30, shapes30, radio=RadioConfig(loss=0.1))
    out = run_mission(shapes30, seed=seed, config=cfg, until=1500.0)
    check_outcome(out, shapes30)
    assert out.result.metrics["messages_lost"] > 1000


# ---- CLI -------------------------------------------------------------------------------------


def test_cli_full_json_and_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    square = tmp_path / "my-square.csv"
    pts = catalogue_shape("square", 12).points
    square.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in pts.tolist()))
    rc = main(
        [
            "run",
            "full",
            "--robots",
            "12",
            "--shapes",
            f"circle,{square}",
            "--json",
            "--quiet",
            "--seed",
            "2",
            "--snapshot-interval",
            "5",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    summary = json.loads(capsys.readouterr().out)
    assert rc == 0
    for key in (
        "robots",
        "seed",
        "mission",
        "completed",
        "shape",
        "stage_times",
        "final_angle_error",
        "messages_sent",
        "wall_s",
    ):
        assert key in summary
    assert summary["completed"] is True and summary["shape"] in ("circle", "my-square")
    assert set(summary["stage_times"]) == set(FULL)
    files = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"summary.json", "trace.jsonl", "final_shape.png", "graph.parquet"} <= files
    # the output plug-ins (registered entry points) draw the animation and the replay
    assert {animation_path(".", "animation").name, "replay.html"} <= files


def test_cli_full_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "full", "--robots", "30", "--shapes", "star,blob", "--quiet"]) == 2
    assert "neither a catalogue name" in capsys.readouterr().err
    assert main(["run", "loop-first", "--robots", "30", "--shapes", "star,star", "--quiet"]) == 2
    assert "must differ" in capsys.readouterr().err
    assert main(["run", "full", "--robots", "30", "--cycles", "0", "--quiet"]) == 2
    assert "--cycles: must be >= 1" in capsys.readouterr().err


def test_cli_full_with_the_tree_role_assignment(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "t"
    argv = ["run", "full", "--robots", "12", "--shapes", "square,circle", "--roles-method"]
    assert main([*argv, "tree", "--seed", "2", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["mission"] == "full-tree" and doc["completed"]
    assert "tree-roles" in doc["stage_times"]
    assert main(["run", "full", "--config", str(out / "config.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["digest"] == doc["digest"]
    # loop-first assigns its roles on the loop: no such flag there
    assert main(["run", "loop-first", "--robots", "12", "--roles-method", "tree"]) == 2
    capsys.readouterr()


def test_cli_loop_first(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(
        [
            "run",
            "loop-first",
            "--robots",
            "12",
            "--shapes",
            "circle,square",
            "--json",
            "--quiet",
            "--seed",
            "1",
        ]
    )
    summary = json.loads(capsys.readouterr().out)
    assert rc == 0 and summary["completed"] is True and summary["mission"] == "loop-first"
    assert set(summary["stage_times"]) == set(LOOP_FIRST)


def test_mission_repeats_its_cycle() -> None:
    from protocols.missions.protocol import cycle_stages

    assert cycle_stages(("a", "b"), 2) == ("a", "b", "a@2", "b@2")
    with pytest.raises(ValueError, match="cycles: must be >= 1"):
        cycle_stages(("a",), 0)
    shapes = [catalogue_shape(s, 12) for s in ("square", "circle")]
    out = run_mission(shapes, seed=2, cycles=2)
    assert out.completed
    assert list(out.stage_times) == list(FULL) + [f"{s}@2" for s in FULL]
    first, second = out.stage_times["reshape"], out.stage_times["aggregate@2"]
    assert first["first_detected"] <= second["start"]


def test_aggregation_is_not_stalled_while_its_quiet_wait_may_still_run(shapes30: list) -> None:
    # 300 robots: 299 waited in one group for the last free robot's search for more than
    # the 300 s limit. While aggregating, the limit grows by the quiet-group wait of the
    # smallest dominant group: with a 0.5 s limit the first 60 s do not stall
    from protocols.aggregation.protocol import AggregationParams, quiet_wait

    out = run_mission(shapes30, seed=1, until=60.0, stall=0.5)
    assert out.result.stop_reason == "until", out.stall
    wait = quiet_wait(AggregationParams(), mission_config(30, shapes30), 16)
    assert out.stall["stall_grace"] == pytest.approx(wait) and wait > 100.0
