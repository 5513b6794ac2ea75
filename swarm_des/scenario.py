"""Plug-in points of the ``swarm-des`` command.

The kernel knows no protocol, so runnable scenarios and extra commands register as entry
points (``swarm_des.scenarios`` for ``swarm-des run NAME``, ``swarm_des.commands`` for
``swarm-des NAME``) and subclass :class:`Scenario` or :class:`Command`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_des.config import Crash, Partition, SwarmConfig, parse_crash, parse_partition
from swarm_des.errors import ConfigError
from swarm_des.trace import RunResult

__all__ = ["Command", "Scenario", "ScenarioEnv", "ScenarioRun"]


@dataclass
class ScenarioRun:
    """What a scenario hands back to the CLI.

    Attributes
    ----------
    summary : dict
        JSON-ready summary (printed, and written as ``summary.json`` with ``--out``).
    config : SwarmConfig or None
        Written as ``config.toml`` with ``--out``.
    result : RunResult or None
        Its trace is written as ``trace.jsonl`` with ``--out``.
    write_artifacts : callable or None
        ``write_artifacts(out_dir)`` writes pictures and the like.
    extra_config : dict
        The scenario's own record of its settings (shown in the ``summary.json`` header;
        ``config.toml`` holds the scenario's flags, read back by ``--config``).
    params : dataclass or None
        The protocol's parameter record (all fields, defaults included), for the header.
    """

    summary: dict[str, Any]
    config: SwarmConfig | None = None
    result: RunResult | None = None
    write_artifacts: Callable[[Path], None] | None = None
    extra_config: dict[str, Any] = field(default_factory=dict)
    params: Any = None


class ScenarioEnv:
    """The common flags of ``swarm-des run``, turned into configs for a scenario.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed command line.
    file_tables : dict
        The tables of ``--config FILE.toml`` as written (``[swarm]``, ``[protocol]`` ...),
        already validated by :func:`swarm_des.config.load_toml`.
    progress : callable or None
        Progress reporter for :meth:`Simulation.run`.
    """

    def __init__(
        self,
        args: argparse.Namespace,
        file_tables: Mapping[str, Any],
        progress: Callable[[float, float], None] | None,
    ) -> None:
        self.args = args
        self.seed: int = args.seed
        self.out: Path | None = args.out
        self.json: bool = args.json
        self.file_tables = dict(file_tables)
        self.progress = progress

    def swarm_config(self, **defaults: Any) -> SwarmConfig:
        """Build the run's config: scenario defaults < ``--config`` file < command flags."""
        merged: dict[str, Any] = {}
        for key, value in defaults.items():
            merged[key] = _fields(value) if key in ("radio", "faults") else value
        for key, value in self.file_tables.get("swarm", {}).items():
            if key in ("radio", "faults") and isinstance(value, Mapping):
                merged[key] = {**merged.get(key, {}), **value}
            else:
                merged[key] = value
        a = self.args
        for flag, key in (("robots", "robots"), ("period", "control_period")):
            if getattr(a, flag, None) is not None:
                merged[key] = getattr(a, flag)
        radio = dict(merged.get("radio", {}))
        radio.update(
            {
                k: getattr(a, k)
                for k in ("latency", "loss", "duplication")
                if getattr(a, k, None) is not None
            }
        )
        merged["radio"] = radio
        faults = dict(merged.get("faults", {}))
        faults["crashes"] = [
            _fields(c) if isinstance(c, Crash) else c for c in faults.get("crashes", ())
        ]
        faults["crashes"] += [_fields(_parse_crash(s)) for s in getattr(a, "crash", None) or ()]
        faults["partitions"] = [
            _fields(p) if isinstance(p, Partition) else p for p in faults.get("partitions", ())
        ]
        faults["partitions"] += [
            _fields(_parse_partition(s)) for s in getattr(a, "partition", None) or ()
        ]
        merged["faults"] = faults
        if "robots" not in merged:
            raise ConfigError("--robots: is required for this scenario")
        return SwarmConfig.from_dict(merged, source="command line")

    def table(self, name: str) -> dict[str, Any]:
        """A table of the ``--config`` file other than ``[swarm]`` (empty if absent)."""
        return dict(self.file_tables.get(name, {}))


def _fields(record: Any) -> dict[str, Any]:
    return {k: getattr(record, k) for k in record.__dataclass_fields__}


_parse_crash = parse_crash  # the parsers live with the records they build
_parse_partition = parse_partition


class Scenario:
    """A runnable scenario: ``swarm-des run NAME``.

    Subclasses set :attr:`name` and :attr:`help`, add their own flags in
    :meth:`add_arguments`, and run in :meth:`run`.
    """

    name: str = ""
    help: str = ""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add scenario-specific flags (the common ones are already there)."""

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        """Run and return the summary."""
        raise NotImplementedError(f"scenario {self.name!r} does not implement run()")


class Command:
    """A top-level command: ``swarm-des NAME ...``."""

    name: str = ""
    help: str = ""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add the command's flags and sub-commands."""

    def run(self, args: argparse.Namespace) -> int:
        """Run; return the exit code."""
        raise NotImplementedError(f"command {self.name!r} does not implement run()")
