"""The messages of role assignment: claims, relayed batches, digests and finality."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Claim", "ClaimBatch", "ClaimLedger", "Down", "Entry", "Final", "SeqDigest"]

#: One entry of a view, and of a batch: ``(source, seq, role, value)``, robot ``source``
#: holds ``role`` with preference ``value`` (its ``seq``-th claim). The claimant makes the
#: tuple once; views and relayed copies share it by reference, as it never changes.
Entry = tuple[int, int, int, float]


@dataclass(frozen=True, slots=True)
class Claim:
    """Robot ``source`` holds ``role`` with preference ``value`` (its ``seq``-th claim);
    ``hops`` is the sender's distance from the source."""

    source: int
    role: int
    value: float
    seq: int
    hops: int


@dataclass(frozen=True, slots=True)
class ClaimBatch:
    """Several entries at once (relayed claims, or an anti-entropy answer), in ascending
    source order: ``entries[i]`` is an :data:`Entry` and ``hops[i]`` the sender's distance
    from its source. Batches are short (about ten entries), so they are merged entry by
    entry in plain Python.

    ``answer`` marks an anti-entropy answer, sent to the one robot whose digest asked for
    it; a relay batch is part of a flush that reached all the sender's neighbours."""

    entries: tuple[Entry, ...]
    hops: tuple[int, ...]
    answer: bool = False

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def sources(self) -> tuple[int, ...]:
        """The sources of the entries."""
        return tuple(e[0] for e in self.entries)


@dataclass(frozen=True, slots=True)
class SeqDigest:
    """The sequence number the sender holds for every source (-1 = none), as the immutable
    bytes of an int32 array, the sender's neighbours (whom its relays reach), and the
    robots it knows to be presumed crashed (ascending; repeated here so that a lost
    :class:`Down` is repaired)."""

    data: bytes
    neighbours: tuple[int, ...] = ()
    down: tuple[int, ...] = ()

    def seqs(self) -> np.ndarray:
        """The sequence numbers as an array."""
        return np.frombuffer(self.data, dtype=np.int32)


@dataclass(frozen=True, slots=True)
class Final:
    """Finality wave ``k`` succeeded: every view is the same permutation for good."""

    k: int


@dataclass(frozen=True, slots=True)
class Down:
    """The robots ``robots`` (ascending) are presumed crashed: their claims are released
    (their roles are free), and if the finality root is one of them the next robot by id
    takes the finality waves over. Each robot relays it once, when it learns something new."""

    robots: tuple[int, ...]


class ClaimLedger:
    """Every claim of one role assignment, kept once and shared by reference.

    A claim is made once by its claimant and never changes, so every view and every relayed
    copy of it can hold the same tuple. A view therefore keeps only the sequence number of
    each source's claim (which it keeps anyway, for digests) and finds the claim here by
    ``(source, seq)``: the pointer per view entry it saves is 8 B of the ``N * N`` (0.8 GB
    at 10,000 robots; issue 14). The claimant publishes each claim as it makes it; a robot
    looks up only a ``(source, seq)`` it was sent, so the ledger is the run's copy of the
    messages' contents and tells no robot anything it was not told. One ledger per role
    assignment (per run, or per roles stage of a mission), shared by all its robots.
    """

    __slots__ = ("by_source",)

    def __init__(self) -> None:
        #: ``by_source[s][q]``: robot ``s``'s ``q``-th claim (grown by :meth:`reserve`)
        self.by_source: list[list[Entry]] = []

    def reserve(self, n: int) -> None:
        """Make room for sources ``0..n-1`` (every robot calls it with the run's N)."""
        while len(self.by_source) < n:
            self.by_source.append([])

    def publish(self, entry: Entry) -> None:
        """Add ``entry``, its source's next claim (its sequence number must be the next)."""
        claims = self.by_source[entry[0]]
        if entry[1] != len(claims):
            raise ValueError(
                f"claim ledger: robot {entry[0]}'s claim {entry[1]} published out of turn "
                f"(it has published {len(claims)}); one ledger serves one role assignment"
            )
        claims.append(entry)
