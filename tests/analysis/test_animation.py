"""GIF animation of snapshots and the final-network figure."""

from __future__ import annotations

import networkx as nx
import pytest
from PIL import Image

from analysis.animation import _thin, animate_run
from analysis.plots_swarm import plot_final_network, save_axes
from swarm_des.trace import Snapshot


def snaps(k: int) -> list[Snapshot]:
    return [
        Snapshot(float(t), ((0.5 + 0.1 * t, 1.0), (2.0, 1.0 + 0.1 * t)), ("active", "in-group"))
        for t in range(k)
    ]


def test_animate_run_writes_a_gif_with_one_frame_per_snapshot(tmp_path):
    path = tmp_path / "run.gif"
    frames = animate_run(snaps(5), path, arena=(4.0, 4.0), fps=5)
    assert frames == 5
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 5


def test_animate_run_thins_long_runs_and_keeps_the_last_frame(tmp_path):
    frames = animate_run(snaps(40), tmp_path / "a.gif", max_frames=7)
    assert frames == 7
    kept = _thin(list(range(100)), 7)
    assert kept[0] == 0 and kept[-1] == 99 and len(kept) == 7


def test_animate_run_needs_snapshots(tmp_path):
    with pytest.raises(ValueError, match="no snapshots"):
        animate_run([], tmp_path / "x.gif")
    with pytest.raises(ValueError, match="max_frames"):
        animate_run(snaps(2), tmp_path / "x.gif", max_frames=0)


def test_plot_final_network_draws_edges_and_nodes(tmp_path):
    g = nx.Graph()
    g.add_node(0, pos=(1.0, 1.0))
    g.add_node(1, pos=(1.5, 1.0))
    g.add_node(2, pos=(1.25, 1.4))
    g.add_edges_from([(0, 1), (1, 2)])
    ax = plot_final_network(g, arena=(3.0, 3.0), title="t")
    assert len(ax.lines) == 2 and ax.get_xlim() == (0.0, 3.0)
    save_axes(ax, tmp_path / "n.png")
    assert (tmp_path / "n.png").stat().st_size > 0
    bad = nx.Graph()
    bad.add_node(0)
    with pytest.raises(ValueError, match="without 'pos'"):
        plot_final_network(bad)
