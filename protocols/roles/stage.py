"""Role assignment as mission stages: by claims on the network (``roles``), by tickets to
role homes on a labelled tree (``tree-roles``), and by one wave around the loop that hands
out the loop order (``order``) or the roles themselves (``ring-roles``).

``roles`` ends when the robot learns the assignment is final; the ring waves end when the
token has passed the robot, and spread on their own (robot 0 starts them, a design
parameter as the consensus root is).
"""

from __future__ import annotations

from typing import Any

from protocols.base import Context, MissionMemory, StageSpec
from protocols.blocks.stage import StageProtocol
from protocols.roles.protocol import ClaimLedger, RolesRobot
from protocols.roles.ring import RingRoles
from protocols.roles.tree import TreeRolesRobot

__all__ = ["ORDER", "RING_ROLES", "ROLES", "TREE_ROLES"]


def _final(protocol: Any) -> bool:
    return bool(protocol.final)


def _take_role(protocol: Any, memory: MissionMemory, robot_id: int) -> None:
    memory.role = int(protocol.role_of(robot_id))  # -1: released (presumed crashed)


def _take_tree_role(protocol: Any, memory: MissionMemory, robot_id: int) -> None:
    memory.role = int(protocol.own_role)


def _ring_wave(memory: MissionMemory, learnt: str) -> StageProtocol:
    def got(ctx: Context, value: int) -> None:
        memory.finish(**{learnt: value})

    root = memory.robot_id == 0
    return StageProtocol(RingRoles(memory.left, memory.right, root, got, memory.plan.reshape.rto))


def _claims_robot(memory: MissionMemory) -> RolesRobot:
    """The stage's robot, with the ledger its run's robots share in this stage."""
    key = f"roles.claims@{memory.index}"  # one ledger per roles stage (cycles repeat it)
    claims = memory.shared.get(key)
    if claims is None:
        claims = memory.shared[key] = ClaimLedger()
    return RolesRobot(memory.plan.roles, claims=claims)


ROLES = StageSpec(
    name="roles",
    make=_claims_robot,
    done=_final,
    harvest=_take_role,
    needs_role=True,
)

TREE_ROLES = StageSpec(
    name="tree-roles",
    make=lambda m: TreeRolesRobot(m.plan.tree_roles),
    done=lambda protocol: bool(protocol.closed),  # final, and no item for others to route
    harvest=_take_tree_role,
    needs_role=True,
    crash_safe=False,  # a crashed robot cuts its subtree off
)

ORDER = StageSpec(name="order", make=lambda m: _ring_wave(m, "order"), spread="wave")

RING_ROLES = StageSpec(name="ring-roles", make=lambda m: _ring_wave(m, "role"), spread="wave")
