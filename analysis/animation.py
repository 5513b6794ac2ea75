"""Animations of a run: links, state colours with a legend, groups, a caption; MP4 or GIF.

Frames are drawn with Pillow straight into pixels: a background made once (the arena's
border, the title), then per frame the links, the robots and the text. Robots are pasted
sprites, one antialiased disc per colour drawn once at four times the size and reduced, so
a frame costs a copy and a few pastes. The old matplotlib version redrew a whole figure per
frame and took about 11 times as long as the simulation (``bench/render.py`` prints the
ratio now).

MP4 (H.264) when the ``video`` extra (imageio-ffmpeg, which ships its own ffmpeg) is
installed, GIF otherwise. Nothing here runs a simulation; matplotlib is not needed.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from analysis.frames import LinkCursor, RunFrames
from analysis.palette import GROUP_COLOURS, GroupColours, Palette, hex_rgb
from swarm_des.rundata import atomic_write_file

__all__ = [
    "STATE_COLOURS",
    "animate_frames",
    "animate_run",
    "animation_path",
    "video_available",
]

#: Colours of the protocol state labels of the old single-palette plots (kept for figures).
STATE_COLOURS: dict[str, str] = {
    "dormant": "#9e9e9e",
    "active": "#1f77b4",
    "joining": "#ff7f0e",
    "in-group": "#d62728",
    "merging": "#ff7f0e",
    "line": "#2ca02c",
    "loop": "#2ca02c",
}

WIDTH, HEIGHT = 800, 656  # both multiples of 16, as H.264 wants
_CAPTION_H, _MARGIN, _PANEL_X = 60, 12, 612
_SS = 1  # drawing scale of the canvas (sprites are supersampled on their own)
_SPRITE_SS = 4
_BY_GROUP = "(by group)"
_BG, _INK, _MUTED, _LINK = (255, 255, 255), (33, 33, 33), (110, 110, 110), (120, 120, 120)


def video_available() -> bool:
    """Whether MP4 can be written (the ``video`` extra, imageio-ffmpeg, is installed)."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def animation_path(folder: str | os.PathLike[str], stem: str) -> Path:
    """``folder/stem.mp4`` when video can be written, else ``folder/stem.gif``."""
    return Path(folder) / f"{stem}.{'mp4' if video_available() else 'gif'}"


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size * _SS)


