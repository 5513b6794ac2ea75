"""Crash suspicion by silence: the failure detector of the termination and finality waves.

A robot that has heard from a neighbour and then hears nothing from it for ``limit``
seconds presumes it crashed (crash-stop faults). Protocols send state or digests
periodically, so a live neighbour in range is silent that long only if every message in a
row was lost, or if a partition cut the link for longer than ``limit``: the detector cannot
tell a long partition from a crash. A presumed-crashed neighbour that speaks again is taken
back. Neighbours never heard from are suspected only once the protocol said when it
expected to hear from them (:meth:`SilenceWatch.expect`): where every robot starts at
once, a neighbour that never speaks has crashed before it could.
"""

from __future__ import annotations

import math

__all__ = ["SilenceWatch"]


class SilenceWatch:
    """One robot's record of when it last heard from each neighbour.

    Parameters
    ----------
    limit : float
        Seconds of silence after which a neighbour is presumed crashed (0 = never).

    Examples
    --------
    >>> w = SilenceWatch(3.0)
    >>> w.heard(4, 0.0)
    False
    >>> w.silent((4, 5), 2.0), w.silent((4, 5), 3.5)
    ([], [4])
    >>> w.heard(4, 4.0)  # it spoke again: take it back
    True
    """

    __slots__ = ("limit", "last", "dropped")

    def __init__(self, limit: float) -> None:
        self.limit = limit
        self.last: dict[int, float] = {}
        self.dropped: set[int] = set()

    def expect(self, neighbours: tuple[int, ...], now: float) -> None:
        """Start the clock for neighbours not heard from yet, as if heard at ``now``."""
        for j in neighbours:
            self.last.setdefault(j, now)

    def heard(self, j: int, now: float) -> bool:
        """Note a message from ``j``; True if ``j`` had been presumed crashed."""
        self.last[j] = now
        if j in self.dropped:
            self.dropped.discard(j)
            return True
        return False

    def silent(self, neighbours: tuple[int, ...], now: float) -> list[int]:
        """The neighbours newly presumed crashed at ``now``."""
        if self.limit <= 0:
            return []
        since = now - self.limit
        last = self.last
        out = [j for j in neighbours if last.get(j, math.inf) < since]
        self.dropped.update(out)
        return out
