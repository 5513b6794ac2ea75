"""Messages of the aggregation protocol and the distributed group record they carry.

Everything a robot knows about groups arrives in these records (where the reference keeps
groups centrally):

* a group id is ``(founder, counter)`` packed into one int, so a disbanded id is never reused
  and stale beacons cannot alias a new group;
* membership is a pair of grow-only bitmasks over *slots*: ``joined`` and ``left``
  (tombstones).  Robot ``i``'s ``k``-th join attempt (a number only ``i`` increments) owns
  bit ``i + n * k``.  Merging is bitwise OR, so concurrent joins at different members are
  never lost, a robot can leave singly and rejoin under a fresh slot, and the live count
  ``popcount(joined & ~left)`` never exceeds the true size;
* the deadline is derived from the merged membership, ``t0 + 10 + 5 (|joined| - 2)``, so all
  replicas agree once their sets agree;
* ``chain`` is the grow-only set of slots already inserted in a line or loop (the reference's
  global loop count), used by the line and loop formations for their stage-end test.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

__all__ = [
    "DORMANT",
    "ACTIVE",
    "PAIRING",
    "JOINING",
    "MEMBER",
    "CHAIN",
    "STATE_LABELS",
    "GroupInfo",
    "Beacon",
    "PairReq",
    "PairAck",
    "PairNack",
    "JoinReq",
    "JoinAck",
    "JoinNack",
    "Leave",
    "Disband",
    "Insert",
    "make_gid",
    "gid_founder",
    "slot_bit",
    "slots_upto",
    "live_count",
    "live_ids",
    "merge_group",
]

# Robot states carried in beacons (small ints keep beacons cheap and comparisons fast).
DORMANT = 0
ACTIVE = 1
PAIRING = 2  # free, with a pairing request in flight
JOINING = 3  # free, with a join request in flight (or merging towards a slot)
MEMBER = 4  # in a group (network member, or a line / loop member not yet inserted)
CHAIN = 5  # inserted in a line or a loop
STATE_LABELS = {
    DORMANT: "dormant",
    ACTIVE: "active",
    PAIRING: "active",
    JOINING: "joining",
    MEMBER: "in-group",
    CHAIN: "in-group",
}

_GID_SHIFT = 24


def make_gid(founder: int, counter: int) -> int:
    """Pack a group id from its founder and the founder's own counter."""
    return (counter << _GID_SHIFT) | founder


def gid_founder(gid: int) -> int:
    """The founder of a packed group id."""
    return gid & ((1 << _GID_SHIFT) - 1)


def slot_bit(robot: int, k: int, n: int) -> int:
    """The membership bit of robot ``robot``'s ``k``-th join slot in a swarm of ``n``."""
    return 1 << (robot + n * k)


@lru_cache(maxsize=1 << 16)
def slots_upto(robot: int, k: int, n: int) -> int:
    """Mask of robot ``robot``'s slots ``0..k`` (inclusive); cached, beacons ask often."""
    m = 0
    for i in range(k + 1):
        m |= 1 << (robot + n * i)
    return m


def live_count(joined: int, left: int) -> int:
    """Number of live slots: the group-size estimate."""
    return (joined & ~left).bit_count()


def live_ids(joined: int, left: int, n: int) -> int:
    """Bitmask of the robot ids that hold a live slot (slots folded onto ids)."""
    x = joined & ~left
    mask = (1 << n) - 1
    ids = 0
    while x:
        ids |= x & mask
        x >>= n
    return ids


@dataclass(frozen=True, slots=True)
class GroupInfo:
    """An immutable copy of a robot's view of its group, as sent in beacons and acks.

    Attributes
    ----------
    gid : int
        Packed group id (see :func:`make_gid`).
    t0 : float
        Creation time, set by the founder; the deadline derives from it.
    joined, left : int
        Grow-only bitmasks of joined and tombstoned slots.
    chain : int
        Grow-only bitmask of slots inserted into the line or loop.
    dominant : bool
        The sender's own judgement (its live estimate is more than half the swarm);
        informational: every replica judges dominance from its own estimate.
    mute : int
        Grow-only bitmask of robot ids (not slots) a member sensed but no longer heard:
        presumed crashed, so the stage can end without them (unless they show up live).
    """

    gid: int
    t0: float
    joined: int
    left: int
    chain: int
    dominant: bool
    mute: int = 0

    @property
    def size(self) -> int:
        """Live-member estimate."""
        return live_count(self.joined, self.left)


def merge_group(a: GroupInfo, b: GroupInfo) -> GroupInfo:
    """Merge two views of the same group (commutative, associative, idempotent)."""
    if a.gid != b.gid:
        raise ValueError(f"merge_group: different groups {a.gid} and {b.gid}")
    return GroupInfo(
        gid=a.gid,
        t0=min(a.t0, b.t0),
        joined=a.joined | b.joined,
        left=a.left | b.left,
        chain=a.chain | b.chain,
        dominant=a.dominant or b.dominant,
        mute=a.mute | b.mute,
    )


@dataclass(frozen=True, slots=True)
class Beacon:
    """Periodic broadcast: who I am and what I believe (state, seed flag, group record).

    ``group`` is ``None`` outside a group.  ``k`` is the index of the sender's latest join
    slot, which lets members tombstone stale slots of robots that are no longer with them.
    ``left``/``right`` are the line or loop key neighbours (-1 for none), ``open_`` says which
    of the sender's owned slots accept a merger (bit 0: its right slot, bit 1: its hanging
    left end).
    """

    state: int
    seed: bool
    k: int
    group: GroupInfo | None
    left: int = -1
    right: int = -1
    open_: int = 0


@dataclass(frozen=True, slots=True)
class PairReq:
    """A free robot asks its closest free neighbour to found a group with it."""

    k: int


@dataclass(frozen=True, slots=True)
class PairAck:
    """The receiver founded ``group``; the requester is its second member, slot ``k``."""

    group: GroupInfo
    k: int


@dataclass(frozen=True, slots=True)
class PairNack:
    """The receiver declines a pairing request."""


@dataclass(frozen=True, slots=True)
class JoinReq:
    """A free robot asks a member to join ``gid`` with its slot ``k``.

    ``side`` names the slot it wants for the line and loop formations: 0 the host's right
    slot, 1 the host's hanging left end; ignored by the network formation.
    """

    gid: int
    k: int
    side: int = 0


@dataclass(frozen=True, slots=True)
class JoinAck:
    """The host accepted: ``group`` includes the joiner's slot ``k``; ``left``/``right`` is
    the seat granted in a line or loop."""

    group: GroupInfo
    k: int
    left: int = -1
    right: int = -1


@dataclass(frozen=True, slots=True)
class JoinNack:
    """The host declines (dead group, slot taken, or it is busy)."""

    gid: int


@dataclass(frozen=True, slots=True)
class Leave:
    """The sender gives up its slot ``k`` in ``gid`` (ack arrived too late, lost, ...)."""

    gid: int
    k: int


@dataclass(frozen=True, slots=True)
class Disband:
    """Flooded once by every member that accepts it, before it goes dormant.

    ``winner`` is -1 for an expiry; otherwise the group that should survive and the size
    the sender believed it had.
    """

    gid: int
    winner: int
    size_winner: int
    size_seen: int


@dataclass(frozen=True, slots=True)
class Insert:
    """A merger arrived at its slot between ``left`` and ``right`` of ``gid``."""

    gid: int
    left: int
    right: int
    k: int
