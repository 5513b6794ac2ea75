"""The messages of reshaping's crash repair (the waves are :mod:`protocols.blocks.ring`'s)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Bridge", "BridgeAck"]


@dataclass(frozen=True, slots=True)
class Bridge:
    """Broadcast by the left neighbour of a crashed robot: whoever had ``dead`` as its left
    neighbour, I am your left neighbour now."""

    dead: int


@dataclass(frozen=True, slots=True)
class BridgeAck:
    """The robot right of the crashed ``dead`` took the sender as its left neighbour."""

    dead: int