class _Painter:
    """Draws frames of one run onto a reused canvas."""

    def __init__(self, frames: RunFrames, palette: Palette, title: str) -> None:
        self.f, self.pal, self.title = frames, palette, title
        w, h = frames.arena
        side = HEIGHT - _CAPTION_H - 2 * _MARGIN
        self.scale = min((_PANEL_X - 2 * _MARGIN) / w, side / h) * _SS
        self.x0 = _MARGIN * _SS
        self.y0 = (_CAPTION_H + _MARGIN) * _SS + self.scale * h  # y grows upwards in arena
        spacing = np.sqrt(w * h / max(frames.robots, 1))
        self.radius = float(np.clip(0.18 * spacing * self.scale / _SS, 2.5, 7.0)) * _SS
        self.big, self.small, self.tiny = _font(22), _font(15), _font(13)
        self.bg = self._background()
        self.groups = GroupColours()
        self._sprites: dict[str, Image.Image] = {}
        self._legends: dict[tuple[int, ...], Image.Image] = {}
        self.canvas = self.bg.copy()

    def sprite(self, colour: str, radius: float) -> Image.Image:
        """An antialiased disc of ``colour`` with a dark rim (RGBA), made once per colour."""
        key = f"{colour}/{radius}"
        im = self._sprites.get(key)
        if im is None:
            k = _SPRITE_SS
            side = int(np.ceil(2 * radius + 2))
            big = Image.new("RGBA", (side * k, side * k), (*hex_rgb(colour), 0))
            c, r = side * k / 2, radius * k
            ImageDraw.Draw(big).ellipse(
                (c - r, c - r, c + r, c + r),
                fill=(*hex_rgb(colour), 255),
                outline=(40, 40, 40, 255),
                width=k,
            )
            im = self._sprites[key] = big.reduce(k)
        return im

    def _background(self) -> Image.Image:
        im = Image.new("RGB", (WIDTH * _SS, HEIGHT * _SS), _BG)
        d = ImageDraw.Draw(im)
        w, h = self.f.arena
        d.rectangle(
            (self.x0, self.y0 - self.scale * h, self.x0 + self.scale * w, self.y0),
            outline=(200, 200, 200),
            width=_SS,
        )
        d.line(
            (0, _CAPTION_H * _SS, WIDTH * _SS, _CAPTION_H * _SS), fill=(220, 220, 220), width=_SS
        )
        if self.title:
            d.text(
                ((WIDTH - 12) * _SS, 10 * _SS),
                self.title,
                fill=_MUTED,
                font=self.small,
                anchor="ra",
            )
        return im

    def _xy(self, pos: np.ndarray) -> np.ndarray:
        out = np.empty_like(pos)
        out[:, 0] = self.x0 + pos[:, 0] * self.scale
        out[:, 1] = self.y0 - pos[:, 1] * self.scale
        return out

    def draw(self, t: float) -> Image.Image:
        f = self.f
        k = f.index_at(t)
        stages, states = f.stages[k], f.states[k]
        links = self.cursor.at(t)
        xy = self._xy(f.positions_at(t))
        colours = self.pal.colours(stages, states).copy()
        self.groups.apply(colours, self.pal.grouped[states], links)
        im = self.canvas  # reused: each frame is consumed (encoded) before the next is drawn
        im.paste(self.bg)
        d = ImageDraw.Draw(im)
        for u, v in links:
            d.line((xy[u, 0], xy[u, 1], xy[v, 0], xy[v, 1]), fill=_LINK, width=2 * _SS)
        r = self.radius
        half = int(np.ceil(2 * r + 2)) / 2
        for (x, y), c in zip(xy.tolist(), colours.tolist(), strict=True):
            sprite = self.sprite(c, r)
            im.paste(sprite, (int(round(x - half)), int(round(y - half))), sprite)
        self._caption(d, t, stages)
        present = tuple(int(s) for s in np.unique(stages))
        legend = self._legends.get(present)
        if legend is None:
            legend = self._legends[present] = self._legend(present)
        im.paste(legend, (_PANEL_X, _CAPTION_H + 1))
        return im

    def _caption(self, d: ImageDraw.ImageDraw, t: float, stages: np.ndarray) -> None:
        counts = np.bincount(stages, minlength=len(self.f.stage_names))
        order = [int(s) for s in np.argsort(-counts, kind="stable") if counts[s]]
        names = [self.f.stage_names[s] or "run" for s in order]
        if len(order) == 1:
            head = names[0]
        else:
            head = " / ".join(
                f"{n} ({counts[s]})" for n, s in zip(names[:2], order[:2], strict=True)
            )
        d.text((12 * _SS, 8 * _SS), f"{head}    t = {t:.1f} s", fill=_INK, font=self.big)
        notes = "   ".join(self.f.notes_at(t))
        if notes:
            d.text((12 * _SS, 38 * _SS), notes, fill=(180, 30, 30), font=self.small)

    def _legend(self, present: tuple[int, ...]) -> Image.Image:
        """The legend panel for the stages present in a frame (drawn once per such set)."""
        im = Image.new("RGB", (WIDTH - _PANEL_X, HEIGHT - _CAPTION_H - 1), _BG)
        d = ImageDraw.Draw(im)
        x, y = 4, 13
        line = 22 * _SS
        for s in present:
            d.text((x, y), self.f.stage_names[s] or "states", fill=_INK, font=self.small)
            y += line
            for name, colour in self.pal.legends[s]:
                swatches = GROUP_COLOURS[:3] if name.endswith(_BY_GROUP) else (colour,)
                for j, c in enumerate(swatches):
                    sprite = self.sprite(c, 6.0)
                    im.paste(sprite, (x + 3 + 9 * j, y + 1), sprite)
                d.text((x + 26 * _SS + 9 * (len(swatches) - 1), y), name, fill=_INK, font=self.tiny)
                y += line
            y += 8 * _SS
        cy = y + 8 * _SS
        d.line((x + 2 * _SS, cy, x + 20 * _SS, cy), fill=_LINK, width=2 * _SS)
        d.text((x + 26 * _SS, y), "declared link", fill=_INK, font=self.tiny)
        return im

    def frames(self, times: np.ndarray) -> Iterator[Image.Image]:
        self.cursor = LinkCursor(self.f.links)
        self.groups = GroupColours()
        for t in times.tolist():
            yield self.draw(t)


def _gif_palette(frames: RunFrames, palette: Palette) -> Image.Image:
    """A fixed 256-colour palette: the run's colours and their blends with white and ink."""
    base = {hex_rgb(c) for c in palette.table.ravel().tolist()} | {
        hex_rgb(c) for c in GROUP_COLOURS
    }
    cols = [_BG, _INK, _MUTED, _LINK, (200, 200, 200), (220, 220, 220), (180, 30, 30), (40, 40, 40)]
    for c in sorted(base):
        for w in (1.0, 0.66, 0.33):  # antialiased edges blend towards white and the outline
            cols.append(tuple(int(round(w * a + (1 - w) * b)) for a, b in zip(c, _BG, strict=True)))
            cols.append(
                tuple(int(round(w * a + (1 - w) * b)) for a, b in zip(c, (40, 40, 40), strict=True))
            )
    for g in range(0, 256, 16):
        cols.append((g, g, g))
    flat: list[int] = []
    for c in list(dict.fromkeys(cols))[:256]:
        flat.extend(c)
    flat.extend([255] * (768 - len(flat)))
    im = Image.new("P", (1, 1))
    im.putpalette(flat)
    return im


