"""Loop formation as a mission stage (``loop``): the robots climb into a loop in role
order; the stage ends on the wave that closes the loop, which hands each robot its two
loop neighbours."""

from __future__ import annotations

from protocols.base import Context, MissionMemory, StageSpec
from protocols.blocks.stage import StageProtocol
from protocols.loop_formation.protocol import LoopFormer

__all__ = ["LOOP"]


def _make(memory: MissionMemory) -> StageProtocol:
    def done(ctx: Context, left: int, right: int) -> None:
        memory.finish(left=left, right=right)

    plan = memory.plan
    return StageProtocol(LoopFormer(memory.role, len(plan.targets[0]), plan.loop, on_done=done))


LOOP = StageSpec(name="loop", make=_make, spread="wave")
