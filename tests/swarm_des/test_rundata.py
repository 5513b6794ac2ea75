"""Run data tables and load_run: what a run folder holds equals what the live run had."""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
import pytest

import swarm_des
from analysis.topology import topology_stats
from protocols.base import Protocol
from swarm_des.config import Crash, FaultConfig, RadioConfig, SwarmConfig
from swarm_des.rundata import graph_table, message_table, range_edges, write_run_data
from swarm_des.simulation import Simulation, logging_messages
from swarm_des.trace import Observer


@dataclass(frozen=True, slots=True)
class Ping:
    hops: int


@dataclass(frozen=True, slots=True)
class Hello:
    pass


class Wanderer(Protocol):
    """Moves about, links to whoever it hears, drops old links: a graph that keeps changing."""

    def on_start(self, ctx):
        self.links: list[int] = []
        ctx.set_state("active")
        ctx.broadcast(Ping(0))

    def on_message(self, ctx, sender, msg):
        if isinstance(msg, Ping) and sender not in self.links:
            ctx.link(sender)
            self.links.append(sender)
            if len(self.links) > 2:
                ctx.unlink(self.links.pop(0))
            ctx.set_state(f"linked{len(self.links)}")
            ctx.send(sender, Hello())  # unicasts too, some of them out of range by now

    def on_tick(self, ctx):
        angle = ctx.rng.uniform(0, 2 * np.pi)
        ctx.set_velocity(0.3 * np.cos(angle), 0.3 * np.sin(angle))
        ctx.broadcast(Ping(0))


class GraphRecorder(Observer):
    """Keeps the live simulation's range and link graphs at every snapshot."""

    def __init__(self) -> None:
        self.range: dict[float, nx.Graph] = {}
        self.link: dict[float, nx.Graph] = {}

    def on_snapshot(self, sim, snapshot):
        self.range[snapshot.time] = sim.graph.range_graph(snapshot.time)
        self.link[snapshot.time] = sim.graph.link_graph(snapshot.time)


def _edges(g: nx.Graph) -> set[tuple[int, int]]:
    return {(min(u, v), max(u, v)) for u, v in g.edges}


def _run(tmp_path, **radio):
    cfg = SwarmConfig(
        robots=25,
        arena=(4.0, 4.0),
        dormant=(0.0, 1.0),
        snapshot_interval=0.5,
        radio=RadioConfig(latency="exp:0.05", **radio),
        faults=FaultConfig(crashes=(Crash(robot=3, time=2.0),)),
    )
    rec = GraphRecorder()
    with logging_messages():
        sim = Simulation(cfg, lambda i: Wanderer(), seed=5, observers=(rec,))
    result = sim.run(until=6.0)
    write_run_data(tmp_path, result, messages=True)
    return sim, result, rec


