"""One-to-one role assignment by claims that travel from role home to role home on a
labelled spanning tree.

The claims method (:mod:`protocols.roles.protocol`) tells every robot every claim: each
robot holds a view of all ``N`` claims, so a run holds ``N * N`` entries and its work grows
like ``N^2``. Here a claim travels to one robot at a time, the *home* of its role, which
keeps the best claim it has been sent and sends the other on: a robot holds its own few
preferences and, as a home, the best claim on its role, and a claim costs about one tree
path per home it visits. When no ticket runs out of the roles it ranks (``patience`` of
``N - 1`` makes sure), the outcome is the deferred-acceptance (Gale-Shapley) matching,
robots proposing, homes preferring the larger ``(value, id)``.

1. **Tree** (an echo): the root (robot ``root``) sends :class:`Grow` to its neighbours; a
   robot's parent is the first robot that grew it, it grows its other neighbours and, once
   each has answered (:class:`Subtree` with that child's size, or :class:`Decline`: it was
   in the tree already), answers its parent with its own subtree's size.
2. **Labels**: the root takes label 0 and hands each child, in id order, the first label of
   an interval as long as the child's subtree (:class:`Label`); every robot does the same
   below it. Labels are then ``0..N-1``, one per robot (the tree must span all ``N``: the
   root refuses to label a tree of a different size), and a robot routes any label in
   ``O(degree)`` state: its own, into the child whose interval holds it, else to its parent.
3. **Claims**: the robot labelled ``r`` is role ``r``'s home. Every robot sends one claim, a
   *ticket* carrying its ``patience + 1`` favourite roles with their values, to the home of
   the first. A home keeps the first ticket it gets, and of its holder and a newcomer the
   one with the larger ``(value, id)`` for its role; the other ticket goes on to the home of
   its next role, straight from here (no answer to the claimant, whose preferences it
   carries). A ticket refused by all its roles becomes an *any-role* ticket, steered by the
   tree's counts of roles not yet held (each robot counts them per child) to a free role in
   about one tree path, where claiming preferences one by one would, for the last robots,
   take about ``N`` claims in a row (the free role is one of ``N``). An any-role holder
   yields to every ranked claim on its role and is steered on again.
4. **Finality**: a home that takes its first ticket counts one role held; counts go up the
   tree with the tickets' traffic, and the root, once all ``N`` roles are held, sends
   :class:`Final` down. ``N`` homes then hold ``N`` distinct tickets, one per robot, so no
   ticket is on its way and the holders are final: every home tells its holder its role
   (a ``"f"`` item routed to the holder's label). Robots that know their role are counted
   up the tree the same way, and at ``N`` the root sends :class:`Done` down: from then on
   no item passes through anybody, so a robot may leave (a mission's next stage starts on
   :attr:`TreeRolesRobot.closed`, not on ``final``: a final robot may still have others'
   items to route).

Items to one neighbour are collected for ``batch`` seconds and sent as one
:class:`Bundle`; every message travels over :class:`~protocols.blocks.reliable.ReliableLinks`
(acknowledged, retransmitted every ``rto``), so loss, duplication and reordering are
survived. Acknowledgements are delayed to the next flush and ride on its bundles (one
:class:`~protocols.blocks.reliable.Acks` message for a neighbour no bundle goes to).
Crashes are not survived: a crashed robot's subtree is cut off and the root waits for ever
(the claims method releases crashed robots; use it when robots may crash).

Preferences are i.i.d. uniform as in the claims method, but a robot draws only the
``patience + 1`` best of its ``N`` (:func:`_top_draws`: the same distribution, in
``O(patience)`` rather than ``O(N)`` time, so the set-up is no ``N^2`` term); given
preferences are ranked as they are.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols.base import Context, Protocol
from protocols.blocks.reliable import ReliableLinks
from swarm_des.validate import check_fields

__all__ = [
    "Bundle",
    "Decline",
    "Done",
    "Final",
    "Grow",
    "Label",
    "Subtree",
    "TreeRolesParams",
    "TreeRolesRobot",
]

#: The two counts that go up the tree: roles held (Final at N), robots final (Done at N).
_HELD, _FINALS = 0, 1
#: The robot's ranked roles on a ticket: ``((role, value), ...)``, best first.
Ranked = tuple[tuple[int, float], ...]
#: Items routed on the tree, each tagged by its first field:
#: a ranked ticket ``("t", home label, robot, robot's label, ranked, index)`` (on its way to
#: the home of ``ranked[index]``), an any-role ticket ``("a", robot, robot's label)``, and a
#: home's word to its holder ``("f", holder's label, role, index)`` (index -1: any-role).
Item = tuple[Any, ...]
#: A home's holder: ``(value, robot, robot's label, ranked, index)``; an any-role holder
#: has value ``-inf``, no ranked roles and index -1.
Holder = tuple[float, int, int, Ranked, int]


@dataclass(frozen=True, slots=True)
class Grow:
    """The tree's probe: become my child unless you are in the tree already."""


