"""Probabilistic collective decision making, free-running and asynchronous ("Mode B").

Every robot holds a preference distribution over ``d`` options and talks only to the
robots it senses. The numerical rule is that of the reference (:mod:`protocols.rules`);
what changes is *when* it is applied, so that stale information cannot do harm:

* state messages are versioned; a robot updates only when some neighbour's entry is newer
  than at its last update (rule i), and sharpens only when **every** neighbour entry is
  newer than at its last sharpening and younger than ``fresh`` seconds (rule ii);
* each message echoes the versions the sender holds of its neighbours, so a robot knows
  its neighbours have seen its current argmax (*locally settled*, rule iii);
* group sizes come from a leader tree built by messages (:mod:`protocols.blocks.groupsize`), with
  a deterministic tie-break so equal groups cannot stalemate; a leader's claim lives only
  while its beat keeps coming (``leader_beat``), and a changed report is pushed within half
  a period (``group_push``);
* termination (rule iv): the leader of a group tree (robot 0 while it lives), once
  settled and believing its group spans most of the N robots (``wave_quorum``), starts an
  echo wave (:mod:`protocols.blocks.echo_wave`), numbered ``(counter, root)``. A robot
  votes yes iff its argmax equals the wave's decision and then *freezes* until the
  outcome; one that does not hold it yet and is not settled defers its vote for up to
  ``patience`` (the probe goes on, the echo waits). If every robot voted yes, every robot
  held that decision when the root decided and will hold it for ever, so the root floods
  COMMIT (if over half of N voted: a wave inside a partition cannot commit a minority);
  otherwise it floods an abort (in the state messages) and retries. Hence no robot
  commits while another robot's argmax differs.
* parts (crash cuts, partitions longer than ``silence``): a wave that reached no
  majority still commits if every robot in it voted yes and none of them has changed
  its set of presumed-crashed neighbours for ``part_quiet`` seconds (the echoes carry the
  latest change). With no change at all a yes from everyone reached every robot of the
  network, so a wave short of N robots is bounded by silent links: it covered its whole
  part, which decides on its own. Each part's leader learns of the cut from the state
  messages (``State.cut``). A robot told a commit by a wave it did not vote in (a part
  it was cut from, after the cut healed) adopts it and says so (``adopted``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols import rules
from protocols.base import Context, Protocol
from protocols.blocks.announce import Announce
from protocols.blocks.echo_wave import EchoWave
from protocols.blocks.groupsize import GroupReport, GroupTree
from protocols.blocks.reliable import ReliableLinks
from protocols.blocks.silence import SilenceWatch
from protocols.consensus.messages import Commit, State
from swarm_des.validate import check_fields

__all__ = ["NO_WAVE", "Commit", "ConsensusParams", "ConsensusRobot", "State"]

#: The fields of a group report before its leader's beat (see ``_on_state``).
_BEAT = GroupReport._fields.index("beat")

#: Wave numbers are ``(counter, root id)``: any robot leading a near-complete group may
#: start waves, and two roots' waves must never be confused. This one precedes them all.
NO_WAVE = (-1, -1)


@dataclass(frozen=True)
class ConsensusParams:
    """Parameters of the asynchronous consensus (all robots share them).

    Attributes
    ----------
    decisions : int
        Number of options d >= 2.
    tie_break : bool
        Add the deterministic group-weight bonus that breaks equal-size symmetry.
    host_weight : {"group", "one"}
        Weight of the robot itself in the disagreeing branch.
    fresh : float
        Neighbour entries older than this (seconds) do not allow sharpening.
    heartbeat : int
        Re-send the state every this many ticks even if unchanged (survives loss).
    rto : float
        Retransmission time-out of the wave's reliable links.
    wave_backoff : float
        Wait this long after a failed wave before the next one; the wait doubles with each
        failure in a row (up to ``wave_fallback``). A wave freezes the robots that vote
        yes, and a frozen majority no longer pulls a pocket of another opinion over: waves
        that follow each other too closely can keep the pocket alive for hundreds of
        periods. (The doubling only counts a leader's own failed waves, which it saw.)
        Why frozen robots stop pulling: their rows no longer change, so a pocket beside
        them has no news (rule i) and does not update. With the quorum at 0.75 a first
        wave often fails on a small network, and 0.3 s (6 periods) after it was most of
        the commit's delay (a generated 30-robot network, d = 30: 10.6 periods from first
        agreement to commit against an allowance of 7.0); 0.1 s gives 6.6.
    wave_fallback : float
        Start a wave after this long settled even if the size estimate is below N.
    root : int
        The robot that starts termination waves on a loop. On a graph any leader of a
        group tree may (robot 0 while it lives, with lowest-id leaders).
    eager_groups : bool
        Re-send at once when the group report changes (faster sizes, more messages).
    eager_update : bool
        Update (and re-send) as soon as *every* neighbour has sent something new, instead of
        waiting for the next tick; ticks still update on partial news (liveness under loss).
    eager_lag : int
        An eager update also waits until every neighbour's news echoes a version of ours
        at most this many updates old (0 = never waits): however many messages are in
        flight, a robot makes at most about this many updates per round trip. Without it,
        a robot whose neighbours' messages arrived faster than they answered it averaged
        its fresh state with theirs from a latency ago, over and over: a delay line. On a
        4-cycle with a constant latency (a case Hypothesis drew: seed 2009, d = 9, seven
        perturbed copies) each robot made 1,000 updates a second, the two halves held
        options 2 and 3 in antiphase for ever and the message rate grew without bound
        (76,000 sent by 12 s, 235,000 a second by 200 s), never committing. 1 is a strict
        round (as in lock-step) and slows first agreement by 15-30 %.
    push_majority : bool
        While a robot's group-size estimate is over half of N, it re-sends its state at
        once when its subtree count changed (not at the next tick): the end-game
        convergecast that the termination wave waits for then runs at message speed,
        while early, smaller groups (whose reports churn) still report at tick speed.
    wave_quorum : float
        The root starts a termination wave once its group-size estimate reaches this
        fraction of N (and it is settled). Below 1, robots that do not yet hold the
        wave's decision *defer* their vote rather than vote no, so the probe goes out
        while the last robots come round and only the echoes wait for them. (The root's
        count lags the group by a convergecast across it: at 0.9 the wave on 100-1 started
        0.5-1.8 periods after first agreement; 0.75 starts it about when the last robots
        come round, 0.6 too early, and its failed waves cost more than they save.)
    patience : float
        A deferred vote turns into a no after this many seconds (or as soon as the robot
        settles on another decision).
    senior_leader : bool
        Group-size trees led by the member that changed decision least often (see
        :class:`protocols.blocks.groupsize.GroupTree`): a growing group keeps its estimate.
        Under both rules a stubborn robot, whose decision is final, leads first. (Senior
        leaders are slower on normal runs: 100-1 d = 10 median first agreement 18.7 periods
        against 8.8, so the lowest id stays the default.)
    silence : float
        A neighbour not heard from for this long (seconds; state heartbeats come every
        ``heartbeat`` ticks) is presumed crashed: dropped from the rule, the group tree and
        the waves (a wave waiting for it fails and is retried without it); it is taken back
        if it speaks again. 0 = never. A partition longer than this looks like a crash.
    tie_patience : float
        A robot whose updates have disagreed with some neighbour for this long (seconds)
        takes the side of the strongest group in its neighbourhood: it averages only the
        rows of that group's decision (:func:`protocols.rules.stalemate_weights`, with
        ``tie_break``). The reference's weights can hold a boundary for ever: two large
        equal groups (an 18-robot path split 9/9 stayed split for 600 s), or a small
        clique whose rows outweigh the one row of a larger group beyond it (a 17-robot
        part stalled in 13 of 40 lock-step runs at d = 2). Normal boundaries move within a
        few periods, so the rule only acts on boundaries that are stuck.
    leader_beat : int
        A group tree's leader beats once per tick and its followers pass the freshest beat
        on; a claim whose beat has not grown for this many ticks is dead (a ghost) and is
        dropped until a newer beat of it arrives (0 = claims never die). Without it, a
        pocket cut off from its leader (the robots between them changed decision) passes
        the stale claim round and round, counting its size up to N, and then outweighs
        every neighbour: with pushed reports 2 of 4 seeds on a generated 400-robot network
        (d = 2) stalled that way. 3 ticks: 2 and 3 agreed about as fast, 8 was slower.
    update_on_flip : bool
        Update at once when a neighbour's decision changes, without waiting for news from
        every neighbour (a flip is the news that moves a boundary; a robot beside quiet
        neighbours would otherwise wait for its next tick).
    flip_gap : float
        At most one such update per this many seconds. Unbounded, flips fed flips at
        message speed: on a near-complete 43-robot network with d = 10 and a constant
        latency (a case Hypothesis drew), flat distributions flipped their argmax on nearly
        every update, every flip set 38 neighbours updating, the decision epochs churned
        so fast that no group grew past size 1, and 0.3 s cost 24,000 messages.
    group_push : float
        A robot whose neighbour's group report changed recomputes its own and, if it
        changed (the leader's beat included), sends it this many seconds after its last
        message at the latest (by a timer), instead of at its next update or tick: sizes
        and beats travel at nearly message speed, at most one recomputation and one extra
        send per gap. 0 = off. (Half a period: at d = 2 first agreement 4.3 / 9.1 / 11.5
        periods on 30-1, 100-1 and 500-1, against 5.5 / 8.7 / 15.3 with none of beats,
        flips, pushes and the lower quorum, for 36-40 % more messages; a quarter period cost
        more for no gain.)
    part_quiet : float
        A wave that reached no majority of N commits only if no robot in it presumed a
        neighbour crashed, or took one back, for this long (seconds): its part is cut
        off (a crash cut or a partition longer than ``silence``) and decides on its own.
        A live neighbour is presumed crashed only after ``silence`` seconds with every
        message lost; two sides of one connected part commit two decisions only if
        every message across them is lost for ``silence + part_quiet`` seconds.
    """

    decisions: int = 2
    tie_break: bool = True
    host_weight: str = "group"
    fresh: float = 0.5
    heartbeat: int = 8
    rto: float = 0.06
    wave_backoff: float = 0.1
    wave_fallback: float = 3.0
    root: int = 0
    eager_groups: bool = False
    push_majority: bool = True
    wave_quorum: float = 0.75
    patience: float = 1.0
    eager_update: bool = True
    eager_lag: int = 3
    senior_leader: bool = False
    silence: float = 3.0
    tie_patience: float = 1.0
    part_quiet: float = 3.0
    leader_beat: int = 3
    update_on_flip: bool = True
    group_push: float = 0.025
    flip_gap: float = 0.025

    def __post_init__(self) -> None:
        check_fields(
            self,
            integers={"decisions": 2, "heartbeat": 1, "root": 0, "leader_beat": 0, "eager_lag": 0},
            choices={"host_weight": ("group", "one")},
            positive=("rto", "wave_fallback"),
            non_negative=(
                "fresh", "wave_backoff", "patience", "silence", "tie_patience", "part_quiet",
                "group_push", "flip_gap",
            ),
            fractions=("wave_quorum",),
            flags=(
                "tie_break", "eager_groups", "push_majority", "eager_update", "senior_leader",
                "update_on_flip",
            ),
        )  # fmt: skip


class ConsensusRobot(Protocol):
    """One robot of the free-running consensus.

    Parameters
    ----------
    params : ConsensusParams
    initial : array_like, optional
        The robot's initial distribution (default: drawn from its own stream).
    stubborn : tuple of (int, int), optional
        ``(option, k)``: after its k-th update the robot sets ``p[option] = 1``, renormalises,
        and never updates again (the reference's commented-out stubborn experiment does it
        after 5 updates).
    forced : int, optional
        A forced ("command") robot, as in the reference's commented-out experiment: when it
        draws its own initial distribution, this option's raw uniform is set to 1 before
        normalisation. (With ``initial`` given, force the rows there:
        :func:`protocols.rules.initial_preferences` takes ``forced``.)

    Attributes
    ----------
    p : numpy.ndarray
        Current distribution.
    decision : int
        Current argmax.
    committed : int
        The committed decision, ``-1`` until the robot commits.
    commit_time : float
    """

    def __init__(
        self,
        params: ConsensusParams,
        initial: Any = None,
        stubborn: tuple[int, int] | None = None,
        forced: int | None = None,
    ) -> None:
        if forced is not None and initial is not None:
            raise ValueError("forced: with initial given, force its rows (initial_preferences)")
        if forced is not None and not 0 <= forced < params.decisions:
            raise ValueError(f"forced: option must be in [0, {params.decisions}), got {forced}")
        self.params = params
        # read on every state message: plain attributes, not a frozen dataclass's fields
        self._eager_groups = params.eager_groups
        self._push_majority = params.push_majority
        self._eager_update = params.eager_update
        self._eager_lag = params.eager_lag
        self._beats = params.leader_beat > 0
        self._flip_update = params.update_on_flip
        self._flip_gap = params.flip_gap  # (read on every state message, as the flags above)
        self._flip_at = -math.inf  # when a neighbour's flip last made us update
        self._push_gap = params.group_push
        self._last_sent = -math.inf
        self._sent_report: GroupReport | None = None
        self.forced = forced
        self.p = None if initial is None else np.array(initial, dtype=float)
        self.stubborn = stubborn
        self.frozen_by_stubborn = False
        self.version = 0
        self.decision = -1
        self.epoch = 0
        self.dec_since = 0  # version at which the current argmax appeared
        self.committed = -1
        self.commit_time = math.nan
        self.adopted = False  # committed to a decision of a wave it was not in
        self.updates = 0
        self.sharpenings = 0
        self.neighbours: tuple[int, ...] = ()
        self.me = -1
        self._seq = 0
        # the latest state message accepted from each neighbour: its version, distribution,
        # echoes and group report are the latest (all grow with the sender's seq)
        self._nb_msg: dict[int, State] = {}
        self._nb_rx: dict[int, float] = {}  # when the neighbour's current version arrived
        self._nb_group: dict[int, GroupReport] = {}
        self._to_learn: list[tuple[int, GroupReport]] = []  # reports not yet merged
        self._used: dict[int, int] = {}
        self._news = 0  # neighbours whose entry is newer than at our last update
        self._fixed: set[int] = set()  # neighbours that told us they never change again
        self._news_fixed = 0  # fixed neighbours among the news
        self._used_sharp: dict[int, int] = {}
        self._dirty = True
        self._tree_dirty = False
        self._vote_deadline = math.inf
        self._sent_sub = 0  # the subtree count of our last state message
        self._ticks_quiet = 0
        self._frozen_wave = NO_WAVE  # the wave we hold our argmax for
        self._aborted = NO_WAVE  # the newest wave known to have failed
        self._commit_wave = NO_WAVE
        self._yes_waves: set[tuple[int, int]] = set()  # waves we voted yes in
        self._changed = -math.inf  # when we last presumed a neighbour crashed or took it back
        self._cut_seen = -math.inf  # the latest such change we know of in our part
        self._frozen_since = math.inf
        self._next_wave = 0.0
        self._failed_waves = 0  # our own waves that failed in a row (the backoff doubles)
        self._settled_since = math.inf
        self._disagree_since = math.inf  # since when our updates disagree with a neighbour
        self.news = Announce()  # the commit, told to every neighbour
        self.tree: GroupTree | None = None
        self.silence = SilenceWatch(params.silence)  # neighbours presumed crashed
        self.links = ReliableLinks(params.rto)
        self.wave = EchoWave(
            self.links, self._vote, self._decide, no_wave=NO_WAVE, stamp=self._stamp
        )

    # -- life cycle ---------------------------------------------------------------------
    def on_start(self, ctx: Context) -> None:
        self.me = ctx.id
        self.neighbours = self._find_neighbours(ctx)
        self.wave.neighbours = self.neighbours
        # every robot of a fixed network starts now: one that never speaks has crashed
        self.silence.expect(self.neighbours, ctx.now)
        d = self.params.decisions
        if self.p is None:
            forced = None if self.forced is None else {0: self.forced}
            self.p = rules.initial_preferences(ctx.rng, 1, d, forced)[0]
        self.p.flags.writeable = False  # shared by our state messages (see _set_p)
        self.decision = rules.dominant(self.p)
        self.tree = self._new_estimator(ctx)
        self.tree.update(self.decision, self.epoch, self._nb_group)
        ctx.set_state(f"d{self.decision}")
        self._broadcast(ctx)

    def on_tick(self, ctx: Context) -> None:
        self.links.retransmit(ctx)
        if self.committed >= 0:
            self._spread_commit(ctx)
            return
        for j in self.silence.silent(self.neighbours, ctx.now):
            self._drop(ctx, j)
        if self._beats and isinstance(self.tree, GroupTree):
            # (tick's answer covers our own report only: a neighbour's new beat does not mark
            # the tree either, see _on_state, so the tree is recomputed on every tick)
            self.tree.tick()
            self._tree_dirty = True
        self._refresh_tree()
        self._update(ctx)
        if self.wave.awaiting_vote:
            self._reconsider_vote(ctx)
        self._maybe_start_wave(ctx)
        self._ticks_quiet += 1
        if self._dirty or self._ticks_quiet >= self.params.heartbeat:
            self._broadcast(ctx)

    # -- messages -----------------------------------------------------------------------
    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        now = ctx.now
        if self.silence.heard(sender, now):
            self._readmit(ctx, sender)
        if isinstance(msg, State):
            self._on_state(ctx, sender, msg, now)
        elif isinstance(msg, Commit):
            self.news.heard_from(sender)
            if self.committed < 0:
                self._commit(ctx, msg.k, msg.decision, told=True)
        else:
            payload = self.links.receive(ctx, sender, msg)
            if payload is not None:
                self.wave.handle(ctx, sender, payload)

    def _on_state(self, ctx: Context, j: int, msg: State, now: float | None = None) -> None:
        # the hottest path of a run (every copy of every state message): attribute
        # look-ups are hoisted into locals, the common "nothing to do" cases exit early
        if self.committed >= 0:
            return
        nb_msg = self._nb_msg
        last = nb_msg.get(j)
        old_v = -1
        if last is not None:
            if msg.seq <= last.seq:
                return  # an old or duplicated copy: nothing new in it
            old_v = last.version
        nb_msg[j] = msg  # its p is stacked when used: most are superseded first
        fixed = self._fixed
        if msg.fixed and j not in fixed:
            fixed.add(j)
        if msg.version > old_v:
            if old_v <= self._used.get(j, -1):
                # j is newly ahead of what our last update used
                if j in fixed:
                    self._news_fixed += 1
                else:
                    self._news += 1
            self._nb_rx[j] = ctx.now if now is None else now
        rep = msg.group
        groups = self._nb_group
        old = groups.get(j)
        # a sender whose report did not change sends the very same object: skip the compare
        moved = False
        if rep is not old:
            groups[j] = rep
            # a report that differs only in its leader's beat (every tick, on every report)
            # changes no size, parent or epoch: the tree reads the beat at its next update
            # (at the latest on our tick), so it is not worth an update per copy
            moved = old is None or not self._beats or rep[:_BEAT] != old[:_BEAT]
            if moved:
                # merged into the tree's epochs just before its next update: the merge is
                # a max, so doing it late gives the same estimate for a fraction of the work
                self._to_learn.append((j, rep))
                self._tree_dirty = True
        if msg.cut > self._cut_seen:
            self._cut_seen = msg.cut
        if msg.aborted > self._aborted:
            self._aborted = msg.aborted
            self._dirty = True
            if self._frozen_wave <= self._aborted:
                self._frozen_wave = NO_WAVE
        if rep is not old and self._push_gap > 0.0:
            self._push(ctx)
        if moved:
            if self._eager_groups:
                if self._refresh_tree():
                    self._broadcast(ctx)  # sizes travel at message speed, not tick speed
            elif self._push_majority:
                me = self.me
                if (
                    rep.parent == me or (old is not None and old.parent == me)
                ) and self._subtree_count_urgent():
                    # a child's count changed (or a child came or went): the end-game
                    # convergecast runs at message speed
                    self._broadcast(ctx)
        # a full round: news from every neighbour whose distribution can still change
        if self._eager_update:
            news = self._news
            if news:  # (need > 0 and news >= need imply news > 0: test the cheap part first)
                need = len(self.neighbours) - len(fixed)
                flip = (
                    self._flip_update
                    and old is not None
                    and rep.decision != old.decision
                    and ctx.now - self._flip_at >= self._flip_gap
                )
                if flip:
                    self._flip_at = ctx.now
                if need > 0 and (flip or (news >= need and self._answered())):
                    version = self.version
                    self._update(ctx)  # a full round of news: no reason to wait for the tick
                    if self.version != version:
                        self._broadcast(ctx)
        if self._may_lead_waves():
            self._maybe_start_wave(ctx)  # the news may be what the wave waited for
        wave = self.wave
        if not wave.voted and wave.awaiting_vote:  # (voted: an attribute, read first)
            self._reconsider_vote(ctx)

    def _answered(self) -> bool:
        """Whether every changing neighbour's latest message echoes a version of ours at most
        ``eager_lag`` updates old: its news answers our recent state (not a delay line)."""
        lag = self._eager_lag
        if lag == 0:
            return True
        me, before, fixed = self.me, self.version - lag, self._fixed
        nb_msg = self._nb_msg
        for j in self.neighbours:
            m = nb_msg.get(j)
            if m is not None and j not in fixed and m.echo.get(me, -1) < before:
                return False
        return True

    def _push(self, ctx: Context) -> None:
        """A neighbour's group report changed: recompute ours, and send it if it changed
        (its leader's beat included), as soon as ``group_push`` seconds have passed since
        our last message. Sizes and beats travel at nearly message speed, and our state
        with them; reports that change on every message cost at most one recomputation
        and one send per gap."""
        if not ctx.has_timer("push"):
            ctx.set_timer("push", max(0.0, self._last_sent + self._push_gap - ctx.now))

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        if name == "push" and self.committed < 0:
            self._tree_dirty = True  # (a neighbour's new beat alone does not mark it)
            self._refresh_tree()
            assert self.tree is not None
            if self.tree.report is not self._sent_report:
                self._broadcast(ctx)

    def _subtree_count_urgent(self) -> bool:
        """Whether our group is a majority and our subtree count changed since we last
        sent it (then the root's count of the whole group is waiting for ours)."""
        if not self._in_majority():
            return False
        self._refresh_tree()
        assert self.tree is not None
        return self.tree.report.sub != self._sent_sub

    def _in_majority(self) -> bool:
        """Whether our group-size estimate is over half of N."""
        tree = self.tree
        assert tree is not None
        return 2 * tree.report.size > tree.n

    def _refresh_tree(self) -> bool:
        """Recompute our group report if a neighbour's changed (lazily: at most once per
        use, not once per message); True if our report changed."""
        if not self._tree_dirty:
            return False
        self._tree_dirty = False
        tree = self.tree
        assert tree is not None
        if self._to_learn:
            for j, rep in self._to_learn:
                tree.learn(j, rep)
            self._to_learn.clear()
        before = tree.report
        after = tree.update(self.decision, self.epoch, self._nb_group)
        if after is not before and after != before:
            self._dirty = True
            return True
        return False

    def _broadcast(self, ctx: Context) -> None:
        assert self.tree is not None and self.p is not None
        self._refresh_tree()
        self._seq += 1
        # self.p is read-only and replaced, never changed in place (see _set_p); the echo
        # is a copy, so the message stays a snapshot of what we knew when we sent it
        echo = {j: m.version for j, m in self._nb_msg.items()}
        fixed = self.frozen_by_stubborn
        report = self.tree.report
        if self.params.push_majority:
            self._sent_sub = report.sub  # (loop robots' arc reports have no subtrees)
        msg = State(
            self._seq, self.version, self.p, echo, report, self._aborted, fixed, self._cut_seen
        )
        ctx.broadcast(msg)
        self._dirty = False
        self._ticks_quiet = 0
        self._last_sent = ctx.now
        self._sent_report = report

    # -- crash detection ----------------------------------------------------------------
    def _drop(self, ctx: Context, j: int) -> None:
        """Presume neighbour j crashed: forget it everywhere (the rule, tree, waves)."""
        self._set_neighbours(tuple(k for k in self.neighbours if k != j))
        self.wave.drop(ctx, j)
        self.links.forget(j)
        for table in (self._nb_msg, self._nb_group, self._nb_rx, self._used):
            table.pop(j, None)
        self._fixed.discard(j)
        assert self.tree is not None
        self.tree.retire(j)  # its leader claims, still relayed by others, are ghosts now
        self._recount_news()
        self._tree_dirty = self._dirty = True
        self._neighbours_changed(ctx)
        ctx.record("presumed_crashed", neighbour=j)

    def _readmit(self, ctx: Context, j: int) -> None:
        """A dropped neighbour spoke again: it was slow, not crashed."""
        self._set_neighbours(tuple(sorted((*self.neighbours, j))))
        if self.wave.active:
            self.wave.ok = False  # it may have missed this wave: vote it down, retry later
        if self.committed >= 0:
            # a cut healed and it may not know our decision: announce it again (until it
            # is heard back), or its part may go on to decide on its own
            ctx.resume_ticks()
        self._neighbours_changed(ctx)
        ctx.record("readmitted", neighbour=j)

    def _neighbours_changed(self, ctx: Context) -> None:
        """Our set of presumed-crashed neighbours changed: a wave's part is not quiet."""
        self._changed = self._cut_seen = ctx.now
        self._dirty = True  # tell the part (State.cut)

    def _stamp(self, ctx: Context) -> float:
        """What our echoes carry to the wave's root: when our neighbour set last changed."""
        return self._changed

    def _cut_quiet(self, now: float) -> bool:
        """Whether our part is known to be cut off and has been quiet for ``part_quiet``."""
        cut = self._cut_seen
        return cut > -math.inf and now - cut >= self.params.part_quiet

    def _set_neighbours(self, nbs: tuple[int, ...]) -> None:
        self.neighbours = nbs
        self.wave.neighbours = nbs

    def _recount_news(self) -> None:
        used, fixed = self._used, self._fixed
        self._news = self._news_fixed = 0
        for k in self.neighbours:
            m = self._nb_msg.get(k)
            if m is not None and m.version > used.get(k, -1):
                if k in fixed:
                    self._news_fixed += 1
                else:
                    self._news += 1

    # -- the consensus rule -------------------------------------------------------------
    @property
    def frozen(self) -> bool:
        """Whether the robot must not change its distribution now."""
        return self._frozen_wave > NO_WAVE or self.frozen_by_stubborn or self.committed >= 0

    def _update(self, ctx: Context) -> None:
        nbs = self.neighbours
        if self.stubborn is not None and self.updates >= self.stubborn[1] and not self.frozen:
            self._set_p(ctx, rules.force_option(self.p, self.stubborn[0]))
            self.frozen_by_stubborn = True  # from now on it skips its updates, as in the reference
            self._fix_estimator()
        if self._news == 0 and self._news_fixed == 0:
            return  # rule (i): nothing new
        nb_msg = self._nb_msg
        if self.frozen or len(nb_msg) < len(nbs):
            return  # wait until every neighbour has been heard from at least once
        prm, now = self.params, ctx.now
        self._refresh_tree()
        assert self.tree is not None
        stack = np.array([self.p, *self._rows(nbs)], dtype=float)
        agree = self._all_agree(nbs)
        weights = None
        fresh = False
        if agree:  # (only the agreeing branch sharpens)
            self._disagree_since = math.inf
            nb_rx, used_sharp, limit, fixed = self._nb_rx, self._used_sharp, prm.fresh, self._fixed
            # rule (ii); a fixed neighbour's entry is its value for good, so never stale
            fresh = all(
                j in fixed
                or (nb_msg[j].version > used_sharp.get(j, -1) and now - nb_rx[j] <= limit)
                for j in nbs
            )
        else:
            own = self._weight(self.tree.report) if prm.host_weight == "group" else 1.0
            weights = [own, *self._weights(nbs)]
            self._disagree_since = min(self._disagree_since, now)
            if prm.tie_break and now - self._disagree_since >= prm.tie_patience:
                # a boundary that has not moved for so long may be a stalemate the
                # reference's weights hold for ever: side with the strongest group
                weights = self._break_stalemate(weights, nbs)
        new, sharpened = rules.consensus_update_stacked(
            stack, agree, weights, sharpen_allowed=fresh
        )
        self._used = {j: nb_msg[j].version for j in nbs}
        self._news = self._news_fixed = 0
        if sharpened:
            self._used_sharp = dict(self._used)
            self.sharpenings += 1
        self.updates += 1
        self._set_p(ctx, new)

    # -- hooks a topology-specific variant overrides (see protocols.consensus.loop) ----------
    def _find_neighbours(self, ctx: Context) -> tuple[int, ...]:
        """The robots we talk to: those sensed within radio range (a fixed network)."""
        rc = ctx.config.comm_range
        return tuple(n.id for n in ctx.sense() if n.dist <= rc)

    def _new_estimator(self, ctx: Context) -> Any:
        """The group-size estimator (a leader tree on a general graph)."""
        prm = self.params
        return GroupTree(ctx.id, ctx.config.robots, prm.senior_leader, prm.leader_beat)

    def _fix_estimator(self) -> None:
        """Our decision is final (stubborn): tell the group-size tree, so that we outrank
        leaders that may still change and newcomers cannot take the lead over."""
        if isinstance(self.tree, GroupTree):  # (a loop's arc counter has no leaders)
            self.tree.fix()
            self._tree_dirty = True

    def _rows(self, nbs: tuple[int, ...]) -> list[Any]:
        """Neighbour distributions as the update uses them (rows of one stacked array)."""
        nb_msg = self._nb_msg
        return [nb_msg[j].p for j in nbs]

    def _agrees(self, j: int) -> bool:
        """Whether neighbour j's last report is consistent with our argmax."""
        return self._nb_group[j].decision == self.decision

    def _all_agree(self, nbs: tuple[int, ...]) -> bool:
        """Whether every neighbour agrees (:meth:`_agrees`), inlined for the common case."""
        dec, groups = self.decision, self._nb_group
        return all(groups[j].decision == dec for j in nbs)

    def _weights(self, nbs: tuple[int, ...]) -> list[float]:
        """Neighbour weights of the disagreeing branch."""
        groups, weight = self._nb_group, self._weight
        return [weight(groups[j]) for j in nbs]

    def _may_lead_waves(self) -> bool:
        """Whether this robot may start termination waves: the leader of its group tree
        (the lowest live id of its group, or the steadiest with ``senior_leader``), so
        that when the designated first root crashes the next leader takes over."""
        tree = self.tree
        return tree is not None and tree.report.leader == self.me

    def _fallback_allowed(self) -> bool:
        """Whether a wave may start after ``wave_fallback`` settled seconds although the
        group looks short of the quorum (crashed robots never report): only for a group
        of over half of N, so small groups' leaders do not flood the swarm with waves."""
        return self._in_majority()

    def _wave_value(self) -> int:
        """What a termination wave asks every robot to hold (here: the argmax)."""
        return self.decision

    def _break_stalemate(self, weights: list[float], nbs: tuple[int, ...]) -> list[float]:
        """A stuck boundary: only the strongest group's rows count
        (:func:`protocols.rules.stalemate_weights`); a stubborn neighbour, or a group a
        stubborn robot leads, is the strongest, since it can never give way."""
        assert self.tree is not None
        groups, own, fixed = self._nb_group, self.tree.report, self._fixed
        keys = [own.decision, *(groups[j].decision for j in nbs)]
        final = [own.leader_fixed, *(j in fixed or groups[j].leader_fixed for j in nbs)]
        return rules.stalemate_weights(weights, keys, final)

    def _weight(self, rep: GroupReport) -> float:
        if self.params.tie_break:
            return rules.tie_break_weight(float(rep.size), rep.decision, self.params.decisions)
        return float(rep.size)

    def _set_p(self, ctx: Context, new: np.ndarray) -> None:
        new.flags.writeable = False  # it goes out in state messages as it is
        self.p = new
        self.version += 1
        dec = int(new.argmax())  # rules.dominant, without the wrapper
        if dec != self.decision:
            self.decision, self.dec_since = dec, self.version
            self.epoch += 1
            ctx.set_state(f"d{dec}")
            # the report is recomputed when next used (always before the next message): with
            # the same decision and no neighbour news it could not change at all
            self._tree_dirty = True
        self._dirty = True

    @property
    def commit_wave(self) -> tuple[int, int]:
        """The wave whose decision we committed (``NO_WAVE`` until we commit)."""
        return self._commit_wave

    @property
    def settled(self) -> bool:
        """Rule (iii): every neighbour reports our argmax and has seen it."""
        nb_msg, me, since = self._nb_msg, self.me, self.dec_since
        return all(
            j in nb_msg and self._agrees(j) and nb_msg[j].echo.get(me, -1) >= since
            for j in self.neighbours
        )

    # -- termination --------------------------------------------------------------------
    def _maybe_start_wave(self, ctx: Context) -> None:
        if self.wave.active or not self._may_lead_waves() or self.committed >= 0:
            return
        if self._frozen_wave > NO_WAVE and not self._frozen_for_a_lost_wave(ctx):
            return
        if not self.settled:
            self._settled_since = math.inf
            return
        self._settled_since = min(self._settled_since, ctx.now)
        self._refresh_tree()
        assert self.tree is not None
        whole = self.tree.report.size >= self.params.wave_quorum * ctx.config.robots
        waited = ctx.now - self._settled_since >= self.params.wave_fallback
        waited = waited and (self._fallback_allowed() or self._cut_quiet(ctx.now))
        if ctx.now >= self._next_wave and (whole or waited):
            count = max(self.wave.k[0], self._aborted[0]) + 1
            ctx.record("wave_start", k=(count, self.me), decision=int(self._wave_value()))
            self.wave.start(ctx, (count, self.me), self._wave_value())

    def _frozen_for_a_lost_wave(self, ctx: Context) -> bool:
        """Whether we, a leader, have held our argmax for another root's wave so long
        (``wave_fallback``) that its root must be gone: a root that crashed mid-wave
        leaves its yes-voters frozen for ever. Our own, newer wave then takes them over
        (they stay frozen, now for it); if the old root was alive after all, the newer
        wave just fails its wave at every robot it reaches: safe either way."""
        return (
            self._frozen_wave[1] != self.me
            and ctx.now - self._frozen_since >= self.params.wave_fallback
        )

    def _vote(self, ctx: Context, k: tuple[int, int], decision: Any) -> bool | None:
        if self.committed >= 0 or k <= self._aborted:
            # (a failed wave's abort can overtake its probe: freezing for it would be for
            # good, since that abort has already been heard)
            return False
        if self._wave_value() == decision:
            self._freeze(ctx, k)
            return True
        if self.params.wave_quorum >= 1.0 or self.settled:
            return False  # settled on another value: this wave cannot succeed soon
        # not settled yet: it may still come round to the wave's value (the wave started
        # before the whole swarm was counted); the echo waits, the probe goes on
        self._vote_deadline = ctx.now + self.params.patience
        return None

    def _freeze(self, ctx: Context, k: tuple[int, int]) -> None:
        """Hold the argmax until wave k's outcome is known (a yes vote)."""
        self._frozen_wave = k
        self._yes_waves.add(k)
        self._frozen_since = ctx.now

    def _reconsider_vote(self, ctx: Context) -> None:
        """Cast a deferred vote once the robot holds the wave's value (yes, and freeze),
        has settled on another (no) or has waited ``patience`` (no)."""
        wave = self.wave
        if wave.k <= self._aborted:
            wave.cast(ctx, False)  # its abort arrived first
        elif self._wave_value() == wave.payload:
            self._freeze(ctx, wave.k)
            wave.cast(ctx, True)
        elif ctx.now >= self._vote_deadline or self.settled:
            wave.cast(ctx, False)

    def _decide(self, ctx: Context, k: tuple[int, int], decision: Any, ok: bool) -> None:
        if self.committed >= 0:
            # we adopted another part's decision while our wave ran: it cannot commit
            ctx.record("wave", k=k, decision=int(decision), ok=False, voters=self.wave.count)
            return
        # a wave that reached no majority of the N robots may have run inside a partition
        # (or on stale size estimates): the robots cut off could hold another decision
        wave = self.wave
        majority = 2 * wave.count > ctx.config.robots
        # ... unless it reached a whole part that has been cut off and quiet long enough
        # (with no change at all, a yes from everyone reached every robot: no part)
        latest = wave.latest
        part = ok and not majority and -math.inf < latest <= ctx.now - self.params.part_quiet
        ok = ok and (majority or part)
        ctx.record("wave", k=k, decision=int(decision), ok=ok, voters=wave.count)
        if part:
            ctx.record(
                "part", k=k, decision=int(decision), voters=wave.count, quiet_since=wave.latest
            )
        if ok:
            self._commit(ctx, k, int(decision))
            return
        self._aborted = max(self._aborted, k)
        self._frozen_wave = NO_WAVE
        prm = self.params
        self._next_wave = ctx.now + min(prm.wave_backoff * 2**self._failed_waves, prm.wave_fallback)
        self._failed_waves += 1
        self._settled_since = math.inf
        self._broadcast(ctx)

    def _commit(self, ctx: Context, k: tuple[int, int], decision: int, told: bool = False) -> None:
        self.committed = decision
        self._commit_wave = k
        self.commit_time = ctx.now
        if told and k not in self._yes_waves:
            # a wave we were not in: a part we were cut from decided (and the cut healed
            # before our part did): adopt its decision, and say so
            self.adopted = True
            ctx.record("commit", k=k, decision=decision, own=self.decision, adopted=True)
            self.wave.fail(ctx)  # a wave of our part we still hold a vote in must fail
        else:
            ctx.record("commit", k=k, decision=decision, own=self.decision)
        ctx.set_state(f"committed{decision}")
        self.news.say(ctx, Commit(k, decision))

    def _spread_commit(self, ctx: Context) -> None:
        if self.news.repeat(ctx, self.neighbours, Commit(self._commit_wave, self.committed)):
            if self.links.idle:
                ctx.pause_ticks()  # everyone around knows: let the run go quiescent
