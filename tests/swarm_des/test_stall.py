"""The stall detector: a run with no progress ends as ``stalled``, and names what stalled."""

from __future__ import annotations

import math

import pytest

from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.runner import prepare
from swarm_des.simulation import Simulation
from swarm_des.stall import StallWatch


class _Beeper:
    """Changes its state label every tick until ``quiet_at``, then keeps busy doing nothing."""

    def __init__(self, quiet_at: float) -> None:
        self.quiet_at = quiet_at
        self.ticks = 0

    def on_tick(self, ctx) -> None:
        self.ticks += 1
        if ctx.now < self.quiet_at:
            ctx.set_state(f"s{self.ticks}")


def _sim(quiet_at: float) -> Simulation:
    return Simulation(
        SwarmConfig(robots=3, dormant=(0.0, 0.0)), lambda i: _Beeper(quiet_at), seed=1
    )


def _labels(sim: Simulation) -> tuple[str, ...]:
    return tuple(r.state for r in sim.robots)


def test_run_without_progress_ends_stalled_after_the_limit() -> None:
    sim = _sim(quiet_at=4.0)
    watch = StallWatch(_labels, 5.0, lambda s: "beeping", every=0.1)
    result = sim.run(until=math.inf, stall=watch)
    assert result.stop_reason == "stalled"
    # the last label change is just before 4 s (seen at the next look, every 0.1 s); the
    # stall is declared 5 s after it
    assert 3.5 <= watch.since <= 4.1
    assert watch.since + 5.0 <= result.sim_time <= watch.since + 5.0 + 0.3
    assert watch.report() == {
        "stall_limit": 5.0,
        "stalled_stage": "beeping",
        "stalled_since": watch.since,
    }


def test_a_grace_lengthens_the_limit_in_the_state_that_asks_for_it() -> None:
    # a stage whose own time-out is longer than the limit waits that long unchanged
    sim = _sim(quiet_at=4.0)
    watch = StallWatch(_labels, 5.0, every=0.1, grace=lambda s: 7.0)
    result = sim.run(until=math.inf, stall=watch)
    assert result.stop_reason == "stalled"
    assert watch.since + 12.0 <= result.sim_time <= watch.since + 12.0 + 0.3
    assert watch.report()["stall_grace"] == 7.0


def test_progressing_run_is_not_stalled() -> None:
    sim = _sim(quiet_at=math.inf)
    watch = StallWatch(_labels, 1.0)
    result = sim.run(until=20.0, stall=watch)
    assert result.stop_reason == "until"
    assert watch.report()["stalled_stage"] is None


def test_infinite_run_needs_a_stall_detector() -> None:
    with pytest.raises(ConfigError, match="stall detector"):
        _sim(1.0).run(until=math.inf)


@pytest.mark.parametrize("after", [0.0, -1.0, math.inf, math.nan, True])
def test_stall_limit_must_be_a_finite_positive_time(after: float) -> None:
    with pytest.raises(ValueError, match="StallWatch.after"):
        StallWatch(_labels, after)


def test_until_inf_is_accepted_only_with_a_stall_detector() -> None:
    assert prepare(["run", "full", "--until", "inf"]).args.until == math.inf
    with pytest.raises(ConfigError, match="--until: must be a finite time"):
        prepare(["run", "gossip", "--until", "inf"])
    with pytest.raises(ConfigError, match="--stall: must be a finite time"):
        prepare(["run", "full", "--until", "inf", "--stall", "inf"])
