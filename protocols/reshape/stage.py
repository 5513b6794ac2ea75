"""Loop reshaping as a mission stage (``reshape``): the ordered loop deforms to the
decided shape; the stage ends on the reshaper's own ``done`` wave."""

from __future__ import annotations

from protocols.base import Context, MissionMemory, StageSpec
from protocols.blocks.stage import StageProtocol
from protocols.reshape.protocol import LoopReshaper

__all__ = ["RESHAPE"]


def _make(memory: MissionMemory) -> StageProtocol:
    def done(ctx: Context) -> None:
        memory.finish()

    plan = memory.plan
    targets = plan.targets[max(memory.decision, 0)]
    return StageProtocol(
        LoopReshaper(memory.left, memory.right, memory.role, targets, plan.reshape, on_done=done)
    )


RESHAPE = StageSpec(name="reshape", make=_make, spread="wave")
