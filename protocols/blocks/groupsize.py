"""Group-size estimates by messages: a leader tree inside every same-decision group.

The reference weights averaging by the size of each robot's same-decision component, a
global quantity. Here each robot computes an estimate from its neighbours' last reports:

* **Leader** = the smallest id reachable through same-decision neighbours, tagged with that
  robot's decision *epoch* (it increments whenever the robot changes its decision). A
  claim ``(leader, epoch)`` older than an epoch the robot has heard of is stale: the leader
  has left. Stale claims are rejected and the news ``(leader, newer epoch)`` is passed on,
  so ghost leaders die out at message speed instead of counting to infinity.
* **Leaders beat** (with ``beat_timeout``): the leader's tick count travels down its tree
  in every report, and a claim whose beat has not grown for ``beat_timeout`` ticks is
  dead. A pocket cut off from its leader while the leader was still in its decision (the
  robots between them changed decision first) hears no epoch news and would otherwise
  pass the claim round for ever, its hops and sizes counting up to N.
* **Fixed robots lead first.** A robot that will never change its decision again (a
  stubborn robot) says so in its claims, and a fixed leader outranks any robot that may
  still change. Its claim never goes stale, and no robot joining the group from outside can
  take it over. (With the lowest id alone, each low-id robot that joins the group at its
  border takes over the lead. The tree is then rebuilt from that robot, and the size
  estimate of the whole group falls to near one until the convergecast catches up. At a
  flickering border that happens over and over: a growing stubborn group looked small for
  ever, and it never won.)
* **Tree**: hops to the leader and a parent one hop closer; ``sub`` = 1 + the children's
  ``sub`` (convergecast), ``size`` = the root's ``sub`` passed down (broadcast).

Estimates lag the truth by about twice the group depth in message delays and may be off
while groups change; they are always in ``[1, N]``.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["GroupReport", "GroupTree"]

_NEWS_KEPT = 6  # retirement notices carried at most (bounded message size)


class GroupReport(NamedTuple):
    """What a robot tells its neighbours about its group (part of its state message).

    A named tuple (immutable, compared field by field) rather than a frozen dataclass: one
    is built on nearly every update, and it is four times cheaper to build."""

    decision: int
    epoch: int
    leader: int
    leader_epoch: int
    hops: int
    parent: int
    sub: int
    size: int
    news: tuple[tuple[int, int], ...] = ()
    leader_fixed: bool = False  # the leader never changes its decision again
    beat: int = 0  # the leader's tick count, as far as this robot has heard it


class GroupTree:
    """One robot's group-size estimator.

    Parameters
    ----------
    me : int
        The robot's id.
    n_robots : int
        Number of robots N (a design parameter every robot knows).
    senior : bool
        Lead by seniority: the lowest ``(decision epoch, id)`` instead of the lowest id.

    Attributes
    ----------
    fixed : bool
        This robot never changes its decision again (set by :meth:`fix`): it outranks every
        leader that is not fixed.
    """

    __slots__ = (
        "me", "n", "senior", "fixed", "known_epoch", "news", "report", "beat_timeout",
        "ticks", "dead", "_claim", "_claim_beat", "_claim_tick",
    )  # fmt: skip

    def __init__(
        self, me: int, n_robots: int, senior: bool = False, beat_timeout: int = 0
    ) -> None:
        self.me = me
        self.n = n_robots
        self.senior = senior
        self.fixed = False
        self.known_epoch: dict[int, int] = {}
        self.news: list[tuple[int, int]] = []
        self.report = GroupReport(-1, 0, me, 0, 0, -1, 1, 1)
        self.beat_timeout = beat_timeout
        self.ticks = 0  # our own tick count: our beat while we lead
        # leader -> (epoch, beat) of its newest claim found dead: a claim no newer is a ghost
        self.dead: dict[int, tuple[int, int]] = {}
        self._claim = (me, 0)  # (leader, leader epoch) we follow, and its freshest beat
        self._claim_beat = 0
        self._claim_tick = 0  # our tick count when that beat last grew

    def learn(self, sender: int, rep: GroupReport) -> None:
        """Merge the epochs a neighbour's report reveals."""
        known = self.known_epoch
        if rep.epoch > known.get(sender, -1):
            known[sender] = rep.epoch
        if rep.leader_epoch > known.get(rep.leader, -1):
            known[rep.leader] = rep.leader_epoch
        for who, epoch in rep.news:
            if epoch > known.get(who, -1):
                known[who] = epoch

    def retire(self, who: int) -> None:
        """Robot ``who`` is presumed crashed: treat its claims as a leader as stale.

        A crashed robot's epoch never grows again, so without this its leader claims,
        relayed from robot to robot, would live on (each hop adds one, up to N). Bumping
        the epoch we know of makes them stale, and the news spreads at message speed."""
        newer = self.known_epoch.get(who, 0) + 1
        self.known_epoch[who] = newer
        self._file_news(who, newer)

    def tick(self) -> bool:
        """One control period passed: our beat grows, and the claim we follow dies if its
        beat has not grown for ``beat_timeout`` ticks. True if the report must be
        recomputed.

        A leader's claim lives only while its beat keeps coming: a group cut off from its
        leader (the leader changed decision, or the robots between it and the group did)
        would otherwise pass its stale claim round and round, counting hops and sizes up
        to N, and a pocket of a few robots that believes it is the whole swarm outweighs
        every neighbour and never gives way. A claim found dead comes back to life if a
        newer beat of it arrives (the leader was only slow to be heard)."""
        self.ticks += 1
        if not self.beat_timeout:
            return False
        leader = self._claim[0]
        if leader == self.me:
            return True  # our beat grew
        if self.ticks - self._claim_tick > self.beat_timeout:
            self.dead[leader] = (self._claim[1], self._claim_beat)
            return True
        return False

    def fix(self) -> None:
        """This robot will never change its decision again: from the next :meth:`update`
        on, its own claim outranks every leader that may still change."""
        self.fixed = True

    def _file_news(self, who: int, epoch: int) -> None:
        """Carry ``(who, epoch)`` in our reports, replacing older news of ``who`` and
        dropping the oldest beyond ``_NEWS_KEPT``."""
        self.news = [(w, e) for w, e in self.news if w != who][-(_NEWS_KEPT - 1) :]
        self.news.append((who, epoch))

    def _follow(
        self, leader: int, lepoch: int, same: list[tuple[int, GroupReport]]
    ) -> int:
        """The beat of the claim we now follow: our own ticks if we lead, else the freshest
        beat any neighbour reports for it (and when it grew, for :meth:`tick`)."""
        if not self.beat_timeout:
            return 0
        if leader == self.me:
            self._claim = (leader, lepoch)
            return self.ticks
        beat = 0
        for _, r in same:
            if r.leader == leader and r.leader_epoch == lepoch and r.beat > beat:
                beat = r.beat
        if self._claim != (leader, lepoch):
            self._claim = (leader, lepoch)
            self._claim_beat, self._claim_tick = beat, self.ticks
        elif beat > self._claim_beat:
            self._claim_beat, self._claim_tick = beat, self.ticks
        return beat

    def _stale(self, leader: int, epoch: int) -> bool:
        newer = self.known_epoch.get(leader, -1)
        if epoch < newer:  # a ghost: the leader has changed its decision since
            if all(w != leader or e < newer for w, e in self.news):
                self._file_news(leader, newer)
            return True
        return False

    def update(self, decision: int, epoch: int, reports: dict[int, GroupReport]) -> GroupReport:
        """Recompute this robot's report from the neighbours' latest ``reports``.

        Parameters
        ----------
        decision, epoch : int
            The robot's current decision and decision epoch.
        reports : dict
            Latest report of each neighbour that has reported.
        """
        me, n, known = self.me, self.n, self.known_epoch
        if epoch > known.get(me, -1):
            known[me] = epoch
        best = (me, epoch, 0, -1)  # (leader, leader_epoch, hops, parent)
        # (the candidates' keys end with the neighbour's id, so no two tie and the order
        # of the scan does not change the result; sorted, the order of the retirement
        # notices that _stale files does not depend on arrival order either)
        same = [(j, r) for j, r in sorted(reports.items()) if r.decision == decision]
        # senior: the leader is the member that changed its decision least often (then the
        # smallest id), so robots flickering at a group's border never lead it
        senior = self.senior
        # a fixed leader first (rank 0), then the rule's order
        fixed = self.fixed
        key = (not fixed, epoch if senior else 0, me, 0, -1)
        kids = []  # reports naming us their parent (their subtrees may count under us)
        dead = self.dead
        for j, r in same:
            # one unpacking instead of an attribute look-up per field (run once per report
            # on nearly every update of every robot)
            _, _, leader, lepoch, hops, parent, _, _, _, lfixed, beat = r
            if parent == me:
                kids.append(r)
            hops += 1
            if hops >= n or leader == me:
                continue
            if lepoch < known.get(leader, -1) and self._stale(leader, lepoch):
                continue
            if dead and leader in dead and (lepoch, beat) <= dead[leader]:
                continue  # a claim whose leader stopped beating: a ghost
            cand = (not lfixed, lepoch if senior else 0, leader, hops, j)
            if cand < key:
                key = cand
                best = (leader, lepoch, hops, j)
                fixed = lfixed
        leader, lepoch, hops, parent = best
        beat = self._follow(leader, lepoch, same)
        sub = 1
        for r in kids:
            if r.leader == leader and r.leader_epoch == lepoch:
                sub += r.sub
        if sub > n:
            sub = n
        if parent < 0:
            size = sub
        else:
            size = max(sub, min(reports[parent].size, n))
        fields = (
            decision, epoch, leader, lepoch, hops, parent, sub, size, tuple(self.news), fixed,
            beat,
        )  # fmt: skip
        if fields == self.report:
            # keep the old object when nothing changed: receivers skip the compare by identity
            return self.report
        self.report = GroupReport(*fields)
        return self.report
