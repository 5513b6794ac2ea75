"""``swarm-des report RESULTS``: a sweep's table summarised per group of factors."""

from __future__ import annotations

import argparse
from pathlib import Path

from swarm_des.errors import ConfigError
from swarm_des.scenario import Command
from swarm_des.trace import atomic_write_text

__all__ = ["ReportCommand"]


def _number(value: float) -> str:
    """Six decimal places, as every output (swarm_des.outputs), without trailing zeros."""
    return f"{value:.6f}".rstrip("0").rstrip(".")


class ReportCommand(Command):
    """n, success rate, median, IQR, mean and 95 % bootstrap interval per group."""

    name = "report"
    help = "summarise a sweep: per group, n, success, median, IQR, mean with 95 percent CI"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("results", type=Path, help="results.parquet / .csv or sweep folder")
        parser.add_argument(
            "--metric",
            action="append",
            default=[],
            help="a metric column (repeatable; default sim_time)",
        )
        parser.add_argument("--by", help="comma-separated group columns (default: the factors)")
        parser.add_argument("--success", help="the success column (default: agreement, ...)")
        parser.add_argument("--csv", type=Path, help="also write the table to this CSV file")
        parser.add_argument("--plot", type=Path, help="PNG: the first metric against --x")
        parser.add_argument("--x", help="the factor on the plot's x axis (default: the first)")

    def run(self, args: argparse.Namespace) -> int:
        # imported here: pandas and scipy cost seconds that `swarm-des run` need not pay
        from analysis.report import factor_columns, load_results, summarise, unit_of

        frame = load_results(args.results)
        metrics = args.metric or ["sim_time"]
        by = [c.strip() for c in args.by.split(",") if c.strip()] if args.by else None
        if args.plot is not None and args.plot.suffix.lower() != ".png":
            raise ConfigError(f"--plot: must be a .png file; got {args.plot}")
        table = summarise(frame, metrics, by=by, success=args.success)
        with_values = table.dropna(axis=1, how="all")
        print(with_values.to_string(index=False, float_format=_number))
        if args.csv is not None:
            atomic_write_text(args.csv, table.to_csv(index=False))
        if args.plot is not None:
            factors = by if by is not None else factor_columns(frame)
            x = args.x or (factors[0] if factors else None)
            if x is None or x not in table:
                raise ConfigError(f"--x: needs a factor of the table; got {x!r}")
            from analysis.plots_report import plot_metric, save_plot

            ax = plot_metric(table, x, metric=metrics[0], unit=unit_of(metrics[0]))
            save_plot(ax, args.plot)
        return 0
