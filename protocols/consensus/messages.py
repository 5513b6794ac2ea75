"""The messages of decision making: a robot's state broadcast and the commit."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

__all__ = ["Commit", "State"]


class State(NamedTuple):
    """A robot's state message: distribution, echoes, group report, known aborted wave.

    Every field is a snapshot the sender never changes afterwards (``p`` is read-only and
    ``echo`` a fresh dict per message), so all copies of a broadcast can share it. (A named
    tuple, not a frozen dataclass: one is built per broadcast, and a frozen dataclass's
    constructor costs four times as much.)
    """

    seq: int
    version: int
    p: Any  # the distribution: a read-only numpy array (or any sequence of floats)
    echo: dict[int, int]  # neighbour -> version of its distribution the sender holds
    group: Any  # GroupReport on a graph, ArcReport on a loop
    aborted: tuple[int, int]
    fixed: bool = False  # the sender's distribution will never change again (stubborn)
    #: the latest time the sender knows of at which a robot of its part presumed a
    #: neighbour crashed or took one back (-inf: none): a part cut off learns it is cut
    cut: float = -math.inf


@dataclass(frozen=True, slots=True)
class Commit:
    """Wave ``k`` succeeded: every robot commits ``decision``."""

    k: tuple[int, int]
    decision: int
