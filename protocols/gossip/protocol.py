"""Gossip-max: every robot learns the largest id in its connected component.

Two variants:

* **Static robots** (:class:`EchoMax`): echo with extinction (Chang's echo algorithm, one
  wave per robot, the wave of a larger id extinguishing smaller ones) over reliable links.
  Exactly one wave completes in each connected component: that of its largest id. Its
  initiator therefore *knows* it is the maximum and that every robot has joined its wave,
  and floods a DONE that tells every robot the answer and that it is final. This is real
  termination detection: a robot stops only when the result is known to be global.
* **Moving robots** (:class:`GossipMax`): plain epidemic gossip, re-broadcast on every
  tick so it survives loss. Components change as robots move, so there is no termination
  to detect; the observer measures when every robot knows the global maximum.
"""

from __future__ import annotations

import math
from typing import Any

from protocols.base import Context, Protocol
from protocols.blocks.announce import Announce
from protocols.blocks.reliable import ReliableLinks
from protocols.gossip.messages import Best, Done, Wave

__all__ = ["Best", "Done", "EchoMax", "GossipMax", "Wave"]


class EchoMax(Protocol):
    """Echo-with-extinction election on static robots.

    Parameters
    ----------
    rto : float
        Retransmission time-out of the reliable links.

    Attributes
    ----------
    best : int
        Largest id this robot has heard of (its current wave, ``caw``).
    done : bool
        Whether the robot has learned that ``best`` is final.
    """

    def __init__(self, rto: float = 0.2) -> None:
        self.links = ReliableLinks(rto)
        self.news = Announce()  # the elected leader, told reliably to every neighbour
        self.neighbours: tuple[int, ...] = ()
        self.best = -1
        self.father: int | None = None
        self.received = 0
        self.done = False
        self.done_at = math.nan

    def on_start(self, ctx: Context) -> None:
        # Neighbours are the robots sensed within radio range; the graph is static.
        rc = ctx.config.comm_range
        self.neighbours = tuple(n.id for n in ctx.sense() if n.dist <= rc)
        self.best = ctx.id
        ctx.set_state("electing")
        if not self.neighbours:
            self._finish(ctx, ctx.id)
            return
        for j in self.neighbours:
            self.links.send(ctx, j, Wave(ctx.id))

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        payload = self.links.receive(ctx, sender, msg)
        if isinstance(payload, Wave):
            self._on_wave(ctx, sender, payload.origin)
        elif isinstance(payload, Done) and not self.done:
            self._finish(ctx, payload.leader, skip=sender)

    def _on_wave(self, ctx: Context, sender: int, origin: int) -> None:
        if self.done or origin < self.best:
            return  # extinguished: a larger wave is already here
        if origin > self.best:
            self.best, self.father, self.received = origin, sender, 0
            for j in self.neighbours:
                if j != sender:
                    self.links.send(ctx, j, Wave(origin))
        self.received += 1
        if self.received == len(self.neighbours):
            if origin == ctx.id:
                self._finish(ctx, ctx.id)
            else:
                assert self.father is not None
                self.links.send(ctx, self.father, Wave(origin))

    def _finish(self, ctx: Context, leader: int, skip: int | None = None) -> None:
        self.done, self.best, self.done_at = True, leader, ctx.now
        ctx.set_state("done")
        ctx.record("done", leader=leader)
        self.news.tell(ctx, self.links, self.neighbours, Done(leader), skip=skip)

    def on_tick(self, ctx: Context) -> None:
        self.links.retransmit(ctx)
        if self.done and self.links.idle:
            ctx.pause_ticks()  # nothing left to say: let the run become quiescent


class GossipMax(Protocol):
    """Epidemic max-gossip on moving robots (random headings, fresh every ``turn`` s)."""

    def __init__(self, turn: float = 1.0) -> None:
        self.turn = turn
        self.best = -1

    def on_start(self, ctx: Context) -> None:
        self.best = ctx.id
        self._new_heading(ctx)
        ctx.broadcast(Best(self.best))

    def _new_heading(self, ctx: Context) -> None:
        a = ctx.rng.uniform(0.0, 2.0 * math.pi)
        s = ctx.config.speed
        ctx.set_velocity(s * math.cos(a), s * math.sin(a))
        ctx.set_timer("turn", self.turn)

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        self._new_heading(ctx)

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        if isinstance(msg, Best) and msg.value > self.best:
            self.best = msg.value
            ctx.set_state("informed")
            ctx.broadcast(Best(self.best))

    def on_tick(self, ctx: Context) -> None:
        ctx.broadcast(Best(self.best))
