"""Decision making as mission stages: on the sensed network (``decide``), on the loop
(``decide-loop``), and the shifted role consensus on the loop (``roles-loop``).

Each waits the plan's ``settle`` time so that the whole swarm has stopped before the
network is sensed, and ends at the robot's commit. A robot that hears an ``Advance`` with
the decision (or the common role offset) takes it instead.
"""

from __future__ import annotations

from typing import Any

from protocols.base import MissionMemory, StageSpec
from protocols.consensus.loop import LoopRobot
from protocols.consensus.protocol import ConsensusParams, ConsensusRobot

__all__ = ["DECIDE", "DECIDE_LOOP", "ROLES_LOOP"]


def _params(memory: MissionMemory) -> ConsensusParams:
    plan = memory.plan
    return plan.consensus or ConsensusParams(decisions=max(2, len(plan.targets)))


def _committed(protocol: Any) -> bool:
    return protocol.committed >= 0


def _take_decision(protocol: Any, memory: MissionMemory, robot_id: int) -> None:
    if protocol.committed >= 0:
        memory.decision = int(protocol.committed)


def _take_offset(protocol: Any, memory: MissionMemory, robot_id: int) -> None:
    if protocol.committed >= 0:
        memory.offset = int(protocol.committed)
        memory.role = int(protocol.role)


def _adopt_decision(memory: MissionMemory, decision: int, offset: int) -> bool:
    if decision < 0:
        return False
    memory.decision = decision
    return True


def _adopt_offset(memory: MissionMemory, decision: int, offset: int) -> bool:
    if offset < 0 or memory.order < 0:
        return False
    memory.offset = offset
    memory.role = (offset + memory.order) % len(memory.plan.targets[0])
    return True


DECIDE = StageSpec(
    name="decide",
    make=lambda m: ConsensusRobot(_params(m)),
    begin="settle",
    done=_committed,
    harvest=_take_decision,
    adopt=_adopt_decision,
)

DECIDE_LOOP = StageSpec(
    name="decide-loop",
    make=lambda m: LoopRobot(_params(m), m.left, m.right, 0, roles=False),
    begin="settle",
    done=_committed,
    harvest=_take_decision,
    adopt=_adopt_decision,
)

ROLES_LOOP = StageSpec(
    name="roles-loop",
    make=lambda m: LoopRobot(
        ConsensusParams(decisions=len(m.plan.targets[0])), m.left, m.right, m.order, roles=True
    ),
    begin="settle",
    done=_committed,
    harvest=_take_offset,
    adopt=_adopt_offset,
    needs_role=True,
)