@dataclass(frozen=True, slots=True)
class Subtree:
    """I am your child; my subtree holds ``size`` robots."""

    size: int


@dataclass(frozen=True, slots=True)
class Decline:
    """I am not your child (I was in the tree already)."""


@dataclass(frozen=True, slots=True)
class Label:
    """Your label is ``start``; your subtree has the labels from it on."""

    start: int


@dataclass(frozen=True, slots=True)
class Bundle:
    """Claim and verdict items for (or through) the receiver; ``held`` and ``finals``:
    roles that became held, and robots that became final, in the sender's subtree since
    its last bundle to its parent."""

    items: tuple[Item, ...]
    held: int = 0
    finals: int = 0


@dataclass(frozen=True, slots=True)
class Final:
    """Every role is held: the assignment is final."""


@dataclass(frozen=True, slots=True)
class Done:
    """Every robot knows its role: no item will pass through anyone again."""


@dataclass(frozen=True)
class TreeRolesParams:
    """Parameters of the tree role assignment (all robots share them).

    Attributes
    ----------
    root : int
        The robot that grows the tree and detects the end.
    batch : float
        Items to one neighbour are collected this long and sent as one bundle (0: the
        items of one instant still go together).
    rto : float
        Retransmission time-out of the reliable links.
    patience : int
        A ticket ranks the robot's ``patience + 1`` favourite roles; refused by all of
        them it claims any free role.
    """

    root: int = 0
    batch: float = 0.01
    rto: float = 0.06
    patience: int = 8

    def __post_init__(self) -> None:
        check_fields(
            self,
            integers={"root": 0, "patience": 0},
            positive=("rto",),
            non_negative=("batch",),
        )


