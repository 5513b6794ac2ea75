"""A reliable link layer over the lossy radio: sequence numbers, acks, retransmission.

Every payload to a neighbour travels in a :class:`Data` frame with a per-link sequence
number. The receiver acknowledges each frame it gets and hands a payload to its protocol
only the first time (duplicates are dropped by sequence number, so duplication and
reordering are harmless). The sender keeps unacknowledged frames and retransmits those
older than a retransmission time-out on its control ticks.

This is what turns "a message may be lost" into "a message to a live neighbour in range
arrives eventually", which wave algorithms such as echo need.

With ``delayed_acks`` the receiver owes its acknowledgements instead of sending each at
once: the next frame it sends to that neighbour carries them (:class:`AckedData`), and
:meth:`ReliableLinks.pay_acks` sends the rest as one :class:`Acks` message. A protocol
that sends in batches anyway (the tree role assignment) then sends fewer messages (16 %
fewer there: most acks still go alone, one message per neighbour); it must call
:meth:`~ReliableLinks.pay_acks` soon after it receives (well within the sender's ``rto``,
or the sender retransmits needlessly).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from protocols.base import Context

__all__ = ["Ack", "AckedData", "Acks", "Data", "ReliableLinks"]


@dataclass(frozen=True, slots=True)
class Data:
    """A payload frame on one link."""

    seq: int
    payload: Any


@dataclass(frozen=True, slots=True)
class Ack:
    """Acknowledgement of the frame ``seq``."""

    seq: int


@dataclass(frozen=True, slots=True)
class AckedData:
    """A payload frame that also acknowledges the frames ``acks`` of the other direction."""

    seq: int
    payload: Any
    acks: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Acks:
    """Acknowledgement of the frames ``seqs``."""

    seqs: tuple[int, ...]


class ReliableLinks:
    """One robot's end of its reliable links.

    Parameters
    ----------
    rto : float
        Retransmission time-out: unacknowledged frames older than this are resent.
    delayed_acks : bool
        Owe acknowledgements and send them with the next frame to the same neighbour, or
        with :meth:`pay_acks`, rather than one :class:`Ack` per frame at once.
    """

    __slots__ = (
        "rto", "delayed", "_next_seq", "_pending", "_seen", "_owed", "retransmissions",
    )  # fmt: skip

    def __init__(self, rto: float, delayed_acks: bool = False) -> None:
        self.rto = rto
        self.delayed = delayed_acks
        self._next_seq: dict[int, int] = {}
        self._pending: dict[int, dict[int, tuple[float, Any]]] = {}
        self._seen: dict[int, set[int]] = {}
        self._owed: dict[int, list[int]] = {}  # delayed acks: neighbour -> frames owed
        self.retransmissions = 0

    def send(self, ctx: Context, to: int, payload: Any) -> None:
        """Send ``payload`` to neighbour ``to`` until it is acknowledged."""
        seq = self._next_seq.get(to, 0)
        self._next_seq[to] = seq + 1
        self._pending.setdefault(to, {})[seq] = (ctx.now, payload)
        ctx.send(to, self._frame(to, seq, payload))

    def _frame(self, to: int, seq: int, payload: Any) -> Data | AckedData:
        """The frame of ``payload`` to ``to``, with the acks owed to ``to`` if delayed."""
        owed = self._owed.pop(to, None) if self.delayed else None
        return Data(seq, payload) if owed is None else AckedData(seq, payload, tuple(owed))

    def pay_acks(self, ctx: Context) -> None:
        """Send every acknowledgement still owed, one :class:`Acks` per neighbour."""
        owed, self._owed = self._owed, {}
        for to in sorted(owed):
            ctx.send(to, Acks(tuple(owed[to])))

    @property
    def owing(self) -> bool:
        """Whether acknowledgements are owed (delayed acks only)."""
        return bool(self._owed)

    def _acked(self, sender: int, seqs: tuple[int, ...]) -> None:
        pending = self._pending.get(sender)
        if pending is not None:
            for seq in seqs:
                pending.pop(seq, None)
            if not pending:  # only links with frames in flight are kept (retransmit's scan)
                del self._pending[sender]

    def receive(self, ctx: Context, sender: int, msg: Any) -> Any | None:
        """Handle a link frame; return a payload that is new, else None."""
        if isinstance(msg, Ack):
            self._acked(sender, (msg.seq,))
            return None
        if isinstance(msg, Acks):
            self._acked(sender, msg.seqs)
            return None
        if isinstance(msg, AckedData):
            self._acked(sender, msg.acks)
        elif not isinstance(msg, Data):
            return None
        if self.delayed:
            owed = self._owed.get(sender)
            if owed is None:
                self._owed[sender] = [msg.seq]
            else:
                owed.append(msg.seq)
        else:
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
            # a link's frames were added in sequence order and a resend keeps its place,
            # so the dict's order is the ascending order
            for seq in frames:
                sent_at, payload = frames[seq]
                if now - sent_at >= self.rto:
                    frames[seq] = (now, payload)
                    self.retransmissions += 1
                    ctx.send(to, self._frame(to, seq, payload))

    def forget(self, to: int) -> None:
        """Stop retransmitting to ``to`` (presumed crashed)."""
        self._pending.pop(to, None)

    @property
    def idle(self) -> bool:
        """Whether every frame sent has been acknowledged."""
        return not self._pending  # (a link whose frames are all acknowledged is dropped)
