"""What ``--out`` writes after the trace: the run data tables, then the output plug-ins.

The kernel writes the tables (:mod:`swarm_des.rundata`). Everything that draws (the browser
replay, pictures) lives outside the kernel and registers under the entry point group
``swarm_des.outputs``: each entry is a callable ``write(out_dir, scenario_run, args)``,
called in name order. So the kernel imports no analysis code, and a user's package can add
its own outputs.
"""

from __future__ import annotations

import argparse
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from swarm_des.errors import SwarmDESError

__all__ = ["OutputPluginError", "output_plugins", "write_outputs"]


class OutputPluginError(SwarmDESError):
    """An output plug-in could not be loaded."""


def output_plugins() -> list[tuple[str, Any]]:
    """The registered output writers as ``(name, callable)``, sorted by name."""
    found = []
    for ep in sorted(entry_points(group="swarm_des.outputs"), key=lambda e: e.name):
        try:
            found.append((ep.name, ep.load()))
        except Exception as exc:  # one line, exit 2, like every other error
            raise OutputPluginError(
                f"output {ep.name!r} is not available: {type(exc).__name__}: {exc}"
            ) from None
    return found


def write_outputs(out: Path, run: Any, args: argparse.Namespace | None) -> None:
    """Write the run data of ``run`` (a ScenarioRun) into ``out``, then every plug-in's output.

    ``args.messages`` asks for ``messages.parquet``; plug-ins read the flags they know
    (``args.no_animation`` ...).
    """
    if run.result is None:
        return
    from swarm_des.rundata import write_run_data  # pandas only when writing

    args = args if args is not None else argparse.Namespace()
    write_run_data(out, run.result, messages=bool(getattr(args, "messages", False)))
    for _name, write in output_plugins():
        write(Path(out), run, args)
