"""The animation: frames, links, palettes per stage, groups, captions, GIF and MP4 output."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis.animation import WIDTH, _Painter, animate_frames, animate_run, video_available
from analysis.frames import LinkCursor, RunFrames
from analysis.palette import DORMANT, Palette, hex_rgb, state_class
from analysis.plots_swarm import plot_final_network, save_axes
from swarm_des.trace import Snapshot


def snaps(k: int) -> list[Snapshot]:
    return [
        Snapshot(float(t), ((0.5 + 0.1 * t, 1.0), (2.0, 1.0 + 0.1 * t)), ("active", "in-group"))
        for t in range(k)
    ]


def table(rows: list[tuple[float, int, float, float, str, str]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["t", "robot", "x", "y", "state", "stage"])


def two_groups() -> RunFrames:
    """Robots 0-1 and 2-3 in two linked groups, 4 asleep; from t=2 all in stage 'decide'."""
    rows = []
    where = [(1.0, 1.0), (1.5, 1.0), (3.0, 3.0), (3.5, 3.0), (2.0, 3.5)]
    for t in range(4):
        for i, (x, y) in enumerate(where):
            stage = "aggregate" if t < 2 else "decide"
            state = "dormant" if i == 4 else "in-group"
            rows.append((float(t), i, x, y, state, stage))
    links = [(0.5, 0, 1, 1), (0.5, 2, 3, 1), (1.5, 2, 3, -1)]
    return RunFrames.from_tables(
        table(rows), links, arena=(4.0, 4.0), notes=[(2.5, "decided: star")]
    )


def pixel(im: Image.Image, painter: _Painter, x: float, y: float) -> tuple[int, int, int]:
    px = painter._xy(np.array([[x, y]]))[0]
    return im.getpixel((int(round(px[0])), int(round(px[1]))))[:3]


def frame_at(frames: RunFrames, t: float) -> tuple[Image.Image, _Painter]:
    painter = _Painter(frames, Palette.build(frames), "title")
    painter.cursor = LinkCursor(frames.links)
    return painter.draw(t).copy(), painter


def test_animate_run_writes_a_gif_with_one_frame_per_snapshot(tmp_path):
    path = tmp_path / "run.gif"
    frames = animate_run(snaps(5), path, arena=(4.0, 4.0), fps=5)
    assert frames == 5
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 5 and im.size[0] == WIDTH == 800


def test_a_frame_budget_spreads_frames_evenly_over_sim_time(tmp_path):
    frames = animate_run(snaps(40), tmp_path / "a.gif", max_frames=7)
    assert frames == 7
    f = RunFrames.from_tables(
        table([(float(t), 0, 1.0, 1.0, "a", "") for t in range(40)]), [], arena=(2.0, 2.0)
    )
    times = f.frame_times(7)
    assert times[0] == 0.0 and times[-1] == 39.0 and np.allclose(np.diff(times), 6.5)


def test_animate_run_needs_snapshots(tmp_path):
    with pytest.raises(ValueError, match="no snapshots"):
        animate_run([], tmp_path / "x.gif")
    with pytest.raises(ValueError, match="max_frames"):
        animate_run(snaps(2), tmp_path / "x.gif", max_frames=0)


def test_links_are_drawn_and_follow_the_link_log():
    f = two_groups()
    im, p = frame_at(f, 1.0)
    mid_a = pixel(im, p, 1.25, 1.0)  # between robots 0 and 1: linked
    assert pixel(im, p, 3.25, 3.0) == mid_a  # robots 2 and 3: linked until t=1.5
    assert mid_a != (255, 255, 255) and mid_a[0] == mid_a[1] == mid_a[2]
    im2, p2 = frame_at(f, 1.8)
    assert pixel(im2, p2, 3.25, 3.0) == (255, 255, 255)
    assert pixel(im2, p2, 1.25, 1.0) == mid_a


def test_groups_are_told_apart_and_the_asleep_are_grey():
    f = two_groups()
    im, p = frame_at(f, 1.0)
    a, b = pixel(im, p, 1.0, 1.0), pixel(im, p, 1.5, 1.0)
    c = pixel(im, p, 3.0, 3.0)
    assert a == b  # one group, one colour
    im0, p0 = frame_at(f, 0.8)
    assert pixel(im0, p0, 1.0, 1.0) != pixel(im0, p0, 3.0, 3.0)  # two groups, two colours
    assert c != (255, 255, 255)
    assert pixel(im, p, 2.0, 3.5) == hex_rgb(DORMANT)


def test_one_state_means_one_colour_per_stage_not_across_stages():
    f = two_groups()
    pal = Palette.build(f, group_states=())
    ag, de = f.stage_names.index("aggregate"), f.stage_names.index("decide")
    ing = f.state_labels.index("in-group")
    assert pal.table[ag, ing] != pal.table[de, ing]
    assert pal.table[ag, f.state_labels.index("dormant")] == DORMANT
    assert [name for name, _ in pal.legends[ag]] == ["in-group", "dormant"]


def test_no_decision_is_shown_before_it_is_made():
    f = two_groups()
    band = (12, 38, 400, 56)  # the caption's second line
    before, _ = frame_at(f, 2.0)
    after, _ = frame_at(f, 3.0)
    assert before.crop(band).getextrema() == ((255, 255), (255, 255), (255, 255))
    assert after.crop(band).getextrema() != ((255, 255), (255, 255), (255, 255))
    assert f.notes_at(2.4) == [] and f.notes_at(2.5) == ["decided: star"]


def test_state_classes_merge_numbered_labels():
    assert state_class("d17") == "d#" == state_class("d3")
    assert state_class("loop:on-loop") == "on-loop"
    assert state_class("in-group") == "in-group"


@pytest.mark.skipif(not video_available(), reason="needs the video extra: imageio-ffmpeg")
def test_mp4_when_the_video_extra_is_installed(tmp_path):
    import imageio_ffmpeg

    path = tmp_path / "run.mp4"
    n = animate_frames(two_groups(), path, fps=4)
    frames, _secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == n == 4
    assert not list(tmp_path.glob(".*"))  # the temporary file is gone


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
