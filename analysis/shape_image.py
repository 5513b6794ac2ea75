"""The final loop over its target shape, as a PNG drawn with Pillow.

A mission's ``final_shape.png``. Drawn without matplotlib: importing pyplot costs about a
second, as much as a third of the README demo's simulation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from swarm_des.rundata import atomic_write_file

__all__ = ["align_target", "write_shape_over_target"]

_TARGET, _LOOP, _ROOT = (187, 187, 187), (31, 119, 180), (214, 39, 40)


def align_target(final: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotate and translate ``target`` (same node order and scale) onto ``final``.

    The least-squares rigid fit (Kabsch, no reflection, no scaling): the loop keeps the
    target's side, so only its pose is free.

    Examples
    --------
    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> turned = square @ np.array([[0.0, 1.0], [-1.0, 0.0]]) + 5.0
    >>> bool(np.allclose(align_target(turned, square), turned))
    True
    """
    f = np.asarray(final, dtype=float)
    t = np.asarray(target, dtype=float)
    fc, tc = f.mean(axis=0), t.mean(axis=0)
    h = (t - tc).T @ (f - fc)
    u, _s, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, d]) @ u.T
    return (t - tc) @ rot.T + fc


def write_shape_over_target(
    final: np.ndarray, target: np.ndarray, path: str | Path, *, title: str = "", size: int = 600
) -> None:
    """Write the final loop (row k = the robot of role k) over the aligned target polygon.

    The target is a thick grey outline, the loop a blue line through the robots, role 0 a
    red dot; the title and a legend are printed above.
    """
    f = np.asarray(final, dtype=float)
    t = align_target(f, target)
    both = np.vstack((f, t))
    lo, hi = both.min(axis=0), both.max(axis=0)
    head, margin = 56, 24
    span = float(max(hi - lo)) or 1.0
    scale = (size - 2 * margin - head) / span
    centre = (lo + hi) / 2.0

    def px(p: np.ndarray) -> list[tuple[float, float]]:
        x = size / 2.0 + (p[:, 0] - centre[0]) * scale
        y = head + (size - head) / 2.0 - (p[:, 1] - centre[1]) * scale
        return list(zip(x.tolist(), y.tolist(), strict=True))

    img = Image.new("RGB", (size, size), "white")
    draw = ImageDraw.Draw(img)
    tp, fp = px(t), px(f)
    draw.line(tp + tp[:1], fill=_TARGET, width=8, joint="curve")
    draw.line(fp + fp[:1], fill=_LOOP, width=2)
    for x, y in fp:
        draw.ellipse((x - 4, y - 4, x + 4, y + 4), fill=_LOOP)
    x0, y0 = fp[0]
    draw.ellipse((x0 - 6, y0 - 6, x0 + 6, y0 + 6), fill=_ROOT)
    font, small = ImageFont.load_default(size=18), ImageFont.load_default(size=13)
    draw.text((margin, 12), title, fill="black", font=font)
    x = margin
    for label, colour in (("target", _TARGET), ("robots", _LOOP), ("role 0", _ROOT)):
        draw.rectangle((x, 38, x + 12, 50), fill=colour)
        draw.text((x + 16, 36), label, fill=(60, 60, 60), font=small)
        x += 90
    atomic_write_file(Path(path), lambda tmp: img.save(tmp, format="PNG"), suffix=".png")
