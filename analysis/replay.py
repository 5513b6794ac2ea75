"""``replay.html``: a run in one self-contained page that any browser opens from disk.

The page holds its data (positions, colours, links, optionally messages) as base64 arrays
in a JSON block and its code inline (``replay.js`` beside this module); it loads nothing
from the network. Colours come from :mod:`analysis.palette`, like the animation's. The
page draws on one canvas, a path per colour, so a thousand robots stay smooth.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.frames import LinkCursor, RunFrames, decision_notes
from analysis.palette import GroupColours, Palette
from swarm_des.rundata import atomic_write_file, load_run, message_table

__all__ = ["replay_output", "replay_payload", "write_replay"]

#: Legend names of numbered state classes of the missions.
NAMES = {"d#": "deciding (d = option)", "r#": "role (r = its number)"}


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _colour_codes(frames: RunFrames, palette: Palette) -> tuple[np.ndarray, list[str]]:
    """Colour index of every robot in every snapshot (groups included), and the colours."""
    codes = np.zeros(frames.states.shape, dtype=np.uint16)
    index: dict[str, int] = {}
    groups = GroupColours()
    cursor = LinkCursor(frames.links)
    for k, t in enumerate(frames.times.tolist()):
        colours = palette.colours(frames.stages[k], frames.states[k]).copy()
        groups.apply(colours, palette.grouped[frames.states[k]], cursor.at(t))
        codes[k] = [index.setdefault(c, len(index)) for c in colours.tolist()]
    return codes, list(index)


def _messages(table: pd.DataFrame) -> dict[str, Any]:
    table = table.sort_values(["sent_at", "msg_id"], kind="stable")
    kinds, kind_codes = np.unique(table["kind"].astype(str).to_numpy(), return_inverse=True)
    outcomes, out_codes = np.unique(table["outcome"].astype(str).to_numpy(), return_inverse=True)
    sent = table["sent_at"].to_numpy(dtype=float)
    done = table["resolved_at"].to_numpy(dtype=float)
    return {
        "sent": _b64(sent, "<f8"),
        "done": _b64(done, "<f8"),
        "from": _b64(table["sender"].to_numpy(), "<i4"),
        "to": _b64(table["receiver"].to_numpy(), "<i4"),
        "kind": _b64(kind_codes, "<u2"),
        "outcome": _b64(out_codes, "u1"),
        "kinds": [str(k) for k in kinds],
        "outcomes": [str(o) for o in outcomes],
        "longest": float((done - sent).max()) if len(sent) else 0.0,
    }


def replay_payload(
    frames: RunFrames,
    messages: pd.DataFrame | None = None,
    *,
    group_states: tuple[str, ...] = ("in-group",),
) -> dict[str, Any]:
    """The page's data: everything the JS draws, as JSON with base64 arrays."""
    palette = Palette.build(frames, group_states, NAMES)
    codes, colours = _colour_codes(frames, palette)
    log = frames.links
    return {
        "robots": frames.robots,
        "arena": list(frames.arena),
        "times": frames.times.tolist(),
        "pos": _b64(frames.positions, "<f8"),
        "colour": _b64(codes, "<u2"),
        "colours": colours,
        "state": _b64(frames.states, "<u2"),
        "stage": _b64(frames.stages, "<u2"),
        "state_labels": frames.state_labels,
        "stage_names": frames.stage_names,
        "legends": [[list(e) for e in entries] for entries in palette.legends],
        "links": {
            "t": _b64(log[:, 0], "<f8"),
            "u": _b64(log[:, 1], "<i4"),
            "v": _b64(log[:, 2], "<i4"),
            "c": _b64(log[:, 3], "i1"),
        },
        "notes": [[t, text] for t, text in frames.notes],
        "stage_marks": [[t, name] for t, name in frames.stage_marks],
        "messages": None if messages is None else _messages(messages),
    }


def write_replay(
    frames: RunFrames,
    path: str | os.PathLike[str],
    messages: pd.DataFrame | None = None,
    *,
    title: str = "swarm-des replay",
) -> Path:
    """Write the replay page of ``frames`` to ``path`` (atomically); return the path."""
    data = json.dumps(replay_payload(frames, messages), separators=(",", ":"), allow_nan=False)
    here = resources.files("analysis")
    page = (here / "replay.html").read_text(encoding="utf-8")
    script = (here / "replay.js").read_text(encoding="utf-8")
    safe_title = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    # "</" would end the script element early; JSON allows the escaped form
    html = (
        page.replace("__TITLE__", safe_title)
        .replace("__SCRIPT__", script)
        .replace("__DATA__", data.replace("</", "<\\/"))
    )
    target = Path(path)

    def write(tmp: str) -> None:
        Path(tmp).write_text(html, encoding="utf-8")

    atomic_write_file(target, write)
    return target


def replay_title(summary: dict[str, Any]) -> str:
    """A page title from a run summary: mission or scenario, robots, seed."""
    what = summary.get("mission") or summary.get("scenario") or "run"
    bits = [str(what)]
    if "robots" in summary:
        bits.append(f"{summary['robots']} robots")
    if "seed" in summary:
        bits.append(f"seed {summary['seed']}")
    return "swarm-des: " + ", ".join(bits)


def replay_from_run(
    folder: str | os.PathLike[str], path: str | os.PathLike[str] | None = None
) -> Path:
    """Write ``replay.html`` for a run folder (default: inside it); return its path."""
    run = load_run(folder)
    frames = RunFrames.from_run(run)
    target = Path(folder) / "replay.html" if path is None else Path(path)
    return write_replay(frames, target, run.messages, title=replay_title(run.summary))


def replay_output(out: Path, scenario_run: Any, args: argparse.Namespace) -> None:
    """Output plug-in of ``--out``: ``replay.html`` from the live run's records."""
    result = scenario_run.result
    if result is None or not result.snapshots:
        return
    frames = RunFrames.from_result(result, notes=decision_notes(scenario_run.summary))
    messages = message_table(result.messages) if getattr(args, "messages", False) else None
    write_replay(
        frames, Path(out) / "replay.html", messages, title=replay_title(scenario_run.summary)
    )
