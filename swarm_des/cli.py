"""The ``swarm-des`` command.

``swarm-des run NAME [flags]`` runs a registered scenario; other commands (``network`` ...)
are registered the same way. Scenarios and commands come from entry points, so the kernel
imports no protocol. Every error is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import swarm_des
from swarm_des.config import load_toml, save_toml
from swarm_des.errors import SwarmDESError
from swarm_des.scenario import Command, Scenario, ScenarioEnv, ScenarioRun
from swarm_des.trace import JsonlWriter, atomic_write_text, trace_lines

__all__ = ["main"]


class CliError(SwarmDESError):
    """A usage error found after parsing."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, as every other error
        self.exit(2, f"swarm-des: error: {message}\n")


class _Unavailable(Scenario, Command):
    """Stands in for a plug-in whose module failed to import; running it says why."""

    def __init__(self, name: str, exc: BaseException) -> None:
        self.name = name
        self.help = f"(unavailable: {type(exc).__name__})"
        self._why = f"{type(exc).__name__}: {exc}"

    def run(self, *_args: Any) -> Any:
        raise CliError(f"{self.name!r} is not available: {self._why}")


def _registered(group: str) -> dict[str, Any]:
    return {ep.name: ep for ep in sorted(entry_points(group=group), key=lambda e: e.name)}


def _common_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("common")
    g.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    g.add_argument("--robots", type=int, help="number of robots")
    g.add_argument("--config", type=Path, help="TOML file; flags override it")
    g.add_argument("--out", type=Path, help="write summary, config and trace to this folder")
    g.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    g.add_argument("--quiet", action="store_true", help="no progress on stderr")
    g.add_argument("--period", type=float, help="control period in seconds")
    r = p.add_argument_group("radio and faults")
    r.add_argument("--latency", help="const:x | uniform:a,b | exp:mean | lognormal:mu,sigma")
    r.add_argument("--loss", type=float, help="message loss probability")
    r.add_argument("--duplication", type=float, help="message duplication probability")
    r.add_argument("--crash", action="append", metavar="ID@T", help="crash robot ID at time T")
    r.add_argument(
        "--partition",
        action="append",
        metavar="IDS@T0:T1",
        help="cut robots IDS off from the rest during [T0, T1)",
    )


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Any], dict[str, Any]]:
    """The argument parser with every registered scenario and command."""
    parser = _Parser(prog="swarm-des", description="Simulate self-organising robot swarms.")
    parser.add_argument("--version", action="version", version=swarm_des.__version__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a scenario", description="Run a scenario.")
    run_sub = run.add_subparsers(dest="scenario", required=True, parser_class=_Parser)
    scenarios = {}
    for name, ep in _registered("swarm_des.scenarios").items():
        try:
            scenario = ep.load()()
        except Exception as exc:  # one broken plug-in must not take the others down
            scenario = _Unavailable(name, exc)
        sp = run_sub.add_parser(name, help=scenario.help, description=scenario.help)
        _common_flags(sp)
        scenario.add_arguments(sp)
        scenarios[name] = scenario
    commands = {}
    for name, ep in _registered("swarm_des.commands").items():
        try:
            command: Command = ep.load()()
        except Exception as exc:
            command = _Unavailable(name, exc)  # type: ignore[assignment]
        cp = sub.add_parser(name, help=command.help, description=command.help)
        command.add_arguments(cp)
        commands[name] = command
    return parser, scenarios, commands


def _progress(quiet: bool) -> Any:
    if quiet:
        return None
    tty = sys.stderr.isatty()

    def report(sim_time: float, wall_s: float) -> None:
        if wall_s < 2.0:
            return  # only runs that take more than a couple of seconds report
        end = "\r" if tty else "\n"
        sys.stderr.write(f"[swarm-des] sim t={sim_time:9.2f} s  wall {wall_s:6.1f} s{end}")
        sys.stderr.flush()

    return report


def _write_out(out: Path, run: ScenarioRun) -> None:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out / "summary.json", json.dumps(run.summary, indent=2, sort_keys=True) + "\n"
    )
    if run.config is not None:
        save_toml(out / "config.toml", run.config, run.extra_config)
    if run.result is not None:
        with JsonlWriter(out / "trace.jsonl") as writer:
            for line in trace_lines(run.result.trace, run.result.snapshots):
                writer.write_line(line)
    if run.write_artifacts is not None:
        run.write_artifacts(out)


def _print_summary(summary: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary, sort_keys=True))
        return
    width = max((len(k) for k in summary), default=0)
    for key, value in summary.items():
        if isinstance(value, dict | list):
            value = json.dumps(value)
        print(f"{key:<{width}}  {value}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``swarm-des``; returns the exit code."""
    parser, scenarios, commands = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            return _run(args, scenarios[args.scenario])
        return commands[args.command].run(args)
    except SwarmDESError as exc:
        print(f"swarm-des: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("swarm-des: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace, scenario: Scenario) -> int:
    if args.seed < 0:
        raise CliError(f"--seed: must be >= 0; got {args.seed}")
    tables: dict[str, Any] = {}
    if args.config is not None:
        _, tables = load_toml(args.config)
    env = ScenarioEnv(args, tables, _progress(args.quiet))
    start = time.perf_counter()
    run = scenario.run(args, env)
    run.summary.setdefault("wall_s", round(time.perf_counter() - start, 6))
    if env.progress is not None and sys.stderr.isatty():
        sys.stderr.write("\n")
    if args.out is not None:
        _write_out(args.out, run)
    _print_summary(run.summary, args.json)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