class TreeRolesRobot(Protocol):
    """One robot of the tree role assignment.

    Parameters
    ----------
    params : TreeRolesParams
    preferences : array_like, optional
        ``pref[r]`` for every role (default: i.i.d. uniform, of which the robot draws only
        its best ``patience + 1``).

    Attributes
    ----------
    label : int
        The robot's label in the tree (-1 until labelled): it is the home of that role.
    holder : tuple or None
        As a home, the ticket it holds (:data:`Holder`).
    final : bool
        Whether the robot knows its role, for good (``own_role``).
    closed : bool
        Whether it knows every robot knows its role (told :class:`Done`): nothing more
        passes through it.
    own_role : int
        The role it holds (-1 until final).
    rank : int
        Which of its ranked roles it holds (0: its favourite; -1: a role got by an
        any-role ticket; -2 until final).
    final_time : float
    refusals : int
        Tickets this robot, as a home, refused or sent on (the yields of the run).
    """

    def __init__(self, params: TreeRolesParams, preferences: Any = None) -> None:
        self.params = params
        self._given = None if preferences is None else np.asarray(preferences, dtype=float)
        self.me = -1
        self.n = 0
        self.neighbours: tuple[int, ...] = ()
        # acks ride on the next frame to the same neighbour, or go with the next flush
        self.links = ReliableLinks(params.rto, delayed_acks=True)
        # the tree
        self.parent = -1
        self._waiting: set[int] = set()
        self._sizes: dict[int, int] = {}  # child -> subtree size
        self.size = 0
        self.label = -1
        self._hi = -1  # one past the last label of our subtree
        self._starts: list[int] = []  # our children's first labels, ascending
        self._kids: list[int] = []  # ... and the children, in that order
        self._free: dict[int, int] = {}  # child -> roles not known held in its subtree
        self._early: list[Item] = []  # items that came before our label (a label lost)
        # our claim and our role
        self._ranked: Ranked = ()
        self.own_role = -1
        self.rank = -2
        self.final = False
        self.final_time = math.nan
        # as a home
        self.holder: Holder | None = None
        self.refusals = 0
        self._told_final = False
        # outgoing items per neighbour; the two counts that go up the tree (_HELD: roles
        # held, _FINALS: robots final), below us and not yet reported (at the root: in the
        # whole tree)
        self._out: dict[int, list[Item]] = {}
        self._up = [0, 0]
        self._total = [0, 0]
        self.closed = False  # told Done: the stage may end (a mission moves on)
        self._flush_armed = False
        self._pulse_armed = False

    # -- set-up ---------------------------------------------------------------------------
    def on_start(self, ctx: Context) -> None:
        self.me, self.n = ctx.id, ctx.config.robots
        rc = ctx.config.comm_range
        self.neighbours = tuple(nb.id for nb in ctx.sense() if nb.dist <= rc)
        k = self.params.patience + 1
        if self._given is None:
            self._ranked = _top_draws(ctx.rng, self.n, k)
        else:
            self._ranked = _best(self._given, k)
        ctx.pause_ticks()  # the links' retransmissions run on a timer, only while needed
        if self.me == self.params.root:
            self._grow(ctx)

    @property
    def in_tree(self) -> bool:
        """Whether the tree has reached this robot (it is the root, or has a parent)."""
        return self.parent >= 0 or self.me == self.params.root

    # -- the tree -------------------------------------------------------------------------
    def _grow(self, ctx: Context) -> None:
        self._waiting = {j for j in self.neighbours if j != self.parent}
        for j in sorted(self._waiting):
            self._send(ctx, j, Grow())
        self._maybe_sized(ctx)

    def _maybe_sized(self, ctx: Context) -> None:
        if self._waiting or self.size:
            return
        self.size = 1 + sum(self._sizes.values())
        if self.me != self.params.root:
            self._send(ctx, self.parent, Subtree(self.size))
            return
        if self.size != self.n:
            ctx.record("tree_incomplete", size=self.size, robots=self.n)
            return  # not every robot is reachable: no labels 0..N-1, no homes
        self._take_label(ctx, 0)

    def _take_label(self, ctx: Context, start: int) -> None:
        self.label, self._hi = start, start + self.size
        nxt = start + 1
        self._free = dict(self._sizes)
        for child in sorted(self._sizes):
            self._starts.append(nxt)
            self._kids.append(child)
            self._send(ctx, child, Label(nxt))
            nxt += self._sizes[child]
        early, self._early = self._early, []
        for item in early:
            self._route(ctx, item)
        ranked = self._ranked
        ctx.set_state(f"c{ranked[0][0]}")
        self._route(ctx, ("t", ranked[0][0], self.me, self.label, ranked, 0))

    # -- tickets --------------------------------------------------------------------------
    def _route(self, ctx: Context, item: Item) -> None:
        """Deliver ``item`` here, or queue it for the next robot on its tree path."""
        if self.label < 0:  # our parent routed into our interval before our label came
            self._early.append(item)
            return
        kind = item[0]
        if kind == "a":
            self._route_any(ctx, item)
            return
        dest = item[1]
        if dest == self.label:
            if kind == "t":
                _, _, robot, where, ranked, i = item
                self._judge(ctx, (ranked[i][1], robot, where, ranked, i))
            else:
                self._become_final(ctx, item[2], item[3])
            return
        if self.label < dest < self._hi:
            hop = self._kids[bisect_right(self._starts, dest) - 1]
        else:
            hop = self.parent
        self._queue(ctx, hop).append(item)

    def _route_any(self, ctx: Context, item: Item) -> None:
        """Take an any-role ticket to a free role: our own if it is free, else into a
        child whose subtree still counts a free role (the claimant's id picks among
        several, to spread them), else up. Counts only fall and reach us late, so one we
        hold may still count a role just taken: the ticket then comes back up, with the
        bundle that carries the news (:meth:`on_message` reads it first)."""
        if self.holder is None:
            _, robot, where = item
            self._judge(ctx, (-math.inf, robot, where, (), -1))
            return
        free = [c for c in self._kids if self._free[c] > 0]
        if free:
            hop = free[item[1] % len(free)]
        elif self.me != self.params.root:
            hop = self.parent
        else:
            # A ticket is out, so a role is free (held roles have one holder each), and
            # counts never fall below the truth: the root always counts one.
            raise RuntimeError(
                f"robot {self.me} (root): an any-role ticket of robot {item[1]} and no free "
                "role counted in the tree"
            )
        self._queue(ctx, hop).append(item)

    def _judge(self, ctx: Context, claim: Holder) -> None:
        """As home: hold the better of our holder and ``claim``, send the other on."""
        best = self.holder
        if best is None:
            self.holder = claim
            self._tally(ctx, _HELD, 1)
            return
        self.refusals += 1
        if (claim[0], claim[1]) > (best[0], best[1]):
            self.holder, claim = claim, best
        _, robot, where, ranked, i = claim
        if 0 <= i < len(ranked) - 1:
            self._route(ctx, ("t", ranked[i + 1][0], robot, where, ranked, i + 1))
        else:
            self._route_any(ctx, ("a", robot, where))

    def _tally(self, ctx: Context, count: int, k: int) -> None:
        """Count ``k`` more roles held (``_HELD``) or robots final (``_FINALS``) up the tree;
        at ``N`` the root sends :class:`Final` or :class:`Done` down."""
        if self.me != self.params.root:
            self._up[count] += k
            self._queue(ctx, self.parent)  # (the flush carries the counts up)
            return
        self._total[count] += k
        if self._total[count] == self.n:
            if count == _HELD:
                self._spread_final(ctx)
            else:
                self._close(ctx)

    # -- finality -------------------------------------------------------------------------
    def _spread_final(self, ctx: Context) -> None:
        if self._told_final:
            return
        self._told_final = True
        for child in self._kids:
            self._send(ctx, child, Final())
        assert self.holder is not None  # every role is held
        _, _, where, _, i = self.holder
        self._route(ctx, ("f", where, self.label, i))

    def _become_final(self, ctx: Context, role: int, rank: int) -> None:
        if self.final:
            return
        self.final, self.final_time = True, ctx.now
        self.own_role, self.rank = role, rank
        ctx.record("final", role=role, rank=rank)
        ctx.set_state(f"final{role}")
        self._tally(ctx, _FINALS, 1)

    def _close(self, ctx: Context) -> None:
        if self.closed:
            return
        self.closed = True
        for child in self._kids:
            self._send(ctx, child, Done())

    # -- messages -------------------------------------------------------------------------
    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        payload = self.links.receive(ctx, sender, msg)
        if self.links.owing:
            self._arm_flush(ctx)  # the ack goes with the next flush
        if payload is None:
            return
        if isinstance(payload, Bundle):
            if payload.held:
                self._free[sender] -= payload.held
                self._tally(ctx, _HELD, payload.held)
            if payload.finals:
                self._tally(ctx, _FINALS, payload.finals)
            for item in payload.items:
                self._route(ctx, item)
        elif isinstance(payload, Grow):
            if self.in_tree:
                self._send(ctx, sender, Decline())
            else:
                self.parent = sender
                self._grow(ctx)
        elif isinstance(payload, Subtree):
            self._sizes[sender] = payload.size
            self._waiting.discard(sender)
            self._maybe_sized(ctx)
        elif isinstance(payload, Decline):
            self._waiting.discard(sender)
            self._maybe_sized(ctx)
        elif isinstance(payload, Label):
            self._take_label(ctx, payload.start)
        elif isinstance(payload, Final):
            self._spread_final(ctx)
        elif isinstance(payload, Done):
            self._close(ctx)

    def _send(self, ctx: Context, to: int, msg: Any) -> None:
        self.links.send(ctx, to, msg)
        if not self._pulse_armed:
            self._pulse_armed = True
            ctx.set_timer("pulse", self.params.rto)

    def _queue(self, ctx: Context, hop: int) -> list[Item]:
        """The items waiting for ``hop``, with the flush armed."""
        out = self._out.get(hop)
        if out is None:
            out = self._out[hop] = []
        self._arm_flush(ctx)
        return out

    def _arm_flush(self, ctx: Context) -> None:
        if not self._flush_armed:
            self._flush_armed = True
            ctx.set_timer("flush", self.params.batch)

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        if name == "flush":
            self._flush_armed = False
            out, self._out = self._out, {}
            for hop in sorted(out):
                held = finals = 0
                if hop == self.parent:
                    held, finals = self._up
                    self._up = [0, 0]
                self._send(ctx, hop, Bundle(tuple(out[hop]), held, finals))
            self.links.pay_acks(ctx)  # the acks no bundle carried
        elif name == "pulse":
            self._pulse_armed = False
            self.links.retransmit(ctx)
            if not self.links.idle:
                self._pulse_armed = True
                ctx.set_timer("pulse", self.params.rto)


