"""Loop reshaping as a mission stage (``reshape``): the ordered loop deforms to the
decided shape; the stage ends on the reshaper's own ``done`` wave."""

from __future__ import annotations

from protocols.base import Context, MissionMemory, StageSpec
from protocols.blocks.stage import StageProtocol
from protocols.reshape.protocol import LoopReshaper

__all__ = ["RESHAPE"]


def _make(memory: MissionMemory) -> StageProtocol:
    def done(ctx: Context) -> None:
        # a loop that lost robots while reshaping was bridged and renumbered (resize wave)
        memory.finish(left=reshaper.left, right=reshaper.right, role=reshaper.role, size=reshaper.n)

    plan = memory.plan
    option = max(memory.decision, 0)
    targets = plan.targets_for(option, memory.size)

    def resize(size: int) -> tuple[float, ...]:
        return plan.targets_for(option, size)

    reshaper = LoopReshaper(
        memory.left, memory.right, memory.role, targets, plan.reshape, on_done=done, resize=resize
    )
    return StageProtocol(reshaper)


RESHAPE = StageSpec(name="reshape", make=_make, spread="wave")
