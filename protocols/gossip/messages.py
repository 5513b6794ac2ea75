"""The messages of max-id gossip: echo-wave tokens, the election's result, gossip."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Best", "Done", "Wave"]


@dataclass(frozen=True, slots=True)
class Wave:
    """A token of the echo wave started by ``origin`` (forward or echo)."""

    origin: int


@dataclass(frozen=True, slots=True)
class Done:
    """The wave of ``leader`` completed: ``leader`` is the component's maximum."""

    leader: int


@dataclass(frozen=True, slots=True)
class Best:
    """Gossip of the largest id known to the sender."""

    value: int
