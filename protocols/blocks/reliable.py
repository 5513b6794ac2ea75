"""A reliable link layer over the lossy radio: sequence numbers, acks, retransmission.

Every payload to a neighbour travels in a :class:`Data` frame with a per-link sequence
number. The receiver acknowledges each frame it gets and hands a payload to its protocol
only the first time (duplicates are dropped by sequence number, so duplication and
reordering are harmless). The sender keeps unacknowledged frames and retransmits those
older than a retransmission time-out on its control ticks.

This is what turns "a message may be lost" into "a message to a live neighbour in range
arrives eventually", which wave algorithms such as echo need.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from protocols.base import Context

__all__ = ["Ack", "Data", "ReliableLinks"]


@dataclass(frozen=True, slots=True)
class Data:
    """A payload frame on one link."""

    seq: int
    payload: Any


@dataclass(frozen=True, slots=True)
class Ack:
    """Acknowledgement of the frame ``seq``."""

    seq: int


class ReliableLinks:
    """One robot's end of its reliable links.

    Parameters
    ----------
    rto : float
        Retransmission time-out: unacknowledged frames older than this are resent.
    """

    __slots__ = ("rto", "_next_seq", "_pending", "_seen", "retransmissions")

    def __init__(self, rto: float) -> None:
        self.rto = rto
        self._next_seq: dict[int, int] = {}
        self._pending: dict[int, dict[int, tuple[float, Any]]] = {}
        self._seen: dict[int, set[int]] = {}
        self.retransmissions = 0

    def send(self, ctx: Context, to: int, payload: Any) -> None:
        """Send ``payload`` to neighbour ``to`` until it is acknowledged."""
        seq = self._next_seq.get(to, 0)
        self._next_seq[to] = seq + 1
        self._pending.setdefault(to, {})[seq] = (ctx.now, payload)
        ctx.send(to, Data(seq, payload))

    def receive(self, ctx: Context, sender: int, msg: Any) -> Any | None:
        """Handle a link frame; return a payload that is new, else None."""
        if isinstance(msg, Ack):
            pending = self._pending.get(sender)
            if pending is not None:
                pending.pop(msg.seq, None)
            return None
        if not isinstance(msg, Data):
            return None
        ctx.send(sender, Ack(msg.seq))
        seen = self._seen.setdefault(sender, set())
        if msg.seq in seen:
            return None
        seen.add(msg.seq)
        return msg.payload

    def retransmit(self, ctx: Context) -> None:
        """Resend every frame unacknowledged for longer than the time-out."""
        now = ctx.now
        for to in sorted(self._pending):
            frames = self._pending[to]
            for seq in sorted(frames):
                sent_at, payload = frames[seq]
                if now - sent_at >= self.rto:
                    frames[seq] = (now, payload)
                    self.retransmissions += 1
                    ctx.send(to, Data(seq, payload))

    def forget(self, to: int) -> None:
        """Stop retransmitting to ``to`` (presumed crashed)."""
        self._pending.pop(to, None)

    @property
    def idle(self) -> bool:
        """Whether every frame sent has been acknowledged."""
        return not any(self._pending.values())
