"""Waves around a loop: a token passed hop by hop to the right neighbour, reliably.

A loop robot knows only its two neighbours, so loop-wide facts ("every angle error is below
0.1", "the loop holds all N robots") are gathered by a token that one initiator sends to its
right; every robot folds its own value in and passes it on, and the initiator reads the
result when the token comes back from its left. Each hop is acknowledged and retransmitted
until acknowledged, so a wave survives message loss; tokens carry the initiator's wave number
so duplicates are dropped. The next hop is resolved at every retransmission, because a loop
may gain a robot between a sender and its right neighbour while a token is in flight.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from protocols.base import Context

__all__ = ["RingAck", "RingRelay", "RingToken"]


@dataclass(frozen=True, slots=True)
class RingToken:
    """A wave token.

    Attributes
    ----------
    channel : str
        Which relay it belongs to (several waves may share a robot).
    origin : int
        Initiator id.
    wave : int
        Initiator's wave number (grows).
    kind : str
        What the wave carries or announces (the protocol's vocabulary).
    hops : int
        Robots visited so far, the initiator excluded.
    value : float
        An aggregate folded in by every robot (for example the largest error).
    ok : bool
        A conjunction folded in by every robot.
    """

    channel: str
    origin: int
    wave: int
    kind: str
    hops: int = 0
    value: float = 0.0
    ok: bool = True


@dataclass(frozen=True, slots=True)
class RingAck:
    """Acknowledges the token ``(origin, wave)`` of ``channel`` to the sender of that hop."""

    channel: str
    origin: int
    wave: int


class RingRelay:
    """One robot's end of a wave channel.

    Parameters
    ----------
    channel : str
        Channel name; the timer of this relay is ``"ring:" + channel``.
    rto : float
        Retransmission time-out of an unacknowledged hop.
    """

    __slots__ = ("channel", "rto", "pending", "sent_at", "_seen", "_timer", "started")

    def __init__(self, channel: str, rto: float) -> None:
        self.channel = channel
        self.rto = rto
        self.pending: RingToken | None = None
        #: when the pending token was first sent (retransmissions do not move it)
        self.sent_at = 0.0
        self._seen: dict[int, int] = {}
        self._timer = "ring:" + channel
        #: wave number of the last wave this robot started as initiator (0 = none)
        self.started = 0

    @property
    def timer_name(self) -> str:
        """Name of the retransmission timer (route ``on_timer`` calls with it here)."""
        return self._timer

    def start(self, ctx: Context, right: int, kind: str, value: float = 0.0) -> RingToken:
        """Start a new wave as its initiator."""
        self.started += 1
        token = RingToken(self.channel, ctx.id, self.started, kind, 0, value, True)
        self._seen[ctx.id] = self.started
        self.forward(ctx, right, token)
        return token

    def forward(self, ctx: Context, right: int, token: RingToken) -> None:
        """Pass ``token`` to ``right`` and keep it until acknowledged."""
        self.pending = token
        self.sent_at = ctx.now
        ctx.send(right, token)
        ctx.set_timer(self._timer, self.rto)

    def retransmit(self, ctx: Context, right: int) -> None:
        """Timer fired: resend the pending token to the current right neighbour."""
        if self.pending is not None:
            ctx.send(right, self.pending)
            ctx.set_timer(self._timer, self.rto)

    def give_up(self, ctx: Context) -> None:
        """Stop retransmitting the pending token (the caller knows no ack can come)."""
        self.pending = None
        ctx.cancel_timer(self._timer)

    def receive(self, ctx: Context, sender: int, msg: object) -> RingToken | None:
        """Handle a token or an ack of this channel; return a token to act on, else None.

        A returned token has ``hops`` already counting this robot. The initiator gets its
        own token back once (``token.origin == ctx.id``) and must not forward it.
        """
        if isinstance(msg, RingAck):
            p = self.pending
            if (
                msg.channel == self.channel
                and p is not None
                and p.origin == msg.origin
                and p.wave == msg.wave
            ):
                self.pending = None
                ctx.cancel_timer(self._timer)
            return None
        if not isinstance(msg, RingToken) or msg.channel != self.channel:
            return None
        ctx.send(sender, RingAck(self.channel, msg.origin, msg.wave))
        if msg.origin == ctx.id:
            if msg.wave != self.started or self._seen.get(-1) == msg.wave:
                return None
            self._seen[-1] = msg.wave  # -1: the last wave of ours that came back
            return msg
        if msg.wave <= self._seen.get(msg.origin, 0):
            return None
        self._seen[msg.origin] = msg.wave
        return replace(msg, hops=msg.hops + 1)