def test_graph_at_three_times_equals_the_live_graphs(tmp_path):
    _, result, rec = _run(tmp_path)
    run = swarm_des.load_run(tmp_path)
    times = sorted(rec.range)
    assert len(times) >= 10
    changed = graph_table(result)
    assert (changed["layer"] == "link").any() and (changed["change"] < 0).any()
    for t in (times[2], times[len(times) // 2], times[-1]):
        for layer, live in (("range", rec.range[t]), ("link", rec.link[t])):
            g = run.graph_at(t, layer)
            assert _edges(g) == _edges(live), (t, layer)
            assert topology_stats(g).to_dict() == pytest.approx(
                topology_stats(live).to_dict(), nan_ok=True
            )
        snap = run.snapshot_at(t)
        live_pos = np.array([rec.range[t].nodes[i]["pos"] for i in range(25)])
        assert np.array_equal(snap[["x", "y"]].to_numpy(), live_pos)


def test_graph_between_snapshots_is_the_last_snapshots_range_and_the_exact_links(tmp_path):
    _, result, rec = _run(tmp_path)
    run = swarm_des.load_run(tmp_path)
    times = sorted(rec.range)
    mid = (times[4] + times[5]) / 2
    assert _edges(run.graph_at(mid, "range")) == _edges(rec.range[times[4]])
    # links are logged as they change, so between snapshots they follow the log, not the
    # snapshot: replay it by hand
    expected: set[tuple[int, int]] = set()
    for t, u, v, c in result.links:
        if t <= mid:
            (expected.add if c > 0 else expected.discard)((u, v))
    assert _edges(run.graph_at(mid, "link")) == expected


def test_final_graphml_has_positions_and_both_layers(tmp_path):
    _, result, rec = _run(tmp_path)
    g = nx.read_graphml(tmp_path / "final_graph.graphml", node_type=int)
    last = result.snapshots[-1]
    assert [(g.nodes[i]["x"], g.nodes[i]["y"]) for i in range(25)] == list(last.positions)
    ranged = {(u, v) for u, v, d in g.edges(data=True) if d["range"]}
    assert {(min(e), max(e)) for e in ranged} == _edges(rec.range[last.time])


def test_snapshots_long_form(tmp_path):
    _, result, _ = _run(tmp_path)
    snaps = swarm_des.load_run(tmp_path).snapshots
    assert list(snaps.columns) == ["t", "robot", "x", "y", "state", "stage"]
    assert len(snaps) == 25 * len(result.snapshots)
    k = 7
    row = snaps[(snaps["t"] == result.snapshots[k].time) & (snaps["robot"] == 11)].iloc[0]
    assert (row.x, row.y) == result.snapshots[k].positions[11]
    assert row.state == result.snapshots[k].states[11]


def test_lossy_message_log_adds_up_to_the_counters(tmp_path):
    sim, result, _ = _run(tmp_path, loss=0.2, duplication=0.1)
    msgs = swarm_des.load_run(tmp_path).messages
    c = sim.radio.counters
    assert c.lost > 0 and c.duplicated > 0 and c.lost_by_reason["crashed"] > 0
    outcome = msgs["outcome"].value_counts().to_dict()
    assert outcome["delivered"] == c.delivered
    assert len(msgs) - outcome["delivered"] == c.lost
    assert outcome["lost"] == c.lost_by_reason["loss"]
    assert outcome.get("crashed", 0) == c.lost_by_reason["crashed"]
    assert outcome.get("out_of_range", 0) == c.lost_by_reason["range"]
    # every copy sent, and every duplicate, ends as one row, unless still in flight
    assert len(msgs) + c.in_flight == c.copies + c.duplicated
    assert int(msgs["duplicate"].sum()) <= c.duplicated
    assert msgs["msg_id"].nunique() <= c.sent
    for kind, counts in c.by_kind.items():
        rows = msgs[msgs["kind"] == kind]
        assert (rows["outcome"] == "delivered").sum() == counts["delivered"]
        assert (rows["outcome"] != "delivered").sum() == counts["lost"]
    delivered = msgs[msgs["outcome"] == "delivered"]
    assert (delivered["delivered_at"] >= delivered["sent_at"]).all()
    assert msgs[msgs["outcome"] != "delivered"]["delivered_at"].isna().all()


def test_message_log_is_off_unless_asked(tmp_path):
    cfg = SwarmConfig(robots=3, snapshot_interval=1.0)
    assert Simulation(cfg, lambda i: Wanderer()).radio.log is None
    with logging_messages():
        assert Simulation(cfg, lambda i: Wanderer()).radio.log == []
        assert Simulation(cfg, lambda i: Wanderer(), message_log=False).radio.log is None
    assert Simulation(cfg, lambda i: Wanderer()).radio.log is None


def test_extra_records_leave_the_digest_alone(tmp_path):
    cfg = SwarmConfig(robots=12, arena=(3.0, 3.0), dormant=(0.0, 0.5), snapshot_interval=0.5)
    plain = Simulation(cfg, lambda i: Wanderer(), seed=9).run(until=3.0)
    logged = Simulation(cfg, lambda i: Wanderer(), seed=9, message_log=True).run(until=3.0)
    assert plain.links and logged.messages
    assert plain.digest() == logged.digest()


def test_range_edges_match_the_radio_rule():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0 + 1e-12]])
    assert range_edges(pos, 1.0) == {(0, 1), (1, 2)}


def test_empty_message_table_has_the_columns():
    assert list(message_table([]).columns) == [
        "msg_id",
        "kind",
        "sender",
        "receiver",
        "sent_at",
        "resolved_at",
        "delivered_at",
        "outcome",
        "duplicate",
    ]


def test_load_run_of_a_missing_folder_is_one_clear_error(tmp_path):
    from swarm_des.errors import DataFileError

    with pytest.raises(DataFileError, match="no such run folder"):
        swarm_des.load_run(tmp_path / "nope")
    with pytest.raises(DataFileError, match="graph.parquet:0: missing"):
        swarm_des.load_run(tmp_path)


@pytest.mark.slow
def test_the_demo_folder_gives_the_live_graphs_at_three_times(tmp_path):
    """The README demo (full mission, 30 robots, seed 1): graphs during aggregation, the
    loop's formation and the reshaping, read back from its folder, equal the live ones."""
    from protocols.missions.run import mission_config, run_mission
    from swarm_des.shapes import catalogue_names, get_shape

    shapes = [get_shape(name, 30) for name in catalogue_names()]
    base = mission_config(30, shapes)
    cfg = SwarmConfig(robots=30, arena=base.arena, snapshot_interval=1.0)
    rec = GraphRecorder()
    out = run_mission(shapes, seed=1, config=cfg, until=3000.0, observers=(rec,))
    write_run_data(tmp_path, out.result, messages=False)
    run = swarm_des.load_run(tmp_path)
    times = sorted(rec.range)
    picks = [times[40], times[150], times[-2]]
    assert any(rec.link[t].number_of_edges() for t in picks)
    for t in picks:
        for layer, live in (("range", rec.range[t]), ("link", rec.link[t])):
            g = run.graph_at(t, layer)
            assert _edges(g) == _edges(live), (t, layer)
            assert topology_stats(g).to_dict() == pytest.approx(
                topology_stats(live).to_dict(), nan_ok=True
            ), (t, layer)
