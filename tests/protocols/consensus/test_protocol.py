"""Full-simulation and unit tests of the free-running consensus (Mode B)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocols import rules
from protocols.blocks.echo_wave import Probe, WaveEcho
from protocols.blocks.groupsize import GroupReport
from protocols.blocks.reliable import Data
from protocols.consensus.protocol import NO_WAVE, ConsensusParams, ConsensusRobot, State
from protocols.consensus.run import _entropy_sum, run_consensus_sim
from protocols.oracles.lockstep import legacy_rng
from swarm_des.config import RadioConfig
from swarm_des.networks import (
    generate_network,
    load_network,
    place_network,
)
from swarm_des.simulation import Simulation
from swarm_des.testing import (
    FakeContext,
    HypothesisSchedule,
    fault_plans,
    placements,
    radio_configs,
)
from swarm_des.world import Neighbour
from tests.protocols.kit_props import CAP, NETWORKS, consensus_outcome


def _check(summary: dict, robots: int) -> None:
    assert summary["agreement"], summary
    assert not summary["early_commit"], summary
    assert summary["commit_time"] is not None and summary["commit_time"] < CAP
    assert summary["first_agreement_time"] <= summary["commit_time"]
    assert summary["robots"] == robots


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.data(),
    seed=st.integers(0, 2**16),
    d=st.integers(2, 8),
    loss=st.floats(0.0, 0.2),
)
def test_property_a_crash_anywhere_still_ends_in_one_decision(data, seed, d, loss):
    # one robot that is not a cut vertex (any robot, the first root included) crashes at
    # any time, and Hypothesis perturbs some copies: every other robot still commits one
    # decision, never early (the kit's checkers, at every commit event)
    pl = data.draw(placements(("trigrid",), min_size=4, max_size=80), label="network")
    plan = data.draw(
        fault_plans(pl, horizon=2.0, min_crashes=1, max_partitions=0, max_bursts=0),
        label="faults",
    )
    out = consensus_outcome(
        pl,
        seed=seed,
        params=ConsensusParams(decisions=d),
        radio=RadioConfig(loss=loss),
        faults=plan.faults,
        schedule=HypothesisSchedule(data),
        until=CAP,
    )
    assert out.message is None, out.message


@pytest.mark.parametrize("d", [2, 10, 30])
def test_consensus_on_30_1(d):
    pl = place_network(load_network("30-1"))
    summary, sim, _, metrics = run_consensus_sim(pl, ConsensusParams(decisions=d), seed=3)
    _check(summary, 30)
    decision = summary["decision"]
    assert all(r.committed == decision == r.decision for r in sim.protocols)
    assert metrics.groups[-1] == 1 and metrics.agreeing[-1] == 1.0
    assert len(metrics.times) == len(metrics.entropy_sum) > 5


def test_same_seed_same_trace_and_different_seeds_differ():
    pl = place_network(load_network("30-1"))
    runs = [run_consensus_sim(pl, ConsensusParams(decisions=5), seed=s)[2] for s in (1, 1, 2)]
    assert runs[0].digest() == runs[1].digest()
    assert runs[0].digest() != runs[2].digest()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pl=NETWORKS,
    seed=st.integers(0, 2**16),
    d=st.integers(2, 12),
    radio=radio_configs(duplications=(0.0, 0.1, 0.2)),
    data=st.data(),
)
def test_property_every_robot_commits_the_same_decision(pl, seed, d, radio, data):
    # agreement, validity, integrity, termination by CAP, no commit before agreement and
    # the message accounting, on any connected network, radio and perturbed schedule
    out = consensus_outcome(
        pl,
        seed=seed,
        params=ConsensusParams(decisions=d),
        radio=radio,
        schedule=HypothesisSchedule(data),
        until=CAP,
    )
    assert out.message is None, out.message


def _storm_case(lag: int):
    """The case Hypothesis drew that stormed: a 4-cycle, a constant latency, 20 %
    duplication and seven perturbed copies (the saved example, replayed exactly)."""
    import networkx as nx

    from swarm_des.networks import Placement
    from swarm_des.schedule import Perturbation, Schedule

    a, b = 1.4115223689149765, 1.0307611844574882
    pl = Placement(
        positions=np.array([(a, b), (b, a), (0.65, b), (b, 0.65)]), comm_range=0.65,
        arena=(2.0615223689149764, 2.0615223689149764), graph=nx.cycle_graph(4),
    )  # fmt: skip
    copies = [
        (45, "duplicate", 0.03116287341956093, 0, 3), (100, "lose", 0.0, 0, 1),
        (155, "lose", 0.0, 3, 2), (330, "duplicate", 0.46429987002649475, 0, 1),
        (395, "delay", 2.225073858507203e-309, 0, 3), (461, "delay", 1.0023055959941853e-274, 2, 3),
        (632, "duplicate", 0.37255184746006526, 2, 1),
    ]  # fmt: skip
    schedule = Schedule(
        tuple(
            Perturbation(c, act, delay, kind="State", sender=i, receiver=j)
            for c, act, delay, i, j in copies
        )
    )
    radio = RadioConfig(latency="const:0.036301785322517634", duplication=0.2)
    return Simulation(
        pl.swarm_config(awake=True, radio=radio),
        lambda i: ConsensusRobot(ConsensusParams(decisions=9, eager_lag=lag)),
        seed=2009,
        positions=pl.positions,
        schedule=schedule.source(),
    )


def test_a_delay_line_storm_dies_once_eager_updates_wait_for_echoes():
    # Without the wait (eager_lag 0) each robot averaged its fresh state with its
    # neighbours' from a latency ago, 1,000 times a second: the halves of the cycle held
    # two options in antiphase and the message rate grew without bound
    def done(s: Simulation) -> bool:
        return all(p.committed >= 0 for p in s.protocols)

    sim = _storm_case(lag=0)
    first = sim.run(until=3.0, stop_when=done).metrics["messages_sent"]
    second = sim.run(until=6.0, stop_when=done).metrics["messages_sent"] - first
    assert not done(sim)
    assert first > 3_000 and second > 3 * first  # 4,726 then 14,638: a storm that grows
    # the same storm, three seconds in, with the wait switched on: it dies out and they commit
    sim = _storm_case(lag=0)
    before = sim.run(until=3.0).metrics["messages_sent"]
    for robot in sim.protocols:
        robot._eager_lag = ConsensusParams().eager_lag
    result = sim.run(until=10.0, stop_when=done)
    assert result.stop_reason == "stop_when" and sim.env.now < 4.0
    assert result.metrics["messages_sent"] - before < 500
    assert len({p.committed for p in sim.protocols}) == 1


def test_survives_heavy_loss_and_duplication():
    pl = place_network(load_network("50-1"))
    radio = RadioConfig(latency="exp:0.02", loss=0.3, duplication=0.2)
    summary, *_ = run_consensus_sim(
        pl, ConsensusParams(decisions=4), seed=5, config=pl.swarm_config(awake=True, radio=radio)
    )
    _check(summary, 50)


@pytest.mark.parametrize("senior", [False, True], ids=["lowest-id", "senior"])
def test_committed_stubborn_minority_reverses_the_decision(senior):
    # the reference's experiment on 100-3: forced top-right nodes, then 20 stubborn nodes that
    # commit to option 1 after their 5th update. With plain min-id leaders the growing
    # stubborn group's size estimate collapsed each time a low-id border robot joined and
    # left it (median estimate 4 of 39 members), so half the seeds stalled 77:23. Fixed
    # (stubborn) robots now lead first, under either rule, and the minority wins on every
    # seed, as in the lock-step reference (50/50).
    pl = place_network(load_network("100-3"))
    forced = dict.fromkeys((22, 34, 36, 50, 57, 61, 72, 87, 91, 92), 0)
    stubborn_ids = (8, 9, 20, 22, 24, 27, 34, 36, 44, 45, 50, 52, 57, 61, 67, 72, 77, 87, 91, 92)
    params = ConsensusParams(decisions=30, senior_leader=senior)
    for seed in (0, 1, 3, 5):  # 0, 3 and 5 stalled with plain min-id leaders
        initial = rules.initial_preferences(np.random.default_rng(seed), 100, 30, forced)
        stub = dict.fromkeys(stubborn_ids, (1, 5))
        summary, *_ = run_consensus_sim(
            pl, params, seed=seed, initial=initial, stubborn=stub, until=20.0
        )
        assert not summary["early_commit"]
        assert summary["agreement"] and summary["decision"] == 1, seed


def test_fixed_neighbour_counts_as_fresh():
    # a stubborn neighbour says its distribution is final: its entry never goes stale, so
    # it neither blocks sharpening (rule ii) nor counts as news twice (rule i)
    robot, ctx = _fake((1,))
    rep = GroupReport(0, 0, 1, 0, 0, -1, 1, 1)
    robot.on_message(ctx, 1, State(1, 0, (0.62, 0.38), {0: 0}, rep, NO_WAVE, True))
    assert robot.updates == 0  # no neighbour can still change: no eager round
    robot.on_tick(ctx)
    assert robot.updates == 1 and robot.sharpenings == 1
    robot.on_message(ctx, 1, State(2, 0, (0.62, 0.38), {0: 1}, rep, NO_WAVE, True))
    robot.on_tick(ctx)
    assert robot.updates == 1  # nothing new


def _fake(nbs: tuple[int, ...]) -> tuple[ConsensusRobot, FakeContext]:
    ctx = FakeContext(id=0, neighbours=tuple(Neighbour(j, 0.5, 0.0, 0.5) for j in nbs))
    robot = ConsensusRobot(ConsensusParams(decisions=2), initial=[0.6, 0.4])
    robot.on_start(ctx)
    return robot, ctx


def _state(seq: int, version: int, p: tuple[float, float], decision: int) -> State:
    rep = GroupReport(decision, 0, 1, 0, 0, -1, 1, 1)
    return State(seq, version, p, {0: 0}, rep, NO_WAVE)


def test_update_only_on_new_information_and_sharpen_only_on_fresh():
    robot, ctx = _fake((1,))
    robot.on_message(ctx, 1, _state(1, 0, (0.62, 0.38), 0))
    assert robot.updates == 1 and robot.sharpenings == 1  # eager: the full round arrived
    before = robot.p.copy()
    robot.on_tick(ctx)
    assert robot.updates == 1 and (robot.p == before).all()  # rule (i): nothing new
    robot.on_message(ctx, 1, _state(1, 0, (0.62, 0.38), 0))  # a duplicate copy
    assert robot.updates == 1
    robot.on_message(ctx, 1, _state(2, 1, (0.80, 0.20), 0))
    assert robot.updates == 2 and robot.sharpenings == 2
    ctx.now = 10.0  # the next entry arrives, but the old one is now too old to sharpen on
    robot.params = ConsensusParams(decisions=2, fresh=0.5)
    robot._nb_rx[1] = 0.0  # noqa: SLF001 - pretend the entry is stale
    robot._news = 1  # noqa: SLF001
    robot._update(ctx)  # noqa: SLF001
    assert robot.updates == 3 and robot.sharpenings == 2


def test_disagreeing_branch_weights_by_group_size():
    robot, ctx = _fake((1,))
    msg = State(1, 0, (0.1, 0.9), {0: 0}, GroupReport(1, 0, 1, 0, 0, -1, 9, 9), NO_WAVE)
    robot.on_message(ctx, 1, msg)
    assert robot.decision == 1  # pulled to the bigger group's decision
    assert not robot.settled


def test_partition_delays_but_never_breaks_agreement():
    from swarm_des.config import FaultConfig, Partition

    pl = place_network(load_network("30-1"))
    half = tuple(range(15))
    faults = FaultConfig(partitions=(Partition(robots=half, start=0.0, end=2.0),))
    cfg = pl.swarm_config(awake=True, faults=faults)
    summary, *_ = run_consensus_sim(pl, ConsensusParams(decisions=3), seed=4, config=cfg)
    _check(summary, 30)
    assert summary["commit_time"] >= 2.0  # nobody can know the others agree before it heals


class _HastyRobot(ConsensusRobot):
    """Broken on purpose: votes yes without checking or freezing its argmax."""

    def _vote(self, ctx, k, decision):
        return True

    def _maybe_start_wave(self, ctx):
        if ctx.id == 0 and not self.wave.active and self.committed < 0:
            self.wave.start(ctx, (self.wave.k[0] + 1, 0), self.decision)


def test_observer_catches_a_protocol_that_commits_early():
    pl = place_network(load_network("30-1"))
    summary, *_ = run_consensus_sim(
        pl, ConsensusParams(decisions=30), seed=0, robot_type=_HastyRobot, until=20.0
    )
    assert summary["early_commit"] or not summary["agreement"]


@pytest.mark.parametrize("when", ["never-spoke", "early", "mid-wave"])
def test_a_crashed_neighbour_is_dropped_and_the_others_commit(when):
    # robot 1 (a neighbour of the wave root, not a cut vertex of 30-1) crashes before the
    # commit: at 0 s, before it ever spoke (its neighbours wait for its first message
    # until the silence time-out), early (0.3 s), or 4 ms after the first wave of the
    # crash-free run starts, before its probe can reach robot 1 (latency >= 5 ms), so
    # that wave waits for its echo. Without crash detection nobody ever commits; with it
    # the wave that lost robot 1 fails and the retry, without robot 1, commits every live
    # robot to one decision.
    from swarm_des.config import Crash, FaultConfig

    pl = place_network(load_network("30-1"))
    params = ConsensusParams(decisions=3)
    crash_at = 0.0 if when == "never-spoke" else 0.3
    if when == "mid-wave":
        _, _, free, _ = run_consensus_sim(pl, params, seed=1, until=30.0)
        crash_at = next(e.time for e in free.trace if e.kind == "wave_start") + 0.004
    faults = FaultConfig(crashes=(Crash(robot=1, time=crash_at),))
    cfg = pl.swarm_config(awake=True, faults=faults)
    summary, _, result, _ = run_consensus_sim(pl, params, seed=1, config=cfg, until=30.0)
    assert summary["crashed"] == 1
    assert summary["agreement"] and not summary["early_commit"]
    assert summary["commit_time"] < crash_at + 3.0 + 3.0 + 2.0  # silence + fallback + slack
    dropped = {e.get("neighbour") for e in result.trace if e.kind == "presumed_crashed"}
    assert dropped == {1}
    if when == "mid-wave":
        waves = [e.get("ok") for e in result.trace if e.kind == "wave"]
        assert waves[0] is False and waves[-1] is True  # the wave that lost it failed
        blocked, *_ = run_consensus_sim(
            pl, ConsensusParams(decisions=3, silence=0.0), seed=1, config=cfg, until=10.0
        )
        assert not blocked["agreement"]  # the old behaviour: the wave waits for ever


def test_forced_robot_draws_its_option_as_argmax():
    # as in the reference: the raw uniform of the forced option is set to 1 before normalisation
    for option in (0, 1, 4):
        ctx = FakeContext(id=0, neighbours=(Neighbour(1, 0.5, 0.0, 0.5),))
        robot = ConsensusRobot(ConsensusParams(decisions=5), forced=option)
        robot.on_start(ctx)
        assert robot.decision == option
        assert robot.p.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="forced"):
        ConsensusRobot(ConsensusParams(decisions=5), initial=[0.2] * 5, forced=1)
    with pytest.raises(ValueError, match="option must be in"):
        ConsensusRobot(ConsensusParams(decisions=5), forced=5)


def _echoes(ctx: FakeContext) -> list[WaveEcho]:
    return [
        f.payload for _, f in ctx.sent if isinstance(f, Data) and isinstance(f.payload, WaveEcho)
    ]


def test_a_robot_not_yet_holding_the_wave_decision_defers_its_vote():
    # robot 1 (not the root) holds 0 when wave 1 asks for 1: it is not settled, so it
    # defers (no echo to its parent) and forwards the probe; when the news from both
    # neighbours turns it to 1, it votes yes, freezes, and echoes once its child has
    ctx = FakeContext(id=1, neighbours=(Neighbour(0, 0.5, 0.0, 0.5), Neighbour(2, -0.5, 0.0, 0.5)))
    robot = ConsensusRobot(ConsensusParams(decisions=2), initial=[0.6, 0.4])
    robot.on_start(ctx)
    robot.on_message(ctx, 0, Data(0, Probe((1, 0), 1)))
    assert robot.wave.awaiting_vote and not robot.frozen
    assert any(
        to == 2 and isinstance(f.payload, Probe) for to, f in ctx.sent if isinstance(f, Data)
    )
    robot.on_message(ctx, 2, Data(0, WaveEcho((1, 0), True, True, 1)))
    assert _echoes(ctx) == []  # the child answered, but our own vote is still out
    robot.on_message(ctx, 0, _state(1, 0, (0.1, 0.9), 1))
    robot.on_message(ctx, 2, _state(1, 0, (0.1, 0.9), 1))
    assert robot.decision == 1 and robot.frozen
    assert _echoes(ctx) == [WaveEcho((1, 0), True, True, 2)]


def test_a_deferred_vote_turns_no_after_patience_or_an_abort():
    ctx = FakeContext(id=1, neighbours=(Neighbour(0, 0.5, 0.0, 0.5),))
    robot = ConsensusRobot(ConsensusParams(decisions=2, patience=1.0), initial=[0.6, 0.4])
    robot.on_start(ctx)
    robot.on_message(ctx, 0, Data(0, Probe((1, 0), 1)))
    assert robot.wave.awaiting_vote
    ctx.now = 1.5
    robot.on_tick(ctx)
    assert _echoes(ctx) == [WaveEcho((1, 0), False, True, 1)] and not robot.frozen
    # a probe whose abort was heard first gets a no at once and freezes nobody
    robot.on_message(
        ctx, 0, State(2, 0, (0.6, 0.4), {1: 0}, GroupReport(0, 0, 0, 0, 0, -1, 1, 1), (2, 0))
    )
    robot.on_message(ctx, 0, Data(1, Probe((2, 0), 0)))
    assert _echoes(ctx)[-1] == WaveEcho((2, 0), False, True, 1) and not robot.frozen


@pytest.mark.parametrize(
    ("crash_at", "seed"),
    [(0.0, 0), (0.3, 2), (0.6, 1)],  # before speaking; mid-wave (all frozen for it); later
)
def test_the_next_leader_takes_over_when_the_first_root_crashes(crash_at, seed):
    # robot 0 leads waves while it lives. At 0.0 s it never speaks (its neighbours
    # presume it crashed after `silence`); with seed 2 it crashes at 0.3 s just after
    # starting a wave that froze every yes-voter; with seed 1 at 0.6 s, after the swarm
    # agreed (0.52 s) and before its wave decided (0.68 s without the crash).
    # In each case the next leader (robot 1) starts a newer wave and every live robot
    # commits one decision.
    from swarm_des.config import Crash, FaultConfig

    pl = place_network(load_network("30-1"))
    cfg = pl.swarm_config(awake=True, faults=FaultConfig(crashes=(Crash(robot=0, time=crash_at),)))
    summary, _, result, _ = run_consensus_sim(
        pl, ConsensusParams(decisions=3), seed=seed, config=cfg, until=30.0
    )
    assert summary["crashed"] == 1
    assert summary["agreement"] and not summary["early_commit"]
    waves = [e for e in result.trace if e.kind == "wave" and e.get("ok")]
    assert waves and waves[-1].robot != 0
    assert waves[-1].get("voters") == 29
    # the observer's first agreement counts the live robots only
    assert summary["first_agreement_time"] <= summary["commit_time"]


def test_a_robot_cut_off_alone_decides_as_a_part_of_one_once_quiet():
    # robot 14's only neighbours (0, 1) crash: it is cut off and leads its own group of
    # one. Its wave reaches no majority, so it commits only once its part has been quiet
    # (no neighbour presumed crashed or taken back) for part_quiet; the 26 others commit
    # by the majority rule. Two parts, one decision each; the observer checks each part.
    from swarm_des.config import Crash, FaultConfig

    pl = place_network(load_network("30-1"))
    crashes = tuple(Crash(robot=r, time=t) for r, t in ((0, 0.3), (1, 0.3), (2, 0.5)))
    cfg = pl.swarm_config(awake=True, faults=FaultConfig(crashes=crashes))
    params = ConsensusParams(decisions=3)
    summary, sim, result, _ = run_consensus_sim(pl, params, seed=1, config=cfg, until=15.0)
    assert not summary["early_commit"] and summary["stop_reason"] == "stop_when"
    alone = sim.protocols[14]
    assert alone.committed == alone.decision >= 0
    part = next(e for e in result.trace if e.kind == "part")
    assert part.robot == 14 and part.get("voters") == 1
    assert part.time - part.get("quiet_since") >= params.part_quiet
    rest = [r for r in sim.protocols if r.me not in (0, 1, 2, 14)]
    assert len({r.committed for r in rest}) == 1 and rest[0].committed >= 0
    by_robots = {tuple(p["robots"]): p for p in summary["parts"]}
    assert set(by_robots) == {(14,), tuple(r.me for r in rest)}
    assert by_robots[(14,)]["decision"] == alone.committed


@pytest.mark.slow
def test_failed_waves_back_off_more_and_more():
    """Waves close behind each other keep a frozen majority from winning a pocket over: on
    500-1 (d=2, seed 1) with a 0.1 s back-off and no doubling, 13 waves failed in a row
    and it took 450 periods. Doubling the wait ends it within a few waves. (The case is
    that of the update schedule it was found with: no leader beats, no updates on a
    neighbour's flip, no pushed reports, a 0.9 quorum; the default schedule agrees so
    early there that only one wave fails.)"""
    net = load_network("500-1")
    initial = rules.initial_preferences(legacy_rng(1), net.size, 2)
    params = ConsensusParams(
        decisions=2, wave_backoff=0.1, leader_beat=0, update_on_flip=False, group_push=0.0,
        wave_quorum=0.9,
    )  # fmt: skip
    summary, sim, *_ = run_consensus_sim(place_network(net), params, seed=1, initial=initial)
    starts = [e.time for e in sim.trace if e.kind == "wave_start"]
    failed = [e.time for e in sim.trace if e.kind == "wave" and not dict(e.data)["ok"]]
    assert summary["agreement"] and not summary["early_commit"]
    assert len(starts) <= 5 and summary["periods"] < 120, (len(starts), summary["periods"])
    assert len(failed) == len(starts) - 1 >= 2  # (the case needs two failures to show it)
    for i, (end, nxt) in enumerate(zip(failed, starts[1:], strict=True)):
        assert nxt - end >= 0.1 * 2**i - 1e-9  # the i-th failure in a row waits 0.1 * 2**i


@given(
    st.integers(1, 40),
    st.integers(2, 12),
    st.integers(0, 2**32 - 1),
    st.floats(0.0, 0.5),
)
@settings(max_examples=60, deadline=None)
def test_observer_entropy_sum_is_the_sum_of_row_entropies(n, d, seed, zeros):
    """The observer's one-array entropy sum equals the per-row entropies added up (zero
    entries included, which contribute nothing)."""
    rng = np.random.default_rng(seed)
    rows = rng.random((n, d))
    rows[rng.random((n, d)) < zeros] = 0.0
    rows[:, 0] += 1e-3  # no all-zero row
    rows /= rows.sum(axis=1, keepdims=True)
    expected = sum(rules.entropy(r) for r in rows)
    assert _entropy_sum(list(rows)) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_stall_watch_needs_a_record_within_the_window():
    from protocols.consensus.run import ConsensusStall

    watch = ConsensusStall(2.0, ConsensusParams(silence=3.0, wave_fallback=3.0))
    assert not watch.check(0.0, 0.5, 0, 0, False)
    assert not watch.check(1.9, 0.5, 0, 0, False)  # no record, but within 2 s
    assert not watch.check(1.95, 0.6, 0, 0, False)  # a record
    assert not watch.check(3.9, 0.55, 0, 0, False)
    assert watch.check(3.96, 0.6, 0, 0, False) and watch.stalled  # 0.6 is no new record
    crash = ConsensusStall(2.0, ConsensusParams(silence=3.0, wave_fallback=3.0, part_quiet=3.0))
    assert not crash.check(1.0, 0.5, 0, 1, False)  # a crash: 9 s for the robots' time-outs
    assert not crash.check(11.9, 0.5, 0, 1, False) and crash.check(12.1, 0.5, 0, 1, False)
    from swarm_des.config import Partition

    cut = ConsensusStall(
        2.0, ConsensusParams(part_quiet=1.0), (Partition(robots=(0,), start=1.0, end=9.0),)
    )
    assert not cut.check(0.0, 0.5, 0, 0, False)
    assert not cut.check(1.0, 0.5, 0, 0, False)  # a partition: 3 + 1 + 3 s of time-outs
    assert not cut.check(9.9, 0.5, 0, 0, False) and cut.check(10.1, 0.5, 0, 0, False)
    agreed = ConsensusStall(2.0, ConsensusParams(wave_fallback=3.0))
    assert not agreed.check(0.0, 1.0, 0, 0, True)
    assert not agreed.check(7.9, 1.0, 0, 0, True)  # failed waves may back off 2 x 3 s
    assert agreed.check(8.1, 1.0, 0, 0, True)
    assert not ConsensusStall(0, ConsensusParams()).check(1e6, 0.1, 0, 0, False)


def test_a_cut_vertex_that_never_speaks_leaves_two_parts_that_each_decide():
    # robot 20 is a cut vertex of 30-1: crashed at t = 0, before it ever spoke, it cuts 4
    # robots (22, 23, 24, 26) off. The 25 decide by the majority rule; the 4 once their
    # part has been quiet for part_quiet. (Before parts, the 4 never committed and the
    # run ended as stalled.) With part_quiet beyond the run, the 4 wait for ever.
    from swarm_des.config import Crash, FaultConfig

    pl = place_network(load_network("30-1"))
    cfg = pl.swarm_config(awake=True, faults=FaultConfig(crashes=(Crash(robot=20, time=0.0),)))
    params = ConsensusParams(decisions=30)
    summary, sim, result, _ = run_consensus_sim(pl, params, seed=1, config=cfg)
    assert summary["stop_reason"] == "stop_when" and not summary["early_commit"]
    cut = [22, 23, 24, 26]
    rest = sorted(set(range(30)) - {20, *cut})
    assert sorted(p["robots"] for p in summary["parts"]) == sorted([cut, rest])
    limit = params.silence + params.part_quiet + params.wave_fallback + 2.0
    assert all(p["commit_time"] < limit and not p["adopted"] for p in summary["parts"])
    assert {e.get("neighbour") for e in result.trace if e.kind == "presumed_crashed"} == {20}
    never = ConsensusParams(decisions=30, part_quiet=1e9)
    waiting, *_ = run_consensus_sim(pl, never, seed=1, config=cfg, until=15.0)
    assert waiting["stop_reason"] == "until" and not waiting["early_commit"]
    assert waiting["parts"][-1] == {
        "robots": cut,
        "adopted": [],
        "decision": None,
        "decided_at": None,
        "commit_time": None,
    }


class _LoseFirstCopy:
    """Schedule source: loses the first ``kind`` copy ``sender -> receiver`` sent at or
    after ``after`` seconds (a perturbation that still means the same thing when other
    changes renumber the run's copies)."""

    def __init__(self, kind: str, sender: int, receiver: int, after: float) -> None:
        self.key, self.after, self.applied = (kind, sender, receiver), after, []

    def fate(self, info):
        from swarm_des.schedule import Perturbation

        if self.applied or info.sent_at < self.after:
            return None
        if (info.kind, info.sender, info.receiver) != self.key:
            return None
        self.applied.append(Perturbation(info.copy, "lose").applied_to(info))
        return self.applied[-1]


def test_hypothesis_example_an_18_robot_path_under_loss_commits():
    # found by Hypothesis in the every-robot-commits property (session 3): one lost state
    # copy (2 -> 3 at 0.092 s, copy 79) on an 18-robot path under 20 % loss led the swarm
    # into a 9/9 split that the additive tie-break never moved: nobody committed by 200 s
    # (nor by 600 s). A boundary stuck for tie_patience now sides with the strongest group.
    from swarm_des.testing.strategies import make_placement

    pl = make_placement("line", 18, 0)
    source = _LoseFirstCopy("State", 2, 3, after=0.09)
    out = consensus_outcome(
        pl,
        seed=65536,
        params=ConsensusParams(decisions=9),
        radio=RadioConfig(latency="exp:0.0302", loss=0.2),
        schedule=source,
        until=CAP,
    )
    assert len(source.applied) == 1
    assert out.message is None, out.message


def _path_gradient(n: int) -> np.ndarray:
    """Two options falling and rising linearly along a path: the state an equal split of a
    path settles in (robots 0..n/2-1 prefer option 1, the rest option 0)."""
    x = np.linspace(0.1, 0.9, n)
    return np.stack([x, 1 - x], axis=1)


def test_a_stuck_equal_split_on_a_path_is_broken():
    # the cause of the example above, planted: on an 18-robot path the gradient 0.1..0.9
    # stays split 9/9 with the additive bonus only (seed 1, on the update schedule the
    # example was found with: still split at 15 s); when a boundary stuck for
    # tie_patience sides with the strongest group it commits in seconds. (The default
    # schedule, with leader beats, updates on a neighbour's flip and pushed reports,
    # moves this boundary even without the rule; the rule is for the splits it does not.)
    from swarm_des.testing.strategies import make_placement

    pl = make_placement("line", 18, 0)
    cfg = pl.swarm_config(awake=True, radio=RadioConfig(latency="exp:0.03"))
    kw = {"seed": 1, "initial": _path_gradient(18), "config": cfg}
    summary, *_ = run_consensus_sim(pl, ConsensusParams(decisions=2), **kw)
    _check(summary, 18)
    assert summary["commit_time"] < 10.0
    old = {"leader_beat": 0, "update_on_flip": False, "group_push": 0.0}
    broken, *_ = run_consensus_sim(pl, ConsensusParams(decisions=2, **old), **kw)
    _check(broken, 18)
    assert broken["commit_time"] < 10.0
    stuck, sim, *_ = run_consensus_sim(
        pl, ConsensusParams(decisions=2, tie_patience=1e9, **old), until=15.0, stall=0, **kw
    )
    assert not stuck["agreement"]
    assert [r.decision for r in sim.protocols] == [1] * 9 + [0] * 9


def test_stalemate_weights_keep_only_the_strongest_groups_rows():
    # own row first: a 6-clique's boundary robot beside one row of an 11-robot group
    assert rules.stalemate_weights([6.25, 11.0, 6.25, 6.25], [0, 1, 0, 0], [False] * 4) == [
        0.0, 11.0, 0.0, 0.0,
    ]  # fmt: skip
    # equal sizes: the tie-break bonus in the weights orders them (the lower decision wins)
    assert rules.stalemate_weights([9.25, 9.5], [1, 0], [False, False]) == [0.0, 9.5]
    # exactly equal weights: the lower decision wins, whichever row comes first
    assert rules.stalemate_weights([4.0, 4.0], [2, 1], [False, False]) == [0.0, 4.0]
    # a final row (stubborn, or a group a stubborn robot leads) beats any size
    assert rules.stalemate_weights([30.0, 3.0, 30.0], [0, 1, 0], [False, True, False]) == [
        0.0, 3.0, 0.0,
    ]  # fmt: skip
    # one decision among the rows: nothing changes
    assert rules.stalemate_weights([4.0, 2.0], [2, 2], [False, False]) == [4.0, 2.0]


#: A 6-robot clique (robots 11-16) at the end of a path from an 11-robot cluster (robot 10
#: ends the path): the part that a crash of robot 6 cut from a 22-robot geometric network
#: Hypothesis drew in the connected-part property (CI, session 6).
_CLIQUE_BEHIND_A_PATH = np.array(
    [
        [1.95, 2.45133284], [1.69, 2.00099963], [1.17, 2.00099963], [1.69, 2.90166605],
        [1.43, 2.45133284], [1.43, 3.35199926], [0.91, 3.35199926], [0.91, 1.55066642],
        [0.65, 3.80233247], [0.65, 1.10033321], [0.91, 4.25266568], [1.17, 4.70299889],
        [1.43, 5.1533321], [0.91, 5.1533321], [1.17, 5.60366531], [1.69, 4.70299889],
        [1.95, 4.25266568],
    ]
)  # fmt: skip


def _clique_behind_a_path():
    import networkx as nx

    from swarm_des.networks import place_graph

    g = nx.Graph()
    pos = _CLIQUE_BEHIND_A_PATH
    g.add_nodes_from((i, {"pos": tuple(p)}) for i, p in enumerate(pos))
    g.add_edges_from(
        (i, j)
        for i in range(len(pos))
        for j in range(i + 1, len(pos))
        if np.hypot(*(pos[i] - pos[j])) <= 0.65
    )
    return place_graph(g)


def test_a_clique_behind_a_path_does_not_hold_its_boundary():
    # the reference's weights keep this boundary for ever (lock-step, exact sizes: 13 of 40
    # seeds stall at d = 2): the clique prefers 0, the rest 1, and the clique's boundary
    # robot 11 weighs three clique rows (6 each) against robot 10's one row (11). Stuck for
    # tie_patience, it sides with the larger group and the swarm commits to 1
    pl = _clique_behind_a_path()
    assert pl.graph.number_of_edges() == 22 and sorted(pl.graph[11]) == [10, 12, 13, 15]
    initial = np.array([[0.2, 0.8]] * 11 + [[0.8, 0.2]] * 6)
    cfg = pl.swarm_config(awake=True)
    kw = {"seed": 3, "initial": initial, "config": cfg}
    summary, *_ = run_consensus_sim(pl, ConsensusParams(decisions=2), **kw)
    _check(summary, 17)
    assert summary["decision"] == 1
    stuck, sim, *_ = run_consensus_sim(
        pl, ConsensusParams(decisions=2, tie_patience=1e9), until=15.0, stall=0, **kw
    )
    assert not stuck["agreement"]
    assert {sim.protocols[i].decision for i in range(11, 17)} == {0}


def _split_by_x(pl, count: int) -> tuple[int, ...]:
    """The ``count`` robots furthest left (a connected side of 30-1 for 10 and 15)."""
    xs = np.asarray(pl.positions)[:, 0]
    return tuple(sorted(int(i) for i in np.argsort(xs, kind="stable")[:count]))


@pytest.mark.parametrize("loss", [0.0, 0.2])
def test_a_partition_longer_than_the_silence_leaves_one_decision_per_part(loss):
    # 10 robots of 30-1 are cut off from 0.5 s on, for good: each side presumes the other
    # crashed after the silence time-out, the 20 (a majority) decide by the majority
    # rule, the 10 once their part has been quiet for part_quiet; never a hang, and the
    # summary names each part, its decision and its commit time
    from swarm_des.config import FaultConfig, Partition

    pl = place_network(load_network("30-1"))
    side = _split_by_x(pl, 10)
    rest = sorted(set(range(30)) - set(side))
    cut = Partition(robots=side, start=0.5, end=1e6)
    cfg = pl.swarm_config(
        awake=True, faults=FaultConfig(partitions=(cut,)), radio=RadioConfig(loss=loss)
    )
    params = ConsensusParams(decisions=3)
    summary, sim, result, _ = run_consensus_sim(pl, params, seed=1, config=cfg)
    assert summary["stop_reason"] == "stop_when" and not summary["early_commit"]
    parts = {tuple(p["robots"]): p for p in summary["parts"]}
    assert set(parts) == {side, tuple(rest)}
    for robots, p in parts.items():
        assert not p["adopted"] and {sim.protocols[i].committed for i in robots} == {p["decision"]}
        assert p["decided_at"] <= p["commit_time"] < 0.5 + 3 * params.silence + 3.0
    part_waves = [e for e in result.trace if e.kind == "part"]
    assert [e.get("voters") for e in part_waves] == [10]  # only the minority needed quiet


def test_a_partition_that_heals_before_any_part_decides_ends_in_one_decision():
    # cut in halves at 0.5 s (neither side a majority), presumed crashed after the silence
    # time-out (about 3.5 s), healed at 4.5 s: before part_quiet ran out, so no part
    # decided alone; the robots take each other back and the whole swarm decides once.
    # (A 20-robot side is a majority and may decide during the cut: the other 10 then
    # adopt its decision after the heal.)
    from swarm_des.config import FaultConfig, Partition

    pl = place_network(load_network("30-1"))
    cut = Partition(robots=_split_by_x(pl, 15), start=0.5, end=4.5)
    cfg = pl.swarm_config(awake=True, faults=FaultConfig(partitions=(cut,)))
    summary, _, result, _ = run_consensus_sim(pl, ConsensusParams(decisions=3), seed=1, config=cfg)
    _check(summary, 30)
    assert summary["commit_time"] > 4.5
    assert [p["robots"] for p in summary["parts"]] == [list(range(30))]
    kinds = {e.kind for e in result.trace}
    assert {"presumed_crashed", "readmitted"} <= kinds and "part" not in kinds


def test_a_commit_of_a_wave_the_robot_was_not_in_is_adopted_and_recorded():
    # robot 0 voted yes in wave (1, 0) only: a commit of it is its own; a commit of wave
    # (0, 5), decided by a part it was cut from, is adopted and says so
    from protocols.consensus.messages import Commit

    nbs = (Neighbour(1, 0.5, 0.0, 0.5),)
    own, other = FakeContext(id=0, neighbours=nbs), FakeContext(id=0, neighbours=nbs)
    robots = []
    for ctx, k in ((own, (1, 0)), (other, (0, 5))):
        robot = ConsensusRobot(ConsensusParams(decisions=2), initial=[0.4, 0.6])
        robot.on_start(ctx)
        robot.on_message(ctx, 1, Data(0, Probe((1, 0), 1)))  # votes yes, freezes
        robot.on_message(ctx, 1, Commit(k, 1))
        robots.append(robot)
    assert [r.adopted for r in robots] == [False, True]
    assert [r.committed for r in robots] == [1, 1]
    commits = [dict(data) for ctx in (own, other) for kind, data in ctx.records if kind == "commit"]
    assert [c.get("adopted", False) for c in commits] == [False, True]


@st.composite
def _cuts(draw, pl):
    """A fault that splits ``pl`` for good: a partition of a ball of robots around one
    (from a time in [0, 2] s on), or a crash of any robot, cut vertices included."""
    import networkx as nx

    from swarm_des.config import Crash, FaultConfig, Partition

    n = len(pl.positions)
    start = draw(st.floats(0.0, 2.0))
    if draw(st.booleans()):
        robot = draw(st.integers(0, n - 1))
        return FaultConfig(crashes=(Crash(robot=robot, time=start),))
    centre = draw(st.integers(0, n - 1))
    size = draw(st.integers(1, n - 1))
    side = tuple(sorted(list(nx.bfs_tree(pl.graph, centre))[:size]))
    return FaultConfig(partitions=(Partition(robots=side, start=start, end=1e6),))


def _final_parts(pl, faults) -> list[set[int]]:
    """The live robots' connected parts once every fault has struck (test side)."""
    import networkx as nx

    crashed = {c.robot for c in faults.crashes}
    g = nx.Graph(pl.graph.subgraph(i for i in pl.graph if i not in crashed))
    for p in faults.partitions:
        g.remove_edges_from([(a, b) for a, b in list(g.edges) if p.cuts(a, b, p.start)])
    return [set(c) for c in nx.connected_components(g)]


@pytest.mark.slow
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.data(),
    seed=st.integers(0, 2**16),
    d=st.integers(2, 8),
    loss=st.sampled_from((0.0, 0.2)),
)
def test_property_every_connected_part_commits_one_decision(data, seed, d, loss):
    # a partition for good or a crash of any robot (a cut vertex too, even before it ever
    # spoke): every live robot commits, never a hang; one decision per connected part,
    # made by one wave of that part, with no robot of the part holding another argmax at
    # any commit (the observer) and nobody adopting another part's decision
    pl = data.draw(placements(("trigrid", "geometric"), min_size=4, max_size=40), label="network")
    faults = data.draw(_cuts(pl), label="faults")
    cfg = pl.swarm_config(awake=True, faults=faults, radio=RadioConfig(loss=loss))
    summary, sim, result, _ = run_consensus_sim(
        pl, ConsensusParams(decisions=d), seed=seed, config=cfg, until=CAP
    )
    assert summary["stop_reason"] == "stop_when", summary["parts"]
    assert not summary["early_commit"], summary["parts"]
    assert all(not p["adopted"] and p["decision"] is not None for p in summary["parts"])
    waves = [set(p["robots"]) for p in summary["parts"]]
    struck = min(
        f.start if hasattr(f, "start") else f.time for f in (*faults.crashes, *faults.partitions)
    )
    first_wave = min(e.time for e in result.trace if e.kind == "wave_start")
    for part in _final_parts(pl, faults):
        assert len({sim.protocols[i].committed for i in part}) == 1
        if struck < first_wave:  # split before any wave: each part decided on its own
            assert part in waves, (sorted(part), summary["parts"])
        else:  # (a wave under way may still have counted both sides)
            assert any(part <= w for w in waves), (sorted(part), summary["parts"])


