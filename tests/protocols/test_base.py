"""The contracts of protocols/base.py: every context satisfies Context, and alike."""

from __future__ import annotations

import inspect

import pytest

from protocols.base import Context, Protocol
from protocols.missions.protocol import STAGES, MissionPlan, MissionRobot, StageContext
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.robot import RobotContext
from swarm_des.simulation import Simulation
from swarm_des.testing import FakeContext


def _contexts() -> dict[str, object]:
    sim = Simulation(SwarmConfig(robots=3, arena=(2.0, 2.0)), lambda i: Protocol(), seed=0)
    real = sim.robots[0]
    assert isinstance(real, RobotContext)
    return {
        "RobotContext": real,
        "FakeContext": FakeContext(),
        "StageContext": StageContext(FakeContext(), 0, tuple),
    }


CONTEXTS = _contexts()
MEMBERS = [
    name
    for name, value in vars(Context).items()
    if not name.startswith("_") and (callable(value) or isinstance(value, property))
]


@pytest.mark.parametrize("name", sorted(CONTEXTS))
def test_every_context_satisfies_the_protocol(name: str) -> None:
    assert isinstance(CONTEXTS[name], Context)


@pytest.mark.parametrize("name", sorted(CONTEXTS))
@pytest.mark.parametrize("member", MEMBERS)
def test_methods_take_the_same_parameters(name: str, member: str) -> None:
    want = getattr(Context, member)
    got = getattr(type(CONTEXTS[name]), member, None)
    assert got is not None, f"{name} lacks {member}"
    if isinstance(want, property):
        assert isinstance(got, property) or not callable(got), f"{name}.{member} is no property"
        return
    assert list(inspect.signature(got).parameters) == list(inspect.signature(want).parameters)


def test_a_non_context_is_refused() -> None:
    assert not isinstance(object(), Context)


@pytest.mark.parametrize("name", ["RobotContext", "FakeContext"])
def test_timers_behave_alike(name: str) -> None:
    ctx = _contexts()[name]
    handle = ctx.set_timer("t", 0.5, data=7)
    assert (handle.name, handle.data, handle.cancelled) == ("t", 7, False)
    assert handle.due == pytest.approx(ctx.now + 0.5)
    assert ctx.has_timer("t")
    again = ctx.set_timer("t", 1.0)
    assert handle.cancelled and not again.cancelled  # a timer set again replaces the old
    assert ctx.cancel_timer("t") and not ctx.has_timer("t") and again.cancelled
    assert not ctx.cancel_timer("t")
    with pytest.raises(ValueError, match="delay must be >= 0"):
        ctx.set_timer("u", -1.0)


def test_fake_timer_cancel_forgets_it() -> None:
    ctx = FakeContext()
    ctx.set_timer("t", 1.0).cancel()
    assert not ctx.has_timer("t") and "t" not in ctx.timers


def test_missions_refuse_an_unregistered_stage() -> None:
    plan = MissionPlan(targets=((1.0, 1.0, 1.0),), names=("x",), stages=("aggregate", "dance"))
    with pytest.raises(ConfigError, match=r"MissionPlan.stages: must name registered stages"):
        MissionRobot(plan, 0)


def test_the_registry_names_every_stage_by_its_spec() -> None:
    assert all(spec.name == name for name, spec in STAGES.items())
    assert {"aggregate", "decide", "roles", "loop", "reshape"} <= set(STAGES)
