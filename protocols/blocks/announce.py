"""Announce a final fact (a commit, a final assignment, an elected leader) to every neighbour.

Once a robot knows something that will never change, its neighbours must learn it even
if copies are lost or they were still asleep when it was first said (a dormant robot's
radio is off: see :mod:`protocols.base`). Two ways, one block:

* **By broadcast until heard back** (:meth:`Announce.say`, then :meth:`Announce.repeat`
  every period): hearing a neighbour announce the same fact means it knows, so no
  acknowledgement message is needed; the robot stops repeating once every neighbour has
  been heard (:meth:`Announce.known_around`), and may then go quiet.
* **By reliable unicast** (:meth:`Announce.tell`): one copy per neighbour over
  :class:`~protocols.blocks.reliable.ReliableLinks`, retransmitted until acknowledged; for
  protocols that already hold reliable links to every neighbour.

Examples
--------
>>> from swarm_des.testing import FakeContext
>>> ctx, news = FakeContext(id=1), Announce()
>>> news.say(ctx, "commit 3")
>>> news.repeat(ctx, (0, 2), "commit 3")   # nobody heard back yet: said again
False
>>> news.heard_from(0); news.heard_from(2)
>>> news.repeat(ctx, (0, 2), "commit 3")   # everyone around knows
True
>>> len(ctx.broadcasts)
2
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from protocols.base import Context
from protocols.blocks.reliable import ReliableLinks

__all__ = ["Announce"]


class Announce:
    """One robot's announcement of one fact, and who around it is known to have it."""

    __slots__ = ("heard",)

    def __init__(self) -> None:
        self.heard: set[int] = set()

    def heard_from(self, sender: int) -> None:
        """``sender`` announced the fact too, so it knows it."""
        self.heard.add(sender)

    def known_around(self, neighbours: Iterable[int]) -> bool:
        """Whether every one of ``neighbours`` has been heard announcing the fact."""
        heard = self.heard
        return all(j in heard for j in neighbours)

    def say(self, ctx: Context, msg: Any) -> None:
        """Broadcast the announcement now (the first time, as soon as the fact is known)."""
        ctx.broadcast(msg)

    def repeat(self, ctx: Context, neighbours: Iterable[int], msg: Any) -> bool:
        """Broadcast ``msg`` again unless every neighbour is known to have the fact.

        Returns
        -------
        bool
            True (and nothing sent) once everyone around knows.
        """
        if self.known_around(neighbours):
            return True
        ctx.broadcast(msg)
        return False

    def tell(
        self,
        ctx: Context,
        links: ReliableLinks,
        neighbours: Iterable[int],
        msg: Any,
        skip: int | None = None,
    ) -> None:
        """Send ``msg`` reliably to every neighbour but ``skip`` (who told us)."""
        for j in neighbours:
            if j != skip:
                links.send(ctx, j, msg)
