"""API guards: send ids, shared messages, trace values; each error names robot and time."""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pytest

from swarm_des.config import SwarmConfig
from swarm_des.errors import ProtocolError
from swarm_des.guards import immutable_message_type, trace_value
from swarm_des.simulation import Simulation


@dataclass(frozen=True, slots=True)
class Frozen:
    k: int


@dataclass
class Loose:
    k: int


class Pair(NamedTuple):
    a: int
    b: float


class Colour(enum.Enum):
    RED = 1


class Once:
    """Robot 0 runs ``action(ctx)`` on its first tick; every robot logs what it gets."""

    def __init__(self, action: Any) -> None:
        self.action = action
        self.done = False
        self.got: list[tuple[int, Any]] = []

    def on_tick(self, ctx: Any) -> None:
        if ctx.id == 0 and not self.done:
            self.done = True
            self.action(ctx)

    def on_message(self, ctx: Any, sender: int, msg: Any) -> None:
        self.got.append((sender, msg))


def run(action: Any, n: int = 10) -> Simulation:
    config = SwarmConfig(robots=n, arena=(0.5, 0.5), dormant=(0.0, 0.0))
    sim = Simulation(config, lambda i: Once(action), seed=3)
    sim.run(until=0.5)
    return sim


@pytest.mark.parametrize("bad", [-10, -1, 10, 11, 10**9])
def test_send_to_an_id_out_of_range_names_robot_id_and_time(bad: int) -> None:
    with pytest.raises(ProtocolError, match=rf"robot 0 at t=[0-9.e-]+: send: no robot {bad}: "):
        run(lambda ctx: ctx.send(bad, Frozen(1)))


@pytest.mark.parametrize("bad", [2.7, "3", None])
def test_send_to_a_non_integer_id_is_refused_not_rounded(bad: Any) -> None:
    with pytest.raises(ProtocolError, match="send: robot id must be an integer"):
        run(lambda ctx: ctx.send(bad, Frozen(1)))


def test_send_to_a_numpy_integer_id_reaches_that_robot() -> None:
    sim = run(lambda ctx: ctx.send(np.int64(9), Frozen(5)))
    assert sim.protocols[9].got == [(0, Frozen(5))]
    assert all(not p.got for p in sim.protocols[:9])


def test_a_mutable_message_class_is_refused_on_its_first_send() -> None:
    with pytest.raises(ProtocolError, match="robot 0 at t=.*: send: a Loose message is mutable"):
        run(lambda ctx: ctx.broadcast(Loose(1)))
    with pytest.raises(ProtocolError, match="a dict message is mutable"):
        run(lambda ctx: ctx.send(1, {"k": 1}))


def test_an_error_raised_by_a_guard_inside_on_message_is_not_wrapped_twice() -> None:
    class Relay(Once):
        def on_message(self, ctx: Any, sender: int, msg: Any) -> None:
            ctx.send(-1, msg)

    config = SwarmConfig(robots=3, arena=(0.5, 0.5), dormant=(0.0, 0.0))
    sim = Simulation(config, lambda i: Relay(lambda ctx: ctx.broadcast(Frozen(1))), seed=3)
    with pytest.raises(ProtocolError) as info:
        sim.run(until=0.5)
    assert str(info.value).count("robot ") == 2  # "robot R at t=...: send: no robot -1"
    assert info.value.handler == "send"


@pytest.mark.parametrize(
    "kind", [int, str, tuple, frozenset, type(None), Frozen, Pair, Colour, bytes]
)
def test_immutable_message_types(kind: type) -> None:
    assert immutable_message_type(kind)


@pytest.mark.parametrize("kind", [dict, list, set, bytearray, Loose, np.ndarray, object])
def test_mutable_message_types(kind: type) -> None:
    assert not immutable_message_type(kind)


def test_a_class_may_declare_itself_immutable() -> None:
    class Sealed:
        __swarm_immutable__ = True

    assert immutable_message_type(Sealed)


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (np.float64(0.1), 0.1),
        (np.int64(7), 7),
        (np.bool_(True), True),
        ([1, (2, np.int32(3))], (1, (2, 3))),
        (Pair(1, 2.5), (1, 2.5)),
        (None, None),
        ("x", "x"),
    ],
)
def test_trace_values_are_converted_to_python_scalars_and_tuples(value: Any, expected: Any) -> None:
    out = trace_value(value)
    assert out == expected and type(out) is type(expected)
    json.dumps(out, allow_nan=False)  # what the trace writer will do with it


def test_a_numpy_float_is_written_as_the_same_bytes_as_the_python_float() -> None:
    x = 1 / 3
    assert json.dumps(trace_value(np.float64(x))) == json.dumps(x)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float32("nan"), (1, math.nan)])
def test_non_finite_trace_values_are_refused(value: Any) -> None:
    with pytest.raises(ValueError, match="not finite"):
        trace_value(value)


@pytest.mark.parametrize("value", [{"a": 1}, {1, 2}, np.zeros(2), object(), b"x"])
def test_non_json_trace_values_are_refused(value: Any) -> None:
    with pytest.raises(ValueError, match="is not a trace value"):
        trace_value(value)


@pytest.mark.parametrize("value", [math.nan, {"a": 1}, np.zeros(3)])
def test_record_refuses_a_bad_value_naming_robot_key_and_time(value: Any) -> None:
    with pytest.raises(ProtocolError, match=r"robot 0 at t=[0-9.e-]+: record: probe size="):
        run(lambda ctx: ctx.record("probe", ok=1, size=value))


def test_record_converts_numpy_values_and_the_trace_digest_sees_plain_values() -> None:
    def both(ctx: Any) -> None:
        ctx.record("probe", size=np.int64(4), error=np.float64(0.25), path=[1, 2])

    sim = run(both, n=2)
    (event,) = [e for e in sim.trace if e.kind == "probe"]
    assert event.data == (("error", 0.25), ("path", (1, 2)), ("size", 4))
    assert type(event.get("size")) is int


def test_set_state_refuses_a_label_that_is_not_a_str() -> None:
    with pytest.raises(ProtocolError, match="set_state: label must be a str"):
        run(lambda ctx: ctx.set_state(3))
