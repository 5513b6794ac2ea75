"""The radio: broadcast and unicast within range, latency, loss, duplication, partitions.

A send looks up the receivers in range *at send time*. Each copy is then decided on its
own: cut by a partition, lost with the loss probability, or scheduled for delivery after
a latency drawn from the model (and, with the duplication probability, delivered a second
time after an independent latency). A delivery is one entry on simpy's event heap whose
callback calls the receiver's handler; there is no process per message.

Counting, per message kind and in total::

    copies + duplicated == delivered + lost + in_flight

where ``copies`` is the number of (message, receiver) pairs the sends reached, and
``lost`` counts copies or deliveries that never reached a handler (loss, partition,
receiver crashed or asleep).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from heapq import heappush
from typing import TYPE_CHECKING, Any

import numpy as np
from simpy.events import NORMAL

from swarm_des.errors import ProtocolError
from swarm_des.guards import immutable_message_type
from swarm_des.latency import parse_latency
from swarm_des.rng import BufferedUniform
from swarm_des.schedule import CopyInfo

if TYPE_CHECKING:
    import simpy

    from swarm_des.config import SwarmConfig
    from swarm_des.schedule import ScheduleSource
    from swarm_des.world import World

__all__ = ["DeliveryRecord", "MessageCounters", "Radio"]

LOSS_REASONS = ("loss", "partition", "range", "crashed", "asleep")


@dataclass
class MessageCounters:
    """Message counts, in total and by kind (the message's class name)."""

    sent: int = 0
    copies: int = 0
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    in_flight: int = 0
    lost_by_reason: dict[str, int] = field(default_factory=lambda: dict.fromkeys(LOSS_REASONS, 0))
    by_kind: dict[str, dict[str, int]] = field(default_factory=dict)

    def kind(self, name: str) -> dict[str, int]:
        """The per-kind counter dict for ``name``, created on first use."""
        entry = self.by_kind.get(name)
        if entry is None:
            entry = self.by_kind[name] = dict.fromkeys(
                ("sent", "copies", "delivered", "lost", "duplicated"), 0
            )
        return entry

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready copy, kinds in sorted order."""
        return {
            "sent": self.sent,
            "copies": self.copies,
            "delivered": self.delivered,
            "lost": self.lost,
            "duplicated": self.duplicated,
            "lost_by_reason": dict(self.lost_by_reason),
            "by_kind": {k: dict(v) for k, v in sorted(self.by_kind.items())},
        }


@dataclass(frozen=True, slots=True)
class DeliveryRecord:
    """One copy's fate, kept only when the radio's message log is on (tests, debugging)."""

    msg_id: int
    kind: str
    sender: int
    receiver: int
    sent_at: float
    time: float
    outcome: str  # "delivered" or a loss reason
    duplicate: bool


class Radio:
    """Message transport between robots.

    Parameters
    ----------
    env : simpy.Environment
    world : World
        For range look-ups at send time.
    config : SwarmConfig
    rng : numpy.random.Generator
        The radio's own stream (loss, duplication and latency draws).
    receivers : sequence of callable
        ``receivers[j](sender, msg) -> str | None`` hands a message to robot ``j``; it
        returns a loss reason if the robot could not take it (crashed, asleep), else None.
    log : bool
        Keep a :class:`DeliveryRecord` for every copy (memory grows with traffic).
    schedule : ScheduleSource, optional
        Asked about every copy after the radio model has decided it; may lose, delay or
        duplicate it (see :mod:`swarm_des.schedule`). Without one, nothing of it runs.
    """

    def __init__(
        self,
        env: simpy.Environment,
        world: World,
        config: SwarmConfig,
        rng: np.random.Generator,
        receivers: Sequence[Callable[[int, Any], str | None]],
        log: bool = False,
        schedule: ScheduleSource | None = None,
    ) -> None:
        self.env = env
        self.world = world
        self.range = config.comm_range
        self.loss = config.radio.loss
        self.duplication = config.radio.duplication
        self.latency = parse_latency(config.radio.latency)
        self.partitions = config.faults.partitions
        self._faultless = not (self.loss or self.duplication or self.partitions)
        self._uniform = BufferedUniform(rng)
        self._lat_rng = rng
        self._lat_buf: list[float] = []
        self._lat_i = 0
        self._receivers = receivers
        self.counters = MessageCounters()
        self.log: list[DeliveryRecord] | None = [] if log else None
        self._next_id = 0
        self._kinds: dict[type, dict[str, int]] = {}  # per message class, skips the name
        self.schedule = schedule
        self._copies_decided = 0  # the run-wide copy index schedules refer to
        if schedule is not None:
            # an instance attribute shadows the method: the unscheduled paths stay as they
            # were, not even a test of ``schedule`` per copy
            self._faultless = False
            self._copy = self._copy_scheduled  # type: ignore[method-assign]

    def _latency(self) -> float:
        i = self._lat_i
        if i >= len(self._lat_buf):
            self._lat_buf = self.latency.sample(self._lat_rng, 4096).tolist()
            i = 0
        self._lat_i = i + 1
        return self._lat_buf[i]

    # -- sending -----------------------------------------------------------------------
    def broadcast(self, sender: int, msg: Any) -> int:
        """Send ``msg`` to every robot within range of ``sender``; return the copy count."""
        now = self.env._now
        found = self.world.within(sender, now, self.range)
        n = len(found)
        kind = self._kinds.get(type(msg))
        if kind is None:
            kind = self._count_send(msg, n, sender)
        else:  # :meth:`_count_send`, inlined for the common case
            c = self.counters
            c.sent += 1
            kind["sent"] += 1
            c.copies += n
            kind["copies"] += n
        if not n:  # nobody in range (a sparse swarm's usual beacon): nothing to schedule
            self._next_id += 1
            return 0
        send = _Send(self._next_id, kind, sender, msg, now)
        self._next_id += 1
        if self._faultless:  # the common case, kept free of per-copy fault checks
            self.counters.in_flight += n
            i = self._lat_i
            lats = self._lat_buf
            if i + n <= len(lats):  # the next n draws of the stream, taken at once
                self._lat_i = i + n
                lats = lats[i : i + n]
            else:
                lats = [self._latency() for _ in found]
            # simpy's Environment.schedule, inlined: one heap push per copy (the same
            # (time, priority, id) keys schedule() would build, so the same order)
            env, arrive = self.env, self._arrive
            queue, eid, push = env._queue, env._eid, heappush
            for f, lat in zip(found, lats, strict=True):
                push(queue, (now + lat, NORMAL, next(eid), _Delivery(arrive, send, f[0], False)))
        else:
            copy = self._copy
            for f in found:
                copy(send, f[0])
        return n

    def unicast(self, sender: int, receiver: int, msg: Any) -> bool:
        """Send ``msg`` to ``receiver``; return whether it was in range at send time."""
        now = self.env.now
        kind = self._count_send(msg, 1, sender)
        send = _Send(self._new_id(), kind, sender, msg, now)
        sx, sy = self.world.position(sender, now)
        rx, ry = self.world.position(receiver, now)
        dx, dy = rx - sx, ry - sy
        if receiver == sender or dx * dx + dy * dy > self.range * self.range:
            self._lose(send, receiver, "range", False)
            return False
        self._copy(send, receiver)
        return True

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    def _count_send(self, msg: Any, copies: int, sender: int) -> dict[str, int]:
        c = self.counters
        kind = self._kinds.get(type(msg))
        if kind is None:  # a class's first send: judge it once, off the hot path
            self._check_kind(type(msg), sender)
            kind = self._kinds[type(msg)] = c.kind(type(msg).__name__)
        c.sent += 1
        kind["sent"] += 1
        c.copies += copies
        kind["copies"] += copies
        return kind

    def _check_kind(self, kind: type, sender: int) -> None:
        """Refuse a mutable message class: all receivers of a send share one object."""
        if not immutable_message_type(kind):
            now = self.env.now
            raise ProtocolError(
                f"robot {sender} at t={now:.6g}: send: a {kind.__name__} message is mutable, "
                "and every receiver gets the same object; use a frozen dataclass, a "
                "NamedTuple or a tuple",
                sender,
                now,
                "send",
            )

    def _copy(self, send: _Send, receiver: int) -> None:
        if self._faultless:
            self.counters.in_flight += 1
            self._schedule(self._latency(), send, receiver, False)
            return
        for part in self.partitions:
            if part.cuts(send.sender, receiver, send.sent_at):
                self._lose(send, receiver, "partition", False)
                return
        if self.loss and self._uniform.next() < self.loss:
            self._lose(send, receiver, "loss", False)
            return
        self.counters.in_flight += 1
        self._schedule(self._latency(), send, receiver, False)
        if self.duplication and self._uniform.next() < self.duplication:
            self.counters.duplicated += 1
            send.kind["duplicated"] += 1
            self.counters.in_flight += 1
            self._schedule(self._latency(), send, receiver, True)

    def _copy_scheduled(self, send: _Send, receiver: int) -> None:
        """:meth:`_copy` under a schedule source.

        Every copy draws the same random numbers whatever its fate (a loss draw if there
        is loss, a duplication draw if there is duplication, one latency and a second one
        for the model's duplicate), so a perturbed copy does not shift the random streams
        of the copies after it. With no loss and no duplication an empty schedule gives
        the run without one.
        """
        index = self._copies_decided
        self._copies_decided = index + 1
        for part in self.partitions:
            if part.cuts(send.sender, receiver, send.sent_at):
                self._lose(send, receiver, "partition", False)
                return
        lost = bool(self.loss) and self._uniform.next() < self.loss
        dup = bool(self.duplication) and self._uniform.next() < self.duplication
        latency = self._latency()
        again = self._latency() if dup else 0.0  # the model's duplicate: its own latency
        assert self.schedule is not None
        info = CopyInfo(
            index, type(send.msg).__name__, send.sender, receiver, send.sent_at, latency
        )
        fate = self.schedule.fate(info)
        if fate is not None:
            if fate.action == "lose":
                lost = True
            elif fate.action == "delay":
                latency += fate.delay
            else:
                lost, dup, again = False, True, latency + fate.delay
        if lost:
            self._lose(send, receiver, "loss", False)
            return
        self.counters.in_flight += 1
        self._schedule(latency, send, receiver, False)
        if dup:
            self.counters.duplicated += 1
            send.kind["duplicated"] += 1
            self.counters.in_flight += 1
            self._schedule(again, send, receiver, True)

    def _schedule(self, delay: float, send: _Send, receiver: int, duplicate: bool) -> None:
        """Deliver one copy after ``delay`` (as ``env.schedule`` would, without an Event)."""
        env = self.env
        event = _Delivery(self._arrive, send, receiver, duplicate)
        heappush(env._queue, (env._now + delay, NORMAL, next(env._eid), event))

    def _arrive(self, event: _Delivery) -> None:
        send, receiver = event.send, event.receiver
        counters = self.counters
        counters.in_flight -= 1
        reason = self._receivers[receiver](send.sender, send.msg)
        if reason is not None:
            self._lose(send, receiver, reason, event.duplicate)
            return
        counters.delivered += 1
        send.kind["delivered"] += 1
        if self.log is not None:
            self._log(send, receiver, "delivered", event.duplicate)

    def _lose(self, send: _Send, receiver: int, reason: str, duplicate: bool) -> None:
        c = self.counters
        c.lost += 1
        send.kind["lost"] += 1
        c.lost_by_reason[reason] += 1
        if self.log is not None:
            self._log(send, receiver, reason, duplicate)

    def _log(self, send: _Send, receiver: int, outcome: str, duplicate: bool) -> None:
        assert self.log is not None
        self.log.append(
            DeliveryRecord(
                send.msg_id,
                type(send.msg).__name__,
                send.sender,
                receiver,
                send.sent_at,
                self.env.now,
                outcome,
                duplicate,
            )
        )


class _Send:
    """What all copies of one send share."""

    __slots__ = ("msg_id", "kind", "sender", "msg", "sent_at")

    def __init__(
        self, msg_id: int, kind: dict[str, int], sender: int, msg: Any, sent_at: float
    ) -> None:
        self.msg_id = msg_id
        self.kind = kind
        self.sender = sender
        self.msg = msg
        self.sent_at = sent_at


class _Delivery:
    """One scheduled delivery: carries the copy it delivers, the radio is its callback.

    Not a simpy ``Event``: ``Environment.step`` reads only ``callbacks`` (then sets it to
    None) and ``_ok`` of what it pops, so a slotted object with those two is enough and
    costs a fraction of an Event (no ``__dict__``, no generic constructor). Nothing ever
    waits on a delivery, so none of Event's other machinery is needed (simpy >= 4.1).
    """

    __slots__ = ("callbacks", "send", "receiver", "duplicate")
    _ok = True  # (read by Environment.step: a delivery never fails)

    def __init__(
        self, callback: Callable[[_Delivery], None], send: _Send, receiver: int, duplicate: bool
    ) -> None:
        self.callbacks = [callback]
        self.send = send
        self.receiver = receiver
        self.duplicate = duplicate