def _best(pref: np.ndarray, k: int) -> Ranked:
    """The ``k`` best roles by ``pref`` with their values, best first (on equal values the
    lower role first)."""
    n = len(pref)
    k = min(k, n)
    cut = np.argpartition(-pref, k - 1)[:k] if k < n else np.arange(n)
    ordered = cut[np.lexsort((cut, -pref[cut]))]
    return tuple((int(r), float(pref[r])) for r in ordered)


def _top_draws(rng: np.random.Generator, n: int, k: int) -> Ranked:
    """The ``k`` best of ``n`` i.i.d. uniform preferences, with their roles, best first,
    drawn without the other ``n - k``.

    The roles of the ``k`` largest of ``n`` exchangeable draws are a uniform random
    ``k``-subset, independent of the values; the values are the top order statistics,
    ``U(n) = V1 ** (1 / n)`` and ``U(n - j) = U(n - j + 1) * V(j + 1) ** (1 / (n - j))``
    with ``V`` i.i.d. uniform (Renyi's representation).
    """
    k = min(k, n)
    roles = rng.choice(n, size=k, replace=False)
    values = np.cumprod(rng.random(k) ** (1.0 / np.arange(n, n - k, -1)))
    return tuple(zip(roles.tolist(), values.tolist(), strict=True))
