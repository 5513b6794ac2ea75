"""Aggregation as a mission stage: into one network (``aggregate``) or one loop
(``aggregate-loop``).

Each starts a new cycle: the robots forget what they learnt, draw a random heading and a
dormant time as at t = 0, and the stage ends for a robot when its own group-size estimate
has equalled N for the grace period (``detected_at``). The loop variant hands on the
robot's two loop neighbours.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from protocols.aggregation.chain import ChainAggregation
from protocols.aggregation.protocol import AggregationProtocol
from protocols.base import MissionMemory, StageSpec

__all__ = ["AGGREGATE", "AGGREGATE_LOOP"]


def _detected(protocol: Any) -> bool:
    return protocol.detected_at is not None


def _loop_neighbours(protocol: Any, memory: MissionMemory, robot_id: int) -> None:
    memory.left, memory.right = int(protocol.cl), int(protocol.cr)


AGGREGATE = StageSpec(
    name="aggregate",
    make=lambda m: AggregationProtocol(m.plan.aggregation, seed=m.seed_robot),
    begin="wake",
    done=_detected,
    new_cycle=True,
)

AGGREGATE_LOOP = StageSpec(
    name="aggregate-loop",
    make=lambda m: ChainAggregation(
        replace(m.plan.aggregation, formation="loop"), seed=m.seed_robot
    ),
    begin="wake",
    done=_detected,
    harvest=_loop_neighbours,
    new_cycle=True,
)
