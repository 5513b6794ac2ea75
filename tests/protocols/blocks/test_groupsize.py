"""The group-size leader tree: who leads, and fixed (stubborn) leaders first."""

from __future__ import annotations

from protocols.blocks.groupsize import GroupReport, GroupTree


def _root(who: int, *, size: int = 1, fixed: bool = False, decision: int = 1) -> GroupReport:
    """The report of a robot that leads its own tree (epoch 1)."""
    return GroupReport(decision, 1, who, 1, 0, -1, size, size, (), fixed)


def test_lowest_id_leads_by_default():
    tree = GroupTree(5, 100)
    rep = tree.update(1, 0, {2: _root(2), 8: _root(8, size=10)})
    assert (rep.leader, rep.parent, rep.hops) == (2, 2, 1)
    assert not rep.leader_fixed


def test_fixed_leader_outranks_a_lower_id_newcomer():
    # robot 8 never changes its decision again; robot 2 has just joined the group at its
    # border: with the lowest id alone 2 would take the lead and the estimate would restart
    tree = GroupTree(5, 100)
    rep = tree.update(1, 0, {2: _root(2), 8: _root(8, size=10, fixed=True)})
    assert (rep.leader, rep.parent, rep.leader_fixed) == (8, 8, True)
    assert rep.size == 10  # the fixed leader's count reaches us at once


def test_a_fixed_robot_keeps_its_own_lead():
    tree = GroupTree(8, 100)
    assert tree.update(1, 1, {2: _root(2)}).leader == 2
    tree.fix()
    rep = tree.update(1, 1, {2: _root(2)})
    assert (rep.leader, rep.parent, rep.leader_fixed) == (8, -1, True)


def test_fixed_leaders_among_themselves_go_by_the_rule():
    tree = GroupTree(5, 100)
    reps = {8: _root(8, fixed=True), 9: _root(9, fixed=True), 2: _root(2)}
    assert tree.update(1, 0, reps).leader == 8
    senior = GroupTree(5, 100, senior=True)
    reps[9] = GroupReport(1, 0, 9, 0, 0, -1, 1, 1, (), True)  # 9 changed decision less often
    assert senior.update(1, 0, reps).leader == 9


def test_other_decisions_do_not_count():
    tree = GroupTree(9, 100)
    rep = tree.update(1, 0, {8: _root(8, fixed=True, decision=0), 7: _root(7)})
    assert (rep.leader, rep.leader_fixed) == (7, False)


def _follower(leader: int, *, beat: int, hops: int = 1, parent: int = -1, sub: int = 1,
              size: int = 1) -> GroupReport:
    """The report of a robot that follows ``leader`` (epoch 1) and heard its beat ``beat``."""
    return GroupReport(1, 1, leader, 1, hops, parent, sub, size, (), False, beat)


def test_a_leader_beats_every_tick_and_followers_pass_on_the_freshest_beat():
    lead = GroupTree(2, 100, beat_timeout=4)
    lead.update(1, 1, {})
    for _ in range(3):
        assert lead.tick()  # our beat grew: the report must be recomputed
    assert lead.update(1, 1, {}).beat == 3
    tree = GroupTree(5, 100, beat_timeout=4)
    # two routes to leader 2: the beat is the freshest of them, whichever is the parent
    rep = tree.update(1, 0, {7: _follower(2, beat=5, hops=1), 9: _follower(2, beat=8, hops=2)})
    assert (rep.leader, rep.parent, rep.beat) == (2, 7, 8)


def test_a_claim_whose_beat_stops_dies_and_a_newer_beat_revives_it():
    # robots 7 and 9 pass round the claim of leader 2, who has left them (a ghost)
    tree = GroupTree(5, 100, beat_timeout=4)
    ghost = {7: _follower(2, beat=6, size=40), 9: _follower(2, beat=6, hops=2, size=40)}
    assert tree.update(1, 0, ghost).leader == 2
    for _ in range(4):
        assert not tree.tick()  # within the time-out: still followed
        assert tree.update(1, 0, ghost).leader == 2
    assert tree.tick()  # a fifth tick with no newer beat: the claim is dead
    rep = tree.update(1, 0, ghost)
    assert (rep.leader, rep.parent, rep.size) == (5, -1, 1)  # we lead our own tree again
    # the leader was only slow to be heard: its next beat brings the claim back
    rep = tree.update(1, 0, {**ghost, 7: _follower(2, beat=7, size=40)})
    assert (rep.leader, rep.size) == (2, 40)


def test_without_a_time_out_claims_never_die_and_carry_no_beat():
    tree = GroupTree(5, 100)
    ghost = {7: _follower(2, beat=6, size=40)}
    for _ in range(50):
        assert not tree.tick()
    rep = tree.update(1, 0, ghost)
    assert (rep.leader, rep.size, rep.beat) == (2, 40, 0)
