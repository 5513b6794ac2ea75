"""``swarm-des replay-schedule FILE``: replay a saved message schedule exactly.

The file (:func:`swarm_des.schedule.save_schedule`) holds the perturbed copies and a
``run`` table naming everything else the run needs:

* ``config``: a :meth:`SwarmConfig.to_dict`; ``seed``; ``positions`` (optional);
  ``until`` (simulated seconds, default 600);
* ``factory``: ``"module:function"``, called as ``function(robot_id, **factory_args)``
  for every robot, or ``protocol``: ``"module:Class"``, built as ``Class(**factory_args)``;
* ``check`` (optional): ``"module:function"``, called as ``function(sim, result)`` after
  the run; it returns a failure message or None.

The command prints the schedule as applied, the run's stop reason, simulated time, message
count and trace digest, and the check's verdict. Exit code 0 when the check passes (or
there is none), 1 when it reports a failure, 2 on bad input.
"""

from __future__ import annotations

import argparse
import importlib
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.scenario import Command
from swarm_des.schedule import Schedule, format_schedule, load_schedule
from swarm_des.simulation import Simulation
from swarm_des.trace import RunResult

__all__ = ["ReplayScheduleCommand", "replay"]


def _load(ref: Any, what: str, path: Path) -> Any:
    if not isinstance(ref, str) or ":" not in ref:
        raise ConfigError(f"{path}: run.{what}: must be 'module:name'; got {ref!r}")
    module, _, name = ref.partition(":")
    try:
        obj: Any = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"{path}: run.{what}: cannot load {ref!r}: {exc}") from None
    if not callable(obj):
        raise ConfigError(f"{path}: run.{what}: {ref!r} is not callable")
    return obj


def _factory(run: Mapping[str, Any], path: Path) -> Callable[[int], Any]:
    args = run.get("factory_args", {})
    if not isinstance(args, dict):
        raise ConfigError(f"{path}: run.factory_args: must be a table; got {args!r}")
    if "factory" in run:
        fn = _load(run["factory"], "factory", path)
        return lambda i: fn(i, **args)
    if "protocol" in run:
        cls = _load(run["protocol"], "protocol", path)
        return lambda i: cls(**args)
    raise ConfigError(f"{path}: run: needs 'factory' or 'protocol' to build the robots")


def replay(
    schedule: Schedule, path: Path | str = "<schedule>"
) -> tuple[Simulation, RunResult, str | None]:
    """Replay ``schedule`` from its ``run`` table; return the simulation, its result and
    the failure message of the table's ``check`` (None if it held or there is none)."""
    where = Path(path)
    run = schedule.run
    if "config" not in run:
        raise ConfigError(f"{where}: run.config: missing (the swarm config of the run)")
    config = SwarmConfig.from_dict(run["config"], source=f"{where}: run.config")
    until = run.get("until", 600.0)
    if isinstance(until, bool) or not isinstance(until, int | float) or until < 0:
        raise ConfigError(f"{where}: run.until: must be a number >= 0; got {until!r}")
    sim = Simulation(
        config,
        _factory(run, where),
        seed=run.get("seed", 0),
        positions=run.get("positions"),
        schedule=schedule,
    )
    result = sim.run(until=float(until))
    failure = None
    if "check" in run:
        failure = _load(run["check"], "check", where)(sim, result)
    return sim, result, failure


class ReplayScheduleCommand(Command):
    """``swarm-des replay-schedule FILE [--json]``."""

    name = "replay-schedule"
    help = "replay a saved message schedule (lost, delayed, duplicated copies) exactly"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("file", type=Path, help="schedule file (JSON)")
        parser.add_argument("--json", action="store_true", help="print one JSON summary")

    def run(self, args: argparse.Namespace) -> int:
        schedule = load_schedule(args.file)
        sim, result, failure = replay(schedule, args.file)
        applied = sim.radio.schedule.applied  # type: ignore[union-attr]
        summary = {
            "file": str(args.file),
            "perturbed": len(applied),
            "stop_reason": result.stop_reason,
            "sim_time": result.sim_time,
            "messages_sent": result.metrics["messages_sent"],
            "digest": result.digest(),
            "failure": failure,
        }
        if args.json:
            print(json.dumps(summary, sort_keys=True))
        else:
            print(format_schedule(applied))
            for key in ("stop_reason", "sim_time", "messages_sent", "digest"):
                print(f"{key}: {summary[key]}")
            print(
                "failure: " + failure
                if failure
                else "check: passed"
                if "check" in schedule.run
                else "check: none given"
            )
        return 1 if failure else 0
