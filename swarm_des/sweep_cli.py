"""``swarm-des sweep SCENARIO``: factors from flags or a study file, on a pool or on Dask."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from swarm_des.errors import ConfigError

__all__ = ["add_sweep_parser", "sweep_command"]


def add_sweep_parser(sub: Any) -> None:
    """Add ``sweep`` to the sub-command parsers of ``swarm-des``."""
    sp = sub.add_parser(
        "sweep",
        help="many runs of a scenario over factors and seeds into one table",
        description="Run SCENARIO for every combination of the --grid factors (or of a "
        "study file) and every seed; write OUT/results.parquet and OUT/results.csv, one "
        "row per run. Rerunning the same command skips finished runs. Any other flag "
        "(--network 100-1, --decisions 2 ...) is a fixed setting of every run, as in "
        "'swarm-des run SCENARIO'.",
    )
    sp.add_argument("scenario", nargs="?", help="scenario name (or give --study)")
    sp.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2",
        help="a factor and its values (repeatable; crossed); '|' separates values that "
        "contain commas, e.g. latency=uniform:0.005,0.02|exp:0.05",
    )
    sp.add_argument("--study", type=Path, help="a study file (TOML): scenario, seeds, grid ...")
    sp.add_argument("--seeds", type=int, help="seeds per combination (default 1, or the study's)")
    sp.add_argument("--first-seed", type=int, default=None, help="the first seed (default 0)")
    sp.add_argument("--out", type=Path, required=True, help="sweep folder (resumable)")
    ex = sp.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, help="process-pool size (default: the cores)")
    ex.add_argument("--scheduler", help="address of a Dask distributed scheduler")
    ex.add_argument("--dask-local", type=int, metavar="N", help="start a local Dask cluster")
    sp.add_argument("--batch", type=int, default=1, help="runs per task (default 1)")
    sp.add_argument("--json", action="store_true", help="no progress; print a JSON summary")
    sp.add_argument("--quiet", action="store_true", help="no progress on stderr")
    sp.set_defaults(kernel_command=sweep_command)


def _settings(words: list[str]) -> dict[str, Any]:
    """Fixed settings from the words argparse did not know: ``--network 100-1 --moving``."""
    out: dict[str, Any] = {}
    i = 0
    while i < len(words):
        word = words[i]
        if not word.startswith("--") or word == "--":
            raise ConfigError(f"sweep: unexpected argument {word!r}")
        name, eq, value = word[2:].partition("=")
        key = name.replace("-", "_")
        if eq:
            val: Any = value
        elif i + 1 < len(words) and not words[i + 1].startswith("--"):
            val = words[i + 1]
            i += 1
        else:
            val = True
        if key in out:
            prev = out[key]
            out[key] = (prev if isinstance(prev, list) else [prev]) + [val]
        else:
            out[key] = val
        i += 1
    return out


def sweep_command(args: argparse.Namespace) -> int:
    """Run ``swarm-des sweep``; exit 0 if every run succeeded, 1 if some failed."""
    from swarm_des.experiment import (
        close_client,
        dask_client,
        parse_grid,
        plan,
        read_study,
        run_sweep,
    )

    extra = getattr(args, "unknown_words", [])
    study: dict[str, Any] = read_study(args.study) if args.study is not None else {}
    scenario = args.scenario or study.get("scenario")
    if scenario is None:
        raise ConfigError("sweep: name a scenario or give --study FILE")
    if study and study["scenario"] != scenario:
        raise ConfigError(f"--study: its scenario is {study['scenario']!r}, not {scenario!r}")
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group="swarm_des.scenarios")}
    if scenario not in names:
        known = ", ".join(sorted(names))
        raise ConfigError(f"sweep: unknown scenario {scenario!r}; known: {known}")
    grid = {**study.get("grid", {}), **parse_grid(args.grid)}
    seeds = args.seeds if args.seeds is not None else study.get("seeds", 1)
    first = args.first_seed if args.first_seed is not None else study.get("first_seed", 0)
    for name, value in (("--workers", args.workers), ("--dask-local", args.dask_local)):
        if value is not None and value < 1:
            raise ConfigError(f"{name}: must be >= 1; got {value}")
    if isinstance(seeds, int) and seeds < 1:
        raise ConfigError(f"--seeds: must be >= 1; got {seeds}")
    settings = {**study.get("settings", {}), **_settings(extra)}
    runs = plan(
        scenario,
        grid=grid,
        zipped=study.get("zip"),
        points=study.get("points", ()),
        seeds=seeds,
        first_seed=first,
        settings=settings,
    )
    _check_first(runs[0])
    client = None
    if args.scheduler is not None or args.dask_local is not None:
        client = dask_client(scheduler=args.scheduler, local_workers=args.dask_local)
    try:
        records = run_sweep(
            runs,
            args.out,
            workers=args.workers,
            client=client,
            batch=args.batch,
            quiet=args.quiet or args.json,
        )
    finally:
        if client is not None:
            close_client(client)
    failed = [r for r in records if r["status"] != "ok"]
    info = {
        "runs": len(records),
        "failed": len(failed),
        "out": str(args.out),
        "results": [str(args.out / "results.parquet"), str(args.out / "results.csv")],
    }
    if args.json:
        print(json.dumps(info, sort_keys=True))
    else:
        print(f"{len(records)} runs, {len(failed)} failed; table in {args.out}/results.parquet")
        for r in failed[:5]:
            print(f"  {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def _check_first(run: Any) -> None:
    """Refuse a misspelled setting before hundreds of runs fail on it."""
    from swarm_des.runner import prepare, settings_argv

    prepare(settings_argv(run.scenario, {**run.settings, "seed": run.seed}))