def test_a_part_that_cannot_decide_adopts_the_other_parts_decision_when_the_cut_heals():
    # the 10 robots cut off from 0.1 s to 10 s hold two stubborn robots of different
    # options, so they never agree on their own; the 20 decide as a majority. When the
    # cut heals, the committed robots hear the others again, announce their commit anew
    # (their ticks had gone quiet) and the 10 adopt it: one decision, recorded as adopted
    from swarm_des.config import FaultConfig, Partition

    pl = place_network(load_network("30-1"))
    side = _split_by_x(pl, 10)
    cut = Partition(robots=side, start=0.1, end=10.0)
    cfg = pl.swarm_config(awake=True, faults=FaultConfig(partitions=(cut,)))
    stubborn = {side[0]: (0, 1), side[-1]: (1, 1)}
    summary, sim, result, _ = run_consensus_sim(
        pl, ConsensusParams(decisions=3), seed=1, config=cfg, stubborn=stubborn
    )
    assert summary["stop_reason"] == "stop_when" and not summary["early_commit"]
    (part,) = summary["parts"]
    assert part["adopted"] == list(side) and part["robots"] == sorted(set(range(30)) - set(side))
    assert part["decided_at"] < 10.0 < part["commit_time"]
    assert all(r.committed == part["decision"] for r in sim.protocols)
    assert "part" not in {e.kind for e in result.trace}