def animate_frames(
    frames: RunFrames,
    path: str | os.PathLike[str],
    *,
    fps: int = 10,
    max_frames: int = 150,
    title: str = "",
    group_states: Sequence[str] = ("in-group",),
    names: Mapping[str, str] | None = None,
    progress: bool = False,
) -> int:
    """Write an animation of ``frames`` to ``path`` (``.mp4`` or ``.gif``), atomically.

    Parameters
    ----------
    frames : RunFrames
    path : path
        ``.mp4`` needs the ``video`` extra (imageio-ffmpeg); anything else is a GIF.
    fps : int
        Frames per second.
    max_frames : int
        Frame budget: at most this many frames, evenly spaced in simulated time.
    title : str
        Shown at the top right of every frame.
    group_states : sequence of str
        State labels whose robots are coloured by their group (link-graph component).
    names : mapping, optional
        Legend names of state classes (``{"d#": "deciding"}``).
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    int
        Number of frames written.
    """
    if fps < 1:
        raise ValueError(f"animate.fps: must be >= 1; got {fps!r}")
    times = frames.frame_times(max_frames)
    palette = Palette.build(frames, tuple(group_states), names)
    painter = _Painter(frames, palette, title)
    images = painter.frames(times)
    if progress:
        from tqdm import tqdm

        images = tqdm(
            images, total=len(times), desc="animation", unit="frame", file=sys.stderr, leave=False
        )
    target = Path(path)
    if target.suffix.lower() == ".mp4":
        atomic_write_file(target, lambda tmp: _write_mp4(tmp, images, fps), suffix=".mp4")
    else:
        gif_palette = _gif_palette(frames, palette)
        atomic_write_file(target, lambda tmp: _write_gif(tmp, images, fps, gif_palette))
    return len(times)


def _write_mp4(path: str, images: Iterator[Image.Image], fps: int) -> None:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ValueError(
            "MP4 needs the 'video' extra: pip install 'swarm-des[video]' (or write a .gif)"
        ) from None
    writer = imageio_ffmpeg.write_frames(
        path,
        (WIDTH, HEIGHT),
        fps=fps,
        codec="libx264",
        quality=None,
        ffmpeg_log_level="error",
        output_params=["-preset", "ultrafast", "-tune", "animation", "-crf", "20"],
    )
    writer.send(None)  # start ffmpeg
    try:
        for im in images:
            writer.send(im.tobytes())
    finally:
        writer.close()


def _write_gif(path: str, images: Iterator[Image.Image], fps: int, pal: Image.Image) -> None:
    quantised = (im.quantize(palette=pal, dither=Image.Dither.NONE) for im in images)
    first = next(quantised)
    first.save(
        path,
        format="GIF",
        save_all=True,
        append_images=quantised,
        duration=max(1, round(1000 / fps)),
        loop=0,
        optimize=False,
        disposal=1,
    )


def animate_run(
    snapshots: Sequence[Any],
    path: str | os.PathLike[str],
    *,
    arena: tuple[float, float] | None = None,
    fps: int = 10,
    max_frames: int = 150,
    colours: Mapping[str, str] | None = None,
    title: str = "",
    links: Sequence[tuple[float, int, int, int]] = (),
    progress: bool = False,
) -> int:
    """Animate bare snapshots (no stage information): see :func:`animate_frames`.

    ``colours`` is ignored (kept so older callers work): colours come from the palette, so
    they agree with the replay. Raises ``ValueError`` without snapshots.
    """
    del colours
    if not snapshots:
        raise ValueError("animate_run: no snapshots (set SwarmConfig.snapshot_interval)")
    import pandas as pd

    n = len(snapshots[0].states)
    table = pd.DataFrame(
        {
            "t": np.repeat([s.time for s in snapshots], n),
            "robot": np.tile(np.arange(n), len(snapshots)),
            "x": [p[0] for s in snapshots for p in s.positions],
            "y": [p[1] for s in snapshots for p in s.positions],
            "state": [st for s in snapshots for st in s.states],
            "stage": [
                st.partition(":")[0] if ":" in st else "" for s in snapshots for st in s.states
            ],
        }
    )
    if max_frames < 1:
        raise ValueError(f"animate_run.max_frames: must be >= 1; got {max_frames!r}")
    frames = RunFrames.from_tables(table, list(links), arena=arena)
    return animate_frames(
        frames, path, fps=fps, max_frames=max_frames, title=title, progress=progress
    )


def animation_output(out: Path, scenario_run: Any, args: Any) -> None:
    """Output plug-in of ``--out``: ``animation.mp4`` (or ``.gif``) of the run.

    Skipped with ``--no-animation`` or when the run took no snapshots. The decided shape
    enters the caption only from the time the swarm decided it (from the summary).
    """
    result = scenario_run.result
    if getattr(args, "no_animation", False) or result is None or not result.snapshots:
        return
    from analysis.frames import decision_notes
    from analysis.replay import NAMES, replay_title

    frames = RunFrames.from_result(result, notes=decision_notes(scenario_run.summary))
    animate_frames(
        frames,
        animation_path(out, "animation"),
        title=replay_title(scenario_run.summary).removeprefix("swarm-des: "),
        names=NAMES,
        progress=not getattr(args, "quiet", False) and sys.stderr.isatty(),
    )
