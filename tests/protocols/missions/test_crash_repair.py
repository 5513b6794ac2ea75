"""Crashes during a mission's loop formation and reshaping: repaired, or ended as stalled.

Small missions (12 robots, two shape options) keep these cheap. The crash times come from
the same mission run without crashes, so the tests do not depend on numbers copied by hand.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from protocols.missions.run import mission_config, run_mission
from swarm_des.config import Crash, FaultConfig
from swarm_des.shapes import catalogue_shape

N = 12
SEED = 2


@pytest.fixture(scope="module")
def shapes() -> list:
    return [catalogue_shape(s, N) for s in ("square", "circle")]


@pytest.fixture(scope="module")
def clean(shapes: list):
    out = run_mission(shapes, seed=SEED)
    assert out.completed
    return out


def crashed_run(shapes: list, robot: int, at: float, **kw):
    cfg = mission_config(N, shapes)
    cfg = replace(cfg, faults=FaultConfig(crashes=(Crash(robot=robot, time=at),)))
    return run_mission(shapes, seed=SEED, config=cfg, **kw)


def kinds(out) -> set[str]:
    return {e.kind for e in out.result.trace}


def joins(out) -> dict[int, float]:
    return {e.robot: e.time for e in out.result.trace if e.kind == "loop_join"}


def test_crash_of_a_loop_robot_is_bridged_and_the_mission_ends_with_n_minus_1(shapes, clean):
    loop = clean.stage_times["loop"]
    founder = clean.by_role[0]
    joined = joins(clean)
    # a robot that joined early (not the founder), crashed half-way to the loop's end
    robot = min((r for r in joined if r != founder), key=lambda r: (joined[r], r))
    at = round(0.5 * (joined[robot] + loop["end"]), 2)
    out = crashed_run(shapes, robot, at)
    assert out.completed and out.live == N - 1, out.stage_times
    assert out.result.stop_reason == "stop_when"
    assert {"loop_crash_presumed", "loop_bridge"} <= kinds(out)
    assert robot not in out.order and sorted(out.order) == sorted(set(range(N)) - {robot})
    # the done wave renumbered the loop: roles 0..N-2 in loop order
    assert out.roles_in_order and out.final_angle_error < 0.1


def test_crash_while_reshaping_resizes_the_shape(shapes, clean):
    reshape = clean.stage_times["reshape"]
    founder = clean.by_role[0]
    robot = clean.by_role[N // 2]
    assert robot != founder
    at = round(0.5 * (reshape["start"] + reshape["end"]), 2)
    out = crashed_run(shapes, robot, at)
    assert out.completed and out.live == N - 1, out.stage_times
    assert {"reshape_crash_presumed", "reshape_bridged", "reshape_resized"} <= kinds(out)
    assert out.final_angle_error < 0.1


def test_a_founder_crashed_before_any_loop_exists_ends_as_a_stall(shapes, clean):
    # nobody can tell that the founder, still wandering alone, crashed: no loop can form.
    # The run must not go on to its cap: the stall detector ends it and names the stage.
    founder = clean.by_role[0]
    at = round(clean.stage_times["loop"]["start"] + 0.5, 2)
    assert at < min(joins(clean).values())
    out = crashed_run(shapes, founder, at, stall=30.0, until=math.inf)
    assert not out.completed and out.result.stop_reason == "stalled"
    assert out.stall["stalled_stage"] == "loop" and out.stall["stall_limit"] == 30.0
    # on top of the limit, the founder's own wait for robots that never joined (60 s here)
    since, grace = out.stall["stalled_since"], out.stall["stall_grace"]
    assert grace == 60.0
    assert since is not None and since + 30.0 + grace <= out.result.sim_time <= since + 31.0 + grace
