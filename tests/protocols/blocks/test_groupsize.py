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
