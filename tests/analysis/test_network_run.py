"""``network stats|plot`` of a run folder at a time, and ``--network`` graph files."""

from __future__ import annotations

import json

import networkx as nx
import pytest

import swarm_des
from analysis.topology import topology_stats
from swarm_des.cli import main
from swarm_des.config import SwarmConfig
from swarm_des.errors import DataFileError
from swarm_des.graph_files import is_graph_file, read_graph_file
from swarm_des.networks import load_network, place_network
from swarm_des.rundata import write_run_data
from swarm_des.simulation import Simulation


class Idle:
    def on_start(self, ctx):
        ctx.set_state("awake")


@pytest.fixture
def run_dir(tmp_path):
    cfg = SwarmConfig(robots=30, arena=(3.0, 3.0), snapshot_interval=0.5, dormant=(0.0, 1.0))
    write_run_data(
        tmp_path, Simulation(cfg, lambda i: Idle(), seed=4).run(until=2.0), messages=False
    )
    return tmp_path


def test_network_stats_of_a_run_folder_at_a_time(run_dir, capsys):
    assert main(["network", "stats", str(run_dir), "--at", "1.0", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    g = swarm_des.load_run(run_dir).graph_at(1.0)
    expected = topology_stats(g).to_dict()
    assert printed["edges"] == expected["edges"] > 0
    assert printed["components"] == expected["components"]
    assert printed["mean_degree"] == pytest.approx(expected["mean_degree"])


def test_network_plot_of_a_run_folder(run_dir, tmp_path, capsys):
    png = tmp_path / "g.png"
    assert main(["network", "plot", str(run_dir), "-o", str(png)]) == 0
    assert png.stat().st_size > 0


def test_at_is_only_for_run_folders(capsys):
    assert main(["network", "stats", "30-1", "--at", "1"]) == 2
    assert "--at: only for a run folder" in capsys.readouterr().err


def test_graphml_with_positions_runs_the_consensus(tmp_path, capsys):
    placed = place_network(load_network("30-1"))
    g = nx.Graph()
    for i, (x, y) in enumerate(placed.positions.tolist()):
        g.add_node(i, x=x, y=y)
    g.add_edges_from(placed.graph.edges)
    path = tmp_path / "net.graphml"
    nx.write_graphml(g, path)
    read = read_graph_file(path)
    assert set(read.edges) == set(placed.graph.edges)
    assert main(["network", "stats", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["edges"] == placed.graph.number_of_edges()
    rc = main(
        [
            "run",
            "consensus",
            "--network",
            str(path),
            "--decisions",
            "3",
            "--json",
            "--quiet",
            "--until",
            "200",
        ]
    )
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["network"] == str(path)


def test_edge_lists_are_read_with_a_seeded_layout(tmp_path):
    edges = tmp_path / "g.edges"
    edges.write_text("# a path\n0 1\n1 2\n2 3\n")
    csv = tmp_path / "g.csv"
    csv.write_text("u,v\n0,1\n1,2\n2,3\n")
    a, b = read_graph_file(edges), read_graph_file(csv)
    assert sorted(a.edges) == sorted(b.edges) == [(0, 1), (1, 2), (2, 3)]
    assert [a.nodes[i]["pos"] for i in a] == [b.nodes[i]["pos"] for i in b]
    assert is_graph_file("x.graphml") and not is_graph_file("x.txt")


def test_bad_graph_files_are_one_clear_error(tmp_path):
    bad = tmp_path / "b.edges"
    bad.write_text("0 1\n1 x\n")
    with pytest.raises(DataFileError, match=r"b.edges:2: expected two node ids"):
        read_graph_file(bad)
    gaps = tmp_path / "gap.edges"
    gaps.write_text("0 1\n1 5\n")
    with pytest.raises(DataFileError, match="integers 0..2"):
        read_graph_file(gaps)
    nopos = tmp_path / "n.graphml"
    nx.write_graphml(nx.path_graph(3), nopos)
    with pytest.raises(DataFileError, match="no x, y"):
        read_graph_file(nopos)