@pytest.mark.slow
def test_a_pocket_cut_off_from_its_leader_drops_the_ghost_claim():
    # generate_network(400, 2), d = 2, seed 0, every report change sent at once
    # (eager_groups) on the earlier schedule: without leader beats a pocket of 16 robots
    # keeps following a leader that the robots between them left; it counts its size up to
    # N (400 against the 384 around it), outweighs every neighbour, the stalemate rule
    # sides with it (the larger estimate) and the run stalls. With beats the claim dies in
    # a few ticks and the pocket is won over. (The default schedule's faster flips and
    # pushes win this pocket over before it matters; the beats are for the pockets they
    # do not reach in time.)
    net = generate_network(400, 2)
    pl = place_network(net)
    initial = rules.initial_preferences(legacy_rng(0), net.size, 2)
    old = {
        "eager_groups": True, "group_push": 0.0, "update_on_flip": False,
        "wave_quorum": 0.9, "wave_backoff": 0.3,
    }  # fmt: skip
    ghost, *_ = run_consensus_sim(
        pl, ConsensusParams(decisions=2, leader_beat=0, **old), seed=0, initial=initial
    )
    assert ghost["stop_reason"] == "stalled" and not ghost["agreement"]
    summary, *_ = run_consensus_sim(
        pl, ConsensusParams(decisions=2, **old), seed=0, initial=initial
    )
    _check(summary, net.size)
