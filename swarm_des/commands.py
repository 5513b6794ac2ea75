"""The kernel's own commands: ``swarm-des replay`` and ``swarm-des sweep``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from swarm_des.errors import ConfigError, DataFileError

__all__ = ["add_kernel_commands", "replay"]


def add_kernel_commands(sub: Any) -> None:
    """Add replay and sweep to the sub-command parsers of ``swarm-des``."""
    rp = sub.add_parser(
        "replay",
        help="re-run a run folder and check its trace digest",
        description="Re-run the run in RUN_DIR from its config.toml and compare trace digests "
        "(exit 0: same, 1: different).",
    )
    rp.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    rp.add_argument("--json", action="store_true", help="print the comparison as JSON")
    rp.set_defaults(kernel_command=_replay_command)
    from swarm_des.sweep_cli import add_sweep_parser

    add_sweep_parser(sub)


def replay(run_dir: str | Path) -> dict[str, Any]:
    """Re-run the folder's config; return recorded and replayed digests and whether they match.

    Raises
    ------
    DataFileError
        If the folder has no readable ``summary.json`` and ``config.toml``.
    """
    from swarm_des.config import load_toml
    from swarm_des.runner import execute, prepare

    folder = Path(run_dir)
    summary_path, config_path = folder / "summary.json", folder / "config.toml"
    for path in (summary_path, config_path):
        if not path.is_file():
            raise DataFileError(f"{path}: not found; is {folder} a run folder?")
    try:
        recorded = json.loads(summary_path.read_text(encoding="utf-8"))["header"]["digest"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise DataFileError(f"{summary_path}: no header digest ({exc})") from None
    _, tables = load_toml(config_path)
    scenario = tables.get("run", {}).get("scenario")
    if not isinstance(scenario, str):
        raise ConfigError(f"{config_path}: [run] scenario: is required; got {scenario!r}")
    outcome = execute(prepare(["run", scenario, "--config", str(config_path)]))
    return {
        "run_dir": str(folder),
        "scenario": scenario,
        "recorded": recorded,
        "replayed": outcome.digest,
        "matches": recorded == outcome.digest,
    }


def _replay_command(args: argparse.Namespace) -> int:
    got = replay(args.run_dir)
    if args.json:
        print(json.dumps(got, sort_keys=True))
    elif got["matches"]:
        print(f"digest matches: {got['replayed']}")
    else:
        print(f"digest differs: recorded {got['recorded']}, replayed {got['replayed']}")
    sys.stdout.flush()
    return 0 if got["matches"] else 1
