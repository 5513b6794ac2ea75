"""Loop formation as a mission stage (``loop``): the robots climb into a loop in role
order; the stage ends on the wave that closes the loop, which hands each robot its two
loop neighbours, its role on the loop and the loop's size (fewer than N if robots crashed)."""

from __future__ import annotations

from protocols.base import Context, MissionMemory, StageSpec
from protocols.blocks.stage import StageProtocol
from protocols.loop_formation.protocol import LoopFormer

__all__ = ["LOOP"]


def _make(memory: MissionMemory) -> StageProtocol:
    def done(ctx: Context, left: int, right: int) -> None:
        # the done wave renumbered the loop (the same roles unless robots crashed)
        memory.finish(left=left, right=right, role=former.new_role, size=former.size)

    plan = memory.plan
    former = LoopFormer(memory.role, len(plan.targets[0]), plan.loop, on_done=done)
    return StageProtocol(former)


LOOP = StageSpec(name="loop", make=_make, spread="wave")
