"""A repeatable echo wave (propagation of information with feedback) over reliable links.

A root starts wave ``k`` with a payload; every robot takes the first sender as its parent,
*votes* on the payload (the protocol decides, and may freeze its state while it votes yes),
forwards the probe to its other neighbours, and echoes the conjunction of its subtree's
votes to its parent. When the root has every echo it knows whether *every* robot voted
yes, how many robots voted (:attr:`EchoWave.count`) and the latest *stamp* any of them
reported (:attr:`EchoWave.latest`: consensus stamps the time its neighbour set last
changed, so a root knows how long its wave's part has been cut off). Because each
yes-voter holds its vote until it hears the wave's outcome, a yes from everyone means
everyone held the same thing at the instant the root decided: the basis of termination
(consensus) and finality (role assignment) detection.

A robot may also *defer* its vote (``vote`` returns ``None``) and cast it later with
:meth:`EchoWave.cast`: the probe still travels on at once, so a wave can go out while the
last robots are still making up their minds, and only the echoes wait for them. Once a
robot knows the wave fails (its own vote or a child's echo is no), it echoes at once:
the conjunction cannot become true again, so the root learns of the failure sooner.

The links (:class:`protocols.blocks.reliable.ReliableLinks`) deliver each probe and echo exactly
once to a live neighbour, so the wave survives loss, duplication and reordering.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from protocols.base import Context
from protocols.blocks.reliable import ReliableLinks

__all__ = ["EchoWave", "Probe", "WaveEcho"]


@dataclass(frozen=True, slots=True)
class Probe:
    """Wave ``k`` asks the receiver to vote on ``payload``."""

    k: Any
    payload: Any


@dataclass(frozen=True, slots=True)
class WaveEcho:
    """Answer to a probe of wave ``k``: ``ok`` for the whole subtree, or not a child;
    ``count`` robots voted in the subtree; ``latest`` is the largest stamp among them."""

    k: Any
    ok: bool
    child: bool
    count: int = 0
    latest: float = -math.inf


class EchoWave:
    """One robot's part in the waves.

    Parameters
    ----------
    links : ReliableLinks
        The robot's reliable links.
    vote : callable
        ``vote(ctx, k, payload) -> bool | None``, called once per wave on the first probe;
        ``None`` defers the vote until :meth:`cast`.
    decide : callable
        ``decide(ctx, k, payload, ok)``, called at the root when wave ``k`` completes.
    no_wave : int or tuple
        The wave number before the first wave. Wave numbers only need to be ordered:
        with several possible roots, ``(counter, root id)`` keeps every wave distinct.
    neighbours : tuple of int, optional
        The robots the waves travel to. A robot usually learns them only when it wakes:
        then leave them out here and assign :attr:`neighbours` before the first wave. A
        wave refuses to start or join while they are unknown (``None``): with none at all
        the root would decide at once, counting only itself. Pass ``()`` for a robot that
        really is alone.
    stamp : callable, optional
        ``stamp(ctx) -> float``, read when the robot echoes (or decides, at the root):
        the wave carries the largest stamp of its robots to the root
        (:attr:`latest`). Without it every robot stamps ``-inf``.

    Notes
    -----
    A robot in wave k that is probed by a newer wave leaves k and, unless it already
    echoed, fails k (a no to its parent, or a failed outcome if it is k's root); a probe of
    an older wave is answered with a no. With one root the newer wave only comes after
    the older one was decided, so this changes nothing; with several roots it keeps a
    wave from succeeding on robots that were counted in another.
    """

    __slots__ = (
        "links",
        "vote",
        "decide",
        "neighbours",
        "k",
        "payload",
        "parent",
        "pending",
        "ok",
        "echoed",
        "is_root",
        "voted",
        "no_wave",
        "count",
        "stamp",
        "latest",
    )

    def __init__(
        self,
        links: ReliableLinks,
        vote: Callable[[Context, int, Any], bool],
        decide: Callable[[Context, int, Any, bool], None],
        no_wave: Any = -1,
        neighbours: tuple[int, ...] | None = None,
        stamp: Callable[[Context], float] | None = None,
    ) -> None:
        self.links = links
        self.stamp = stamp
        self.latest = -math.inf  # the largest stamp in our subtree (at the root: the wave)
        self.vote = vote
        self.decide = decide
        self.neighbours: tuple[int, ...] | None = neighbours
        self.no_wave = no_wave
        self.k: Any = no_wave
        self.count = 0  # robots that voted in our subtree (at the root: in the wave)
        self.payload: Any = None
        self.parent = -1
        self.pending: set[int] = set()
        self.ok = True
        self.echoed = False
        self.is_root = False
        self.voted = True

    @property
    def active(self) -> bool:
        """Whether this robot is inside an unfinished wave."""
        return self.k != self.no_wave and not self.echoed

    @property
    def awaiting_vote(self) -> bool:
        """Whether this robot deferred its vote in the current wave and has not cast it."""
        return not self.voted and self.active  # (asked on every message: cheap test first)

    def cast(self, ctx: Context, ok: bool) -> None:
        """Cast the deferred vote of the current wave."""
        if not self.awaiting_vote:
            raise RuntimeError(f"robot {ctx.id}: no deferred vote to cast in wave {self.k}")
        self.voted = True
        self.ok = self.ok and ok
        self._maybe_finish(ctx)

    def start(self, ctx: Context, k: Any, payload: Any) -> None:
        """Start wave ``k`` as root (k must exceed every earlier wave)."""
        self._leave(ctx)
        self.is_root = True
        self._join(ctx, k, payload, parent=-1)

    def _leave(self, ctx: Context) -> None:
        """Fail the wave we are still in, if any: a newer one takes us."""
        if not self.active:
            return
        self.echoed = True
        if self.is_root:
            self.decide(ctx, self.k, self.payload, False)
        else:
            self.links.send(ctx, self.parent, WaveEcho(self.k, False, True))

    def _join(self, ctx: Context, k: Any, payload: Any, parent: int) -> None:
        if self.neighbours is None:
            raise RuntimeError(
                f"robot {ctx.id}: EchoWave.neighbours unknown in wave {k}; pass them at "
                "construction or assign them before the first wave"
            )
        self.k, self.payload, self.parent = k, payload, parent
        self.count = 1
        self.latest = -math.inf
        self.pending = {j for j in self.neighbours if j != parent}
        self.echoed = False
        vote = self.vote(ctx, k, payload)
        self.voted = vote is not None
        self.ok = bool(vote) if self.voted else True
        for j in sorted(self.pending):
            self.links.send(ctx, j, Probe(k, payload))
        self._maybe_finish(ctx)

    def handle(self, ctx: Context, sender: int, msg: Any) -> bool:
        """Process a wave message (already unwrapped by the links); False if not ours."""
        if isinstance(msg, Probe):
            if msg.k > self.k:
                self._leave(ctx)
                self.is_root = False
                self._join(ctx, msg.k, msg.payload, parent=sender)
            else:
                # already in this wave: the sender is not our child; an older wave: we
                # were counted in a newer one, so the older must not succeed on us
                self.links.send(ctx, sender, WaveEcho(msg.k, msg.k == self.k, False))
            return True
        if isinstance(msg, WaveEcho):
            if msg.k == self.k and sender in self.pending:
                self.pending.discard(sender)
                self.ok = self.ok and msg.ok
                self.count += msg.count
                if msg.latest > self.latest:
                    self.latest = msg.latest
                self._maybe_finish(ctx)
            return True
        return False

    def fail(self, ctx: Context) -> None:
        """This robot can no longer hold its vote (it committed to something else): if its
        echo has not gone yet, the wave fails (a no goes up at once)."""
        if self.active:
            self.voted = True
            self.ok = False
            self._maybe_finish(ctx)

    def drop(self, ctx: Context, j: int) -> None:
        """Neighbour j is presumed crashed: stop waiting for it. If it owed us an echo, its
        subtree's votes are lost, so this wave fails (the root retries without it)."""
        self.neighbours = tuple(k for k in self.neighbours or () if k != j)
        if self.active and j in self.pending:
            self.pending.discard(j)
            self.ok = False
            self._maybe_finish(ctx)

    def _maybe_finish(self, ctx: Context) -> None:
        if self.echoed:
            return
        # a known failure goes up at once; a success needs every vote and every echo
        if self.ok and (self.pending or not self.voted):
            return
        self.echoed = True
        if self.stamp is not None:
            self.latest = max(self.latest, self.stamp(ctx))
        if self.is_root:
            self.decide(ctx, self.k, self.payload, self.ok)
        else:
            echo = WaveEcho(self.k, self.ok, True, self.count, self.latest)
            self.links.send(ctx, self.parent, echo)
