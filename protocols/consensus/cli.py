"""``swarm-des run consensus``: collective decision making on a fixed network."""

from __future__ import annotations

import argparse
from pathlib import Path

from protocols.consensus.protocol import ConsensusParams
from protocols.consensus.run import STALL_SECONDS, ConsensusMetrics, run_consensus_sim
from swarm_des.errors import ConfigError
from swarm_des.fixed_network import network_arguments, network_config, protocol_table
from swarm_des.outputs import tidy
from swarm_des.scenario import Scenario, ScenarioEnv, ScenarioRun
from swarm_des.trace import atomic_write_text

__all__ = ["ConsensusScenario"]


def _metrics_csv(metrics: ConsensusMetrics) -> str:
    rows = ["time,groups,entropy_sum,agreeing"]
    for t, g, h, a in zip(
        metrics.times, metrics.groups, metrics.entropy_sum, metrics.agreeing, strict=True
    ):
        rows.append(",".join(str(tidy(v)) for v in (t, g, h, a)))  # one rounding everywhere
    return "\n".join(rows) + "\n"


class ConsensusScenario(Scenario):
    """Collective decision making on a fixed network (free-running or round-synchronised)."""

    name = "consensus"
    help = "probabilistic collective decision making on a fixed network"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        network_arguments(parser)
        parser.add_argument("--decisions", type=int, default=30, help="options d (default 30)")
        parser.add_argument(
            "--mode",
            choices=("async", "rounds"),
            default="async",
            help="async: free-running (Mode B, default); rounds: round-synchronised (Mode A)",
        )
        parser.add_argument(
            "--no-tie-break", action="store_true", help="no deterministic group-weight tie-break"
        )
        parser.add_argument(
            "--forced",
            action="append",
            default=[],
            metavar="IDS:OPTION",
            help="forced robots, as in the reference's experiment: their raw uniform for OPTION "
            "is set to 1 before normalisation, e.g. 22,34,36:0 (repeatable)",
        )
        parser.add_argument(
            "--stubborn",
            action="append",
            default=[],
            metavar="IDS:OPTION[@K]",
            help="stubborn robots, as in the reference: after K updates (rounds in --mode rounds; "
            "default 5) they set OPTION to 1 and never update again, e.g. 8,9,20:1@5",
        )
        parser.add_argument(
            "--leader",
            choices=("lowest-id", "senior"),
            default="lowest-id",
            help="who leads a group's size tree (async): the lowest id (default) or the "
            "member that changed its decision least often; under both, stubborn robots "
            "lead first",
        )

        parser.add_argument(
            "--stall",
            type=float,
            default=STALL_SECONDS,
            metavar="SECONDS",
            help="async: end a run as stop_reason 'stalled' after this many simulated seconds "
            "without a new record of agreement or commits (the robots' time-outs come on top; "
            f"default {STALL_SECONDS:g}); with it --until inf is accepted",
        )

    def run(self, args: argparse.Namespace, env: ScenarioEnv) -> ScenarioRun:
        if args.decisions < 2:
            raise ConfigError(f"--decisions: must be >= 2; got {args.decisions}")
        if args.mode == "rounds" and args.until == float("inf"):
            raise ConfigError("--until: must be finite with --mode rounds (no stall detector)")
        placement, cfg = network_config(args, env)
        forced = _robot_options("--forced", args.forced, cfg.robots, args.decisions)
        stubborn = _stubborn(args.stubborn, cfg.robots, args.decisions)
        if args.mode == "rounds":
            from protocols.consensus.rounds import run_rounds_sim

            summary, _, result = run_rounds_sim(
                placement,
                args.decisions,
                seed=env.seed,
                config=cfg,
                forced=forced,
                stubborn=stubborn,
                until=args.until,
            )
            artifacts = None
            params = None  # the round-synchronised engine takes its settings as arguments
        else:
            params = ConsensusParams(
                decisions=args.decisions,
                tie_break=not args.no_tie_break,
                senior_leader=args.leader == "senior",
            )
            summary, _, result, metrics = run_consensus_sim(
                placement,
                params,
                seed=env.seed,
                config=cfg,
                forced=forced,
                stubborn=stubborn,
                until=args.until,
                progress=env.progress,
                stall=args.stall,
            )

            def artifacts(out: Path) -> None:
                atomic_write_text(out / "metrics.csv", _metrics_csv(metrics))

        summary = {"scenario": "consensus", "network": args.network, **summary}
        summary.pop("messages_by_kind", None)
        return ScenarioRun(
            summary=summary,
            params=params,
            config=cfg,
            result=result,
            write_artifacts=artifacts,
            extra_config=protocol_table("consensus", args),
        )


def _robot_options(flag: str, specs: list[str], robots: int, decisions: int) -> dict[int, int]:
    """Parse repeated ``IDS:OPTION`` flags into robot -> option, with errors naming the flag."""
    out: dict[int, int] = {}
    for spec in specs:
        ids, sep, option = spec.partition(":")
        try:
            if not sep:
                raise ValueError
            opt = int(option)
            members = [int(x) for x in ids.split(",")]
        except ValueError:
            raise ConfigError(
                f"{flag}: expected IDS:OPTION such as 3,4,5:0; got {spec!r}"
            ) from None
        if not 0 <= opt < decisions:
            raise ConfigError(f"{flag} {spec!r}: option {opt} not in 0..{decisions - 1}")
        for i in members:
            if not 0 <= i < robots:
                raise ConfigError(
                    f"{flag} {spec!r}: no robot {i} (the network has 0..{robots - 1})"
                )
            if out.get(i, opt) != opt:
                raise ConfigError(f"{flag} {spec!r}: robot {i} already given option {out[i]}")
            out[i] = opt
    return out


def _stubborn(specs: list[str], robots: int, decisions: int) -> dict[int, tuple[int, int]]:
    """Parse repeated ``--stubborn IDS:OPTION[@K]`` flags into robot -> (option, K)."""
    out: dict[int, tuple[int, int]] = {}
    for spec in specs:
        head, _, after = spec.partition("@")
        try:
            k = int(after) if after else 5
        except ValueError:
            raise ConfigError(f"--stubborn: K after @ must be an integer; got {spec!r}") from None
        if k < 0:
            raise ConfigError(f"--stubborn {spec!r}: K must be >= 0")
        for i, opt in _robot_options("--stubborn", [head], robots, decisions).items():
            if out.get(i, (opt, k)) != (opt, k):
                raise ConfigError(f"--stubborn {spec!r}: robot {i} already stubborn")
            out[i] = (opt, k)
    return out
