"""Tests of analysis.topology and analysis.plots."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.plots import plot_network, save_figure
from analysis.topology import (
    algebraic_connectivity,
    bridge_fraction,
    cycle_rank,
    gradient_map,
    holistic_dependency,
    leaf_fraction,
    topology_stats,
)
from swarm_des.networks import generate_network, load_network


@pytest.mark.parametrize(
    ("name", "absolute", "relative"),
    [
        ("30-1", 64.9869, 2.6720),
        ("30-2", 151.4, 3.8783),
        ("50-1", 132.12, 2.5034),
        ("100-1", 486.4538, 2.7458),
        ("100-3", 710.3016, 3.4516),
    ],
)
def test_holistic_dependency_matches_the_reference(name, absolute, relative):
    hd_abs, hd_rel, _ = holistic_dependency(load_network(name).to_graph())
    assert hd_abs == pytest.approx(absolute, abs=5e-5)
    assert hd_rel == pytest.approx(relative, abs=5e-5)


def test_stats_record_of_30_1():
    s = topology_stats(load_network("30-1").to_graph())
    assert (s.nodes, s.edges, s.diameter, s.components) == (30, 55, 9, 1)
    assert s.cycle_rank == 26
    assert s.mean_degree == pytest.approx(110 / 30)
    assert s.min_degree == 1
    assert round(s.hd_absolute, 4) == 64.9869 and round(s.hd_relative, 4) == 2.6720
    assert 0 < s.algebraic_connectivity < 1
    d = s.to_dict()
    assert d["edges"] == 55 and set(d) >= {"bridge_fraction", "leaf_fraction", "hd_node"}
    with pytest.raises(AttributeError):
        s.edges = 3  # frozen record


def test_tree_likeness_of_a_path_and_a_cycle():
    path, ring = nx.path_graph(5), nx.cycle_graph(5)
    assert (cycle_rank(path), bridge_fraction(path), leaf_fraction(path)) == (0, 1.0, 0.4)
    assert (cycle_rank(ring), bridge_fraction(ring), leaf_fraction(ring)) == (1, 0.0, 0.0)
    assert algebraic_connectivity(nx.complete_graph(4)) == pytest.approx(4.0)
    assert algebraic_connectivity(nx.empty_graph(3)) == pytest.approx(0.0, abs=1e-12)


def test_gradient_map_is_bfs_distance():
    g = nx.path_graph(4)
    assert gradient_map(g).tolist() == [[0, 1, 2, 3], [1, 0, 1, 2], [2, 1, 0, 1], [3, 2, 1, 0]]
    g.add_node(4)
    assert gradient_map(g, [0])[0, 4] == -1


@settings(max_examples=20, deadline=None)
@given(size=st.integers(2, 60), seed=st.integers(0, 1000))
def test_gradient_map_properties(size, seed):
    g = generate_network(size, seed).to_graph()
    grad = gradient_map(g)
    assert (np.diag(grad) == 0).all() and (grad == grad.T).all()
    assert grad.max() == nx.diameter(g)
    for a, b in g.edges:  # neighbours differ by at most one hop from any source
        assert (np.abs(grad[:, a] - grad[:, b]) <= 1).all()


def test_plots_write_png(tmp_path):
    g = load_network("30-1").to_graph()
    ax = plot_network(g, color_by="gradient", source=3)
    assert ax.get_title().startswith("30-1")
    save_figure(ax, str(tmp_path / "g.png"))
    ax = plot_network(g, color_by="group", decisions=[i % 3 for i in range(30)])
    save_figure(ax, str(tmp_path / "d.png"))
    assert (tmp_path / "g.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="color_by"):
        plot_network(g, color_by="rainbow")
    with pytest.raises(ValueError, match="decision"):
        plot_network(g, color_by="group")


def test_empty_and_edgeless_graphs():
    s = topology_stats(nx.empty_graph(1))
    assert s.edges == 0 and s.diameter == 0 and math.isnan(s.hd_relative)
