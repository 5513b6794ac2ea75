"""``swarm-des view RUN_DIR``: write the browser replay of a run folder and print its path."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.replay import replay_from_run
from swarm_des.scenario import Command

__all__ = ["ViewCommand"]


class ViewCommand(Command):
    """Write ``replay.html`` for a run folder written with ``--out``."""

    name = "view"
    help = "write the browser replay (replay.html) of a run folder and print its path"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("run_dir", type=Path, help="a folder written by run ... --out")
        parser.add_argument(
            "-o", "--output", type=Path, help="where to write (default RUN_DIR/replay.html)"
        )

    def run(self, args: argparse.Namespace) -> int:
        path = replay_from_run(args.run_dir, args.output)
        print(path.resolve())
        return 0
