"""The messages of loop formation: beacons of the loop, pairing, insertion handshakes."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "InsertAck",
    "InsertNack",
    "InsertReq",
    "LoopBeacon",
    "LoopBridge",
    "LoopBridgeAck",
    "PairAck",
    "PairCancel",
    "PairNack",
    "PairReq",
    "SetLeft",
    "SetLeftAck",
]


#: No wall sensed yet (the ``walls`` field of a beacon).
NO_WALLS = (-math.inf, -math.inf, -math.inf, -math.inf)


@dataclass(frozen=True, slots=True)
class LoopBeacon:
    """A loop robot's periodic broadcast: what climbers need, and the membership set."""

    role: int
    left: int
    right: int
    right_role: int
    members: int  # bitmask of the loop's robot ids (grow-only)
    dead: int = 0  # bitmask of the robots presumed crashed (grow-only; crash-stop faults)
    founder: bool = False  # the sender counts the loop (role 0, or it took over)
    #: bitmask of the robots that have asked a loop robot for a slot (grow-only): alive and
    #: on their way in, so the founder's wait for absent robots starts again
    reached: int = 0
    #: the latest time any loop robot sensed each wall (+x, -x, +y and -y inward normal;
    #: -inf: never): relayed round the loop, so the whole loop drifts off the walls it grows
    #: against (``LoopFormationParams.drift``)
    walls: tuple[float, float, float, float] = NO_WALLS


@dataclass(frozen=True, slots=True)
class PairReq:
    """The founder asks a free robot to form a 2-robot loop."""

    role: int


@dataclass(frozen=True, slots=True)
class PairAck:
    """A free robot accepts to pair with the founder."""

    role: int


@dataclass(frozen=True, slots=True)
class PairNack:
    """The robot is not free."""


@dataclass(frozen=True, slots=True)
class PairCancel:
    """The founder paired with another robot meanwhile: the acker is free again."""


@dataclass(frozen=True, slots=True)
class InsertReq:
    """A climber asks its key for the slot between the key and ``right``."""

    role: int
    right: int


@dataclass(frozen=True, slots=True)
class InsertAck:
    """The key let the climber in: its neighbours are now (key, ``right``)."""

    right: int
    right_role: int


@dataclass(frozen=True, slots=True)
class InsertNack:
    """Refused: the key's right neighbour is ``right`` (re-test the slot against it)."""

    right: int
    right_role: int


@dataclass(frozen=True, slots=True)
class SetLeft:
    """From a robot just inserted to its right neighbour: your left is ``left``, not ``old``.

    With ``bridge`` the sender closes the loop around ``old``, which crashed.
    """

    left: int
    old: int
    bridge: bool = False


@dataclass(frozen=True, slots=True)
class SetLeftAck:
    """Acknowledges :class:`SetLeft`."""

    left: int


@dataclass(frozen=True, slots=True)
class LoopBridge:
    """Broadcast by the left neighbour of a robot presumed crashed: who has ``dead`` as its
    left neighbour? (The crashed robot's last beacon may name another: someone may have
    climbed in since, or a ``SetLeft`` may still be on its way.)"""

    dead: int


@dataclass(frozen=True, slots=True)
class LoopBridgeAck:
    """The sender (role ``role``) has the crashed ``dead`` as its left neighbour."""

    dead: int
    role: int
