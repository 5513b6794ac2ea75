"""Full aggregation simulations: formations, faults, determinism, the CLI, acceptance."""

from __future__ import annotations

import json

import networkx as nx
import pytest

from protocols.aggregation.observe import group_graph
from protocols.aggregation.protocol import AggregationParams
from protocols.aggregation.run import arena_side, choose_seeds, run_aggregation
from swarm_des.config import Crash, FaultConfig, Partition, RadioConfig, SwarmConfig

N = 30
CAP = 600.0
LOSSY = RadioConfig(latency="exp:0.02", loss=0.1)


def config(n: int = N, **kw) -> SwarmConfig:
    side = arena_side(n)
    return SwarmConfig(robots=n, arena=(side, side), **kw)


def check_run(run, formation: str) -> None:
    s = run.summary
    assert s["aggregated"], s
    assert s["aggregated_at_end"] and s["shape_ok"]
    assert s["inside_arena"]
    assert s["belief_conflicts"] == 0
    assert s["detected_time"] is not None and s["detected_time"] >= s["aggregation_time"] - 5
    g = group_graph(run.sim)
    assert nx.is_connected(g) and g.number_of_nodes() == N
    if formation == "line":
        assert sorted(d for _, d in g.degree()).count(1) == 2
        assert 0.4 < s["spacing"]["min"] and s["spacing"]["max"] < 0.65
    if formation == "loop":
        assert nx.cycle_basis(g) and all(d == 2 for _, d in g.degree())
        assert 0.45 < s["spacing"]["min"] and s["spacing"]["max"] < 0.6


def test_seed_robot_count():
    assert len(choose_seeds(30, 0.1, 0)) == 3
    assert len(choose_seeds(100, 0.1, 0)) == 10
    assert len(choose_seeds(5, 0.1, 0)) == 1  # at least one
    assert choose_seeds(7, 0.0, 0) == frozenset(range(7))  # no seed mechanism
    assert choose_seeds(30, 0.1, 1) != choose_seeds(30, 0.1, 2)
    with pytest.raises(ValueError, match="seed_fraction"):
        choose_seeds(30, 1.5, 0)


def test_arena_side_of_the_reference():
    assert arena_side(30) == pytest.approx(8.0)
    assert arena_side(100) == pytest.approx(20.20, abs=0.01)


@pytest.mark.parametrize("formation", ["network", "line", "loop"])
def test_one_run_of_each_formation_aggregates(formation):
    run = run_aggregation(config(), AggregationParams(formation=formation), seed=1, until=CAP)
    check_run(run, formation)


def test_network_aggregates_with_loss_and_exponential_latency():
    run = run_aggregation(config(radio=LOSSY), AggregationParams(), seed=2, until=CAP)
    check_run(run, "network")
    assert run.result.metrics["messages"]["lost_by_reason"]["loss"] > 0


@pytest.mark.parametrize(("formation", "seed"), [("network", 4), ("loop", 3)])
def test_crashes_are_survived_and_the_rest_aggregates(formation, seed):
    # Three robots crash early; crashed members are tombstoned by silence, a loop that
    # held one breaks and disbands cleanly, and the 27 others end in one group.  Robots
    # end the stage without the crashed ones only if a member sensed them mute.
    crashes = tuple(Crash(robot=i, time=20.0 + i) for i in range(3))
    cfg = config(faults=FaultConfig(crashes=crashes))
    run = run_aggregation(cfg, AggregationParams(formation=formation), seed=seed, until=400.0)
    s = run.summary
    assert s["aggregated"] and s["shape_ok"] and s["belief_conflicts"] == 0
    alive = [p for r, p in zip(run.sim.robots, run.sim.protocols, strict=True) if not r.crashed]
    assert len(alive) == N - 3
    assert all(p.size_estimate == N - 3 for p in alive)
    if formation == "network":  # members sensed the crashed robots: presumed crashed
        assert s["detected_time"] is not None and s["detected_time"] >= s["aggregation_time"]


def test_a_radio_partition_heals_into_one_group():
    cut = Partition(robots=tuple(range(10)), start=10.0, end=60.0)
    cfg = config(faults=FaultConfig(partitions=(cut,)))
    run = run_aggregation(cfg, AggregationParams(), seed=2, until=CAP)
    check_run(run, "network")
    assert run.result.metrics["messages"]["lost_by_reason"]["partition"] > 0


def test_same_seed_same_trace_and_different_seed_different_trace():
    def digest(seed: int) -> str:
        run = run_aggregation(
            config(snapshot_interval=1.0), AggregationParams(), seed=seed, until=25.0
        )
        return run.result.digest()

    assert digest(4) == digest(4)
    assert digest(4) != digest(5)


def test_cli_json_keys(capsys, tmp_path):
    from swarm_des.cli import main

    code = main(
        [
            "run",
            "aggregate",
            "--robots",
            "12",
            "--formation",
            "network",
            "--seed",
            "1",
            "--until",
            "40",
            "--snapshot-interval",
            "2",
            "--json",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    for key in (
        "robots",
        "formation",
        "seed",
        "aggregated",
        "aggregation_time",
        "detected_time",
        "groups_formed",
        "disbands",
        "messages_sent",
        "final_network",
        "wall_s",
    ):
        assert key in summary
    assert {"mean_degree", "cycle_rank", "diameter"} <= set(summary["final_network"])
    assert (tmp_path / "graph.parquet").stat().st_size > 0
    assert (tmp_path / "final_network.png").stat().st_size > 0


def test_cli_rejects_a_bad_seed_fraction(capsys):
    from swarm_des.cli import main

    code = main(["run", "aggregate", "--robots", "10", "--seed-fraction", "2"])
    assert code == 2
    assert "--seed-fraction: must be in [0, 1]" in capsys.readouterr().err


# The acceptance sweep of issue 4 is 20 seeds x 3 formations x 2 radios: all of it in
# bench/aggregation_acceptance.py (which also prints the time quartiles); here the network's
# 20 seeds and the first 10 of the line and the loop, to keep CI within two minutes.
SWEEP = [(f, r) for f in ("network", "line", "loop") for r in ("nominal", "lossy")]
SEEDS = {"network": 20, "line": 10, "loop": 10}


@pytest.mark.slow
@pytest.mark.parametrize(("formation", "radio"), SWEEP)
def test_acceptance_sweep(formation, radio):
    cfg = config(radio=LOSSY) if radio == "lossy" else config()
    for seed in range(SEEDS[formation]):
        run = run_aggregation(
            cfg, AggregationParams(formation=formation), seed=seed, until=CAP, keep_trace=False
        )
        check_run(run, formation)
