"""One run of a scenario from command-line words: the path the CLI, the facade and sweeps share.

Settings come from three places, in rising priority: the scenario's defaults, the
``--config`` file (tables ``[run]``, ``[swarm]``, ``[protocol]``) and the flags. The
``[protocol]`` table holds the scenario's own flags by their names (``decisions = 2``,
``seed_fraction = 0.1``), so it is read back and written out the same way for every
scenario; a key that is no flag of the scenario is refused with one line naming file,
table and key.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import tomli_w

import swarm_des
from swarm_des.config import count_flag, load_toml
from swarm_des.errors import ConfigError, SwarmDESError
from swarm_des.outputs import RunFolder, tidy
from swarm_des.provenance import file_sha256, header
from swarm_des.run_outputs import write_outputs
from swarm_des.scenario import Command, Scenario, ScenarioEnv, ScenarioRun
from swarm_des.simulation import logging_messages
from swarm_des.trace import JsonlWriter, atomic_write_text, trace_lines

__all__ = ["Registry", "RunOutcome", "UsageError", "execute", "prepare", "registry"]

INPUTS = "inputs"
"""Sub-folder of a run folder holding copies of the input files (networks, shapes)."""


class UsageError(SwarmDESError):
    """Bad command-line words (argparse's errors, raised instead of exiting)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


class _Unavailable(Scenario, Command):
    """Stands in for a plug-in whose module failed to import; running it says why."""

    def __init__(self, name: str, exc: BaseException) -> None:
        self.name = name
        self.help = f"(unavailable: {type(exc).__name__})"
        self._why = f"{type(exc).__name__}: {exc}"

    def run(self, *_args: Any) -> Any:
        raise ConfigError(f"{self.name!r} is not available: {self._why}")


def _registered(group: str) -> dict[str, Any]:
    return {ep.name: ep for ep in sorted(entry_points(group=group), key=lambda e: e.name)}


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder; got an empty path")
    return Path(text)


def common_flags(p: argparse.ArgumentParser) -> None:
    """The flags every scenario has."""
    g = p.add_argument_group("common")
    g.add_argument("--seed", type=int, default=None, help="root seed (default 0)")
    g.add_argument("--robots", type=count_flag, help="number of robots")
    g.add_argument("--config", type=Path, help="TOML file; flags override it")
    g.add_argument(
        "--out", type=_folder, help="write summary, config and trace to this folder (atomic)"
    )
    g.add_argument("--force", action="store_true", help="replace a non-empty --out folder")
    g.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    g.add_argument("--quiet", action="store_true", help="no progress on stderr")
    g.add_argument("--messages", action="store_true", help="with --out: messages.parquet")
    g.add_argument("--no-animation", action="store_true", help="with --out: no animation")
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


@dataclass
class Registry:
    """Every installed scenario and command, with the parser of ``swarm-des``."""

    parser: argparse.ArgumentParser
    run_sub: Any
    scenarios: dict[str, Scenario]
    own_actions: dict[str, list[argparse.Action]]
    common_actions: dict[str, list[argparse.Action]]
    commands: dict[str, Command]
    sub: Any = None


def build_registry(
    extra: Callable[[Any], None] | None = None,
    *,
    only: str | None = None,
    commands: bool = True,
) -> Registry:
    """Build the parser with the registered scenarios and commands.

    Parameters
    ----------
    extra : callable, optional
        ``extra(subparsers)`` adds the kernel's own commands (replay, sweep).
    only : str, optional
        Load only this scenario's module (a run needs no other; imports cost seconds).
    commands : bool
        Load the registered commands too.
    """
    parser = _Parser(
        prog="swarm-des", description="Simulate self-organising robot swarms.", allow_abbrev=False
    )
    parser.add_argument("--version", action="version", version=swarm_des.__version__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a scenario", description="Run a scenario.")
    run_sub = run.add_subparsers(dest="scenario", required=True, parser_class=_Parser)
    scenarios: dict[str, Scenario] = {}
    own: dict[str, list[argparse.Action]] = {}
    common: dict[str, list[argparse.Action]] = {}
    for name, ep in _registered("swarm_des.scenarios").items():
        if only is not None and name != only:
            continue
        try:
            scenario = ep.load()()
        except Exception as exc:  # one broken plug-in must not take the others down
            scenario = _Unavailable(name, exc)
        sp = run_sub.add_parser(
            name, help=scenario.help, description=scenario.help, allow_abbrev=False
        )
        common_flags(sp)
        before = list(sp._actions)
        scenario.add_arguments(sp)
        common[name] = [a for a in before if a.dest != "help"]
        own[name] = [a for a in sp._actions if a not in before]
        scenarios[name] = scenario
    found: dict[str, Command] = {}
    for name, ep in _registered("swarm_des.commands").items() if commands else ():
        try:
            command: Command = ep.load()()
        except Exception as exc:
            command = _Unavailable(name, exc)  # type: ignore[assignment]
        cp = sub.add_parser(name, help=command.help, description=command.help)
        command.add_arguments(cp)
        found[name] = command
    if extra is not None:
        extra(sub)
    return Registry(parser, run_sub, scenarios, own, common, found, sub)


@functools.cache
def registry(scenario: str | None = None) -> Registry:
    """The parser of ``run SCENARIO`` (or of every scenario), built once per process.

    Sweeps call :func:`prepare` once per run; only the scenario's own module is loaded.
    """
    if scenario is not None and scenario not in _registered("swarm_des.scenarios"):
        scenario = None  # let the full parser say "invalid choice"
    return build_registry(only=scenario, commands=False)


# ---- settings -------------------------------------------------------------------------------


def settings_argv(scenario: str, settings: Mapping[str, Any]) -> list[str]:
    """Command-line words of ``swarm-des run SCENARIO`` for keyword ``settings``.

    ``loss=0.1`` gives ``--loss 0.1``, ``moving=True`` gives ``--moving`` (False: nothing),
    a list gives the flag once per item, None leaves the flag out.

    Examples
    --------
    >>> settings_argv("gossip", {"robots": 20, "moving": True, "crash": ["1@2", "3@4"]})
    ['run', 'gossip', '--robots', '20', '--moving', '--crash', '1@2', '--crash', '3@4']
    """
    argv = ["run", scenario]
    for key, value in settings.items():
        flag = "--" + key.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            argv.append(flag)
        elif isinstance(value, list | tuple):
            for item in value:
                argv += [flag, _word(item)]
        else:
            argv += [flag, _word(value)]
    return argv


def _word(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _given(argv: Sequence[str], action: argparse.Action) -> bool:
    """Whether the flag of ``action`` appears in ``argv`` (abbreviations are off)."""
    for word in argv:
        if word == "--":
            break
        for opt in action.option_strings:
            if word == opt or word.startswith(opt + "="):
                return True
    return False


def _check_value(source: str, action: argparse.Action, key: str, value: Any) -> Any:
    """A ``[protocol]`` value checked (and converted) as the flag's own parser would."""

    def bad(rule: str) -> ConfigError:
        return ConfigError(f"{source}: [protocol] {key}: must be {rule}; got {value!r}")

    if action.nargs == 0:  # store_true / store_false
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    kind = action.type
    items = value if isinstance(action, argparse._AppendAction) else [value]
    if isinstance(action, argparse._AppendAction) and not isinstance(value, list):
        raise bad("a list")
    out = []
    for item in items:
        if kind is int:
            if isinstance(item, bool) or not isinstance(item, int):
                raise bad("an integer")
        elif kind is float:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise bad("a number")
            item = float(item)
        else:
            if getattr(kind, "from_number", False) and type(item) in (int, float):
                item = repr(item)  # a checked number flag (config.count_flag ...): its text
            if not isinstance(item, str):
                raise bad("a string")
            if kind is not None and kind is not str:
                try:
                    item = kind(item)
                except (TypeError, ValueError, argparse.ArgumentTypeError) as exc:
                    raise bad(str(exc) or "valid") from None
        if action.choices is not None and item not in action.choices:
            raise bad("one of " + ", ".join(map(str, action.choices)))
        out.append(item)
    return out if isinstance(action, argparse._AppendAction) else out[0]


def _resolve_inputs(value: Any, base: Path) -> Any:
    """Paths ``inputs/...`` written by a run folder, made relative to its config file."""
    if not isinstance(value, str) or INPUTS + "/" not in value:
        return value
    parts = [
        str(base / p) if p.startswith(INPUTS + "/") and (base / p).is_file() else p
        for p in value.split(",")
    ]
    return ",".join(parts)


@dataclass
class Prepared:
    """A parsed ``swarm-des run`` command with its config file applied."""

    name: str
    scenario: Scenario
    args: argparse.Namespace
    tables: dict[str, Any]
    own: list[argparse.Action]


def prepare(argv: Sequence[str], reg: Registry | None = None) -> Prepared:
    """Parse ``run SCENARIO ...`` words and apply ``--config``: flags win over the file."""
    argv = list(argv)
    if reg is None:
        reg = registry(argv[1] if len(argv) > 1 and argv[0] == "run" else None)
    args = reg.parser.parse_args(argv)
    if args.command != "run":
        raise UsageError(f"expected 'run SCENARIO ...'; got {' '.join(argv[:2])!r}")
    name = args.scenario
    own = reg.own_actions[name]
    tables: dict[str, Any] = {}
    if args.config is not None:
        _, tables = load_toml(args.config, tables=("run", "swarm", "protocol"))
        source = str(args.config)
        run_table = tables.get("run", {})
        for key in sorted(set(run_table) - {"scenario", "seed"}):
            raise ConfigError(
                f"{source}: [run] has unknown key {key!r}; known keys: scenario, seed"
            )
        if run_table.get("scenario", name) != name:
            raise ConfigError(
                f"{source}: [run] scenario is {run_table['scenario']!r}, not {name!r}"
            )
        if args.seed is None and "seed" in run_table:
            seed = run_table["seed"]
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise ConfigError(f"{source}: [run] seed: must be an integer; got {seed!r}")
            args.seed = seed
        by_dest = {a.dest: a for a in own}
        base = Path(args.config).parent
        for key, value in tables.get("protocol", {}).items():
            action = by_dest.get(key)
            if action is None:
                known = ", ".join(sorted(by_dest)) or "none"
                raise ConfigError(
                    f"{source}: [protocol] has unknown key {key!r}; known keys: {known}"
                )
            if not _given(argv, action):
                setattr(args, key, _check_value(source, action, key, _resolve_inputs(value, base)))
        swarm = tables.get("swarm", {})
        if args.robots is None and "robots" in swarm:
            args.robots = swarm["robots"]  # one source of truth: the scenario sees it too
    if args.seed is None:
        args.seed = 0
    if args.seed < 0:
        raise ConfigError(f"--seed: must be >= 0; got {args.seed}")
    until = getattr(args, "until", None)
    stall = getattr(args, "stall", None)  # the scenarios with a stall detector have --stall
    if stall is not None and not (math.isfinite(stall) and stall > 0):
        raise ConfigError(f"--stall: must be a finite time > 0; got {stall!r}")
    if until is not None and not (until > 0 and (math.isfinite(until) or stall is not None)):
        rule = (
            "a time > 0 (inf: the stall detector ends the run)"
            if stall
            else "a finite time > 0 (every run ends)"
        )
        raise ConfigError(f"--until: must be {rule}; got {until!r}")
    return Prepared(name, reg.scenarios[name], args, tables, own)


# ---- one run --------------------------------------------------------------------------------


@dataclass
class RunOutcome:
    """A finished run: what it printed, what it would write, and the raw result.

    Attributes
    ----------
    summary : dict
        The scenario's summary with the trace digest, floats rounded (see
        :mod:`swarm_des.outputs`).
    header : dict
        The header of ``summary.json``: versions, scenario, seed, resolved config,
        inputs by name or hash, digest, git commit.
    config_doc : dict
        The tables of ``config.toml``.
    run : ScenarioRun
        What the scenario returned (its ``result`` holds the trace).
    """

    scenario: str
    seed: int
    summary: dict[str, Any]
    header: dict[str, Any]
    config_doc: dict[str, Any]
    run: ScenarioRun
    inputs: dict[str, Path] = field(default_factory=dict)

    @property
    def digest(self) -> str | None:
        """SHA-256 of the run's trace."""
        return self.header["digest"]


def _protocol_table(p: Prepared) -> tuple[dict[str, Any], dict[str, Path], dict[str, Any]]:
    """The scenario's flags as written to ``[protocol]``, input files by hash."""
    table: dict[str, Any] = {}
    copies: dict[str, Path] = {}
    inputs: dict[str, Any] = {}
    for action in p.own:
        value = getattr(p.args, action.dest, None)
        if value is None:
            continue
        if isinstance(value, Path):
            value = str(value)
        if isinstance(value, str):
            parts = []
            for part in value.split(","):
                path = Path(part)
                if path.is_file():
                    digest = file_sha256(path)
                    local = f"{INPUTS}/{digest[:12]}-{path.name}"
                    copies[local] = path
                    inputs[action.dest if "," not in value else f"{action.dest}:{path.name}"] = {
                        "file": path.name,
                        "sha256": digest,
                    }
                    part = local
                parts.append(part)
            value = ",".join(parts)
        table[action.dest] = tidy(value, None)
    return table, copies, inputs


def execute(
    p: Prepared,
    *,
    progress: Callable[[float, float], None] | None = None,
    folder: RunFolder | None = None,
) -> RunOutcome:
    """Run a prepared command; write its folder into ``folder`` (committed by the caller)."""
    env = ScenarioEnv(p.args, p.tables, progress)
    start = time.perf_counter()
    with logging_messages(bool(p.args.messages and p.args.out is not None)):
        run = p.scenario.run(p.args, env)
    run.summary.setdefault("wall_s", time.perf_counter() - start)
    digest = run.result.digest() if run.result is not None else None
    protocol, copies, inputs = _protocol_table(p)
    for key, value in protocol.items():
        if isinstance(value, str) and value not in inputs and key in ("network", "shape"):
            inputs.setdefault(key, {"shipped": value})
    swarm = run.config.to_dict() if run.config is not None else {}
    doc = {"run": {"scenario": p.name, "seed": p.args.seed}, "swarm": tidy(swarm, None)}
    if protocol:
        doc["protocol"] = protocol
    resolved: dict[str, Any] = {"swarm": doc["swarm"], "protocol": protocol}
    record = run.extra_config.get("protocol") if run.extra_config else None
    if record:
        resolved["scenario_record"] = tidy(record, None)
    if dataclasses.is_dataclass(run.params):
        resolved["protocol_params"] = tidy(dataclasses.asdict(run.params), None)
    head = header(scenario=p.name, seed=p.args.seed, config=resolved, inputs=inputs, digest=digest)
    summary = tidy({**run.summary, "digest": digest})
    outcome = RunOutcome(p.name, p.args.seed, summary, head, doc, run, copies)
    if folder is not None:
        write_folder(folder.tmp, outcome, p.args)
    return outcome


def summary_document(outcome: RunOutcome) -> dict[str, Any]:
    """``summary.json``: the header first, then the scenario's summary."""
    return {"header": outcome.header, **outcome.summary}


def write_folder(out: Path, outcome: RunOutcome, args: argparse.Namespace | None = None) -> None:
    """Write summary, config, trace, input copies and artefacts into ``out``.

    ``args`` (the parsed flags) asks for the message log and animation or not.
    """
    import json

    run = outcome.run
    for local, src in outcome.inputs.items():
        (out / local).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, out / local)
    atomic_write_text(out / "config.toml", tomli_w.dumps(outcome.config_doc))
    if run.result is not None:
        with JsonlWriter(out / "trace.jsonl") as writer:
            for line in trace_lines(run.result.trace, run.result.snapshots):
                writer.write_line(line)
    if run.write_artifacts is not None:
        run.write_artifacts(out)
    write_outputs(out, run, args)  # run data tables, then the output plug-ins
    # the summary last: a folder with summary.json has everything else
    text = json.dumps(summary_document(outcome), indent=2, allow_nan=False) + "\n"
    atomic_write_text(out / "summary.json", text)
