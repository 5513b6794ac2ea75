"""Tests of swarm_des.networks: coordinates, generator, strict file I/O, placement."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_des.errors import ConfigError, DataFileError
from swarm_des.networks import (
    TrigridNetwork,
    format_network,
    generate_network,
    grid_adjacent,
    grid_neighbours,
    load_network,
    next_free_path,
    parse_network,
    place_graph,
    place_network,
    random_geometric_network,
    read_network,
    shipped_networks,
    to_cartesian,
    write_network,
)


def _range_edges(pos: np.ndarray, comm_range: float) -> set[tuple[int, int]]:
    d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
    i, j = np.nonzero(np.triu(d <= comm_range, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def test_cartesian_checks_of_the_reference():
    got = to_cartesian([(1, 0), (0, 1), (1, -1), (-1, 1)])
    s = math.sqrt(3) / 2
    assert np.allclose(got, [[1, 0], [0.5, s], [0.5, -s], [-0.5, s]])


def test_neighbours_order_and_adjacency():
    assert grid_neighbours((2, 3)) == ((3, 3), (1, 3), (2, 4), (2, 2), (3, 2), (1, 4))
    assert all(grid_adjacent((2, 3), q) for q in grid_neighbours((2, 3)))
    assert not grid_adjacent((0, 0), (1, 1))
    assert not grid_adjacent((0, 0), (-1, -1))
    assert not grid_adjacent((0, 0), (0, 0))
    # every neighbour is at Euclidean distance 1
    pos = to_cartesian(((0, 0),) + grid_neighbours((0, 0)))
    assert np.allclose(np.hypot(*(pos[1:] - pos[0]).T), 1.0)


@pytest.mark.parametrize(
    ("name", "edges", "diameter"),
    [
        ("30-1", 55, 9),
        ("100-1", 212, 18),
        ("100-3", 202, 17),
        ("200-1", 406, 25),
        ("500-1", 1224, 34),
    ],
)
def test_shipped_networks_match_the_reference(name, edges, diameter):
    net = load_network(name)
    g = net.to_graph()
    assert net.size == int(name.split("-")[0])
    assert g.number_of_edges() == edges
    assert nx.diameter(g) == diameter
    assert net.cells[0] == (0, 0)


def test_all_56_networks_are_shipped_and_valid():
    names = shipped_networks()
    assert len(names) == 56
    assert names[0] == "30-1" and names[-1] == "500-1"
    for name in names:
        net = load_network(name)
        degrees = [d for _, d in net.to_graph().degree]
        assert min(degrees) == 1 and max(degrees) <= 6


@settings(max_examples=40, deadline=None)
@given(size=st.integers(1, 200), seed=st.integers(0, 2**32 - 1))
def test_generator_invariants(size, seed):
    net = generate_network(size, seed=seed)
    assert net.size == size
    assert net.cells[0] == (0, 0)
    assert len(set(net.cells)) == size
    for k in range(1, size):
        assert any(grid_adjacent(net.cells[k], net.cells[j]) for j in range(k))
    g = net.to_graph()
    assert nx.is_connected(g)
    assert max((d for _, d in g.degree), default=0) <= 6
    assert parse_network(format_network(net)).cells == net.cells


def test_generator_is_seeded():
    assert generate_network(50, seed=7) == generate_network(50, seed=7)
    assert generate_network(50, seed=7) != generate_network(50, seed=8)


def test_generator_rejects_bad_size():
    with pytest.raises(ConfigError, match="size"):
        generate_network(0, seed=1)


def test_round_trip_through_a_file(tmp_path):
    net = generate_network(30, seed=3)
    path = next_free_path(tmp_path, 30)
    assert path.name == "30-1.txt"
    write_network(net, path)
    assert next_free_path(tmp_path, 30).name == "30-2.txt"
    assert path.read_text().endswith("\n")
    assert read_network(path).cells == net.cells
    assert load_network(path).cells == net.cells


def test_missing_final_newline_is_accepted(tmp_path):
    path = tmp_path / "3-1.txt"
    path.write_text("0 0\n1 0\n2 0")
    assert read_network(path).cells == ((0, 0), (1, 0), (2, 0))


@pytest.mark.parametrize(
    ("name", "text", "pattern"),
    [
        ("3-1.txt", "0 0\n1 x\n2 0\n", r"3-1\.txt:2: expected two integers"),
        ("3-1.txt", "0 0\n1 0 5\n2 0\n", r"3-1\.txt:2: expected two integers"),
        ("3-1.txt", "0 0\n\n2 0\n", r"3-1\.txt:2: expected two integers"),
        ("3-1.txt", "0 0\n1 0\n0 0\n", r"3-1\.txt:3: duplicate cell \(0, 0\) \(first on line 1\)"),
        ("3-1.txt", "0 0\n1 0\n5 5\n", r"3-1\.txt:3: network is disconnected"),
        ("4-1.txt", "0 0\n1 0\n2 0\n", r"4-1\.txt:3: name says 4 nodes"),
        ("2-1.txt", "", r"2-1\.txt:1: empty"),
    ],
)
def test_strict_reader_errors_name_file_and_line(tmp_path, name, text, pattern):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(DataFileError, match=pattern):
        read_network(path)


def test_unknown_network_name():
    with pytest.raises(DataFileError, match="no such network"):
        load_network("31-99")


def test_placement_makes_exactly_grid_neighbours_in_range():
    net = load_network("100-1")
    p = place_network(net)
    assert p.comm_range == 0.65
    assert _range_edges(p.positions, p.comm_range) == set(net.edges())
    assert (p.positions > 0).all()
    assert (p.positions < np.array(p.arena)).all()


def test_placement_rejects_a_range_reaching_second_neighbours():
    with pytest.raises(ConfigError, match="sqrt"):
        place_network(load_network("30-1"), spacing=0.52, comm_range=0.91)
    with pytest.raises(ConfigError, match="sqrt"):
        place_network(load_network("30-1"), spacing=0.52, comm_range=0.5)


@settings(max_examples=25, deadline=None)
@given(size=st.integers(2, 80), seed=st.integers(0, 10_000))
def test_random_geometric_graph_placement(size, seed):
    g = random_geometric_network(size, seed=seed)
    p = place_graph(g)
    assert _range_edges(p.positions, p.comm_range) == {tuple(sorted(e)) for e in g.edges}


def test_place_graph_rejects_bad_graphs():
    g = nx.path_graph(3)
    with pytest.raises(ConfigError, match="pos"):
        place_graph(g)
    nx.set_node_attributes(g, {0: (0, 0), 1: (1, 0), 2: (5, 0)}, "pos")
    g.remove_edge(1, 2)
    with pytest.raises(ConfigError, match="connected"):
        place_graph(g)
    # a path bent so that its ends are closer than its edges: no range works
    h = nx.path_graph(3)
    nx.set_node_attributes(h, {0: (0, 0), 1: (1, 0), 2: (0.1, 0.2)}, "pos")
    with pytest.raises(ConfigError, match="no communication range"):
        place_graph(h)


def test_network_is_a_value():
    assert TrigridNetwork(((0, 0),)).to_graph().number_of_nodes() == 1
