"""The figure of ``swarm-des report --plot``: a metric against a factor with interval bands."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: figures are written to files, never shown

import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

__all__ = ["plot_metric"]


def plot_metric(
    table: pd.DataFrame,
    x: str,
    *,
    metric: str,
    unit: str = "",
    ax: Axes | None = None,
    title: str | None = None,
) -> Axes:
    """Mean of ``metric`` against factor ``x`` with its 95 % interval as a band.

    ``table`` is a :func:`analysis.report.summarise` table; one line per combination of the
    other factors.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.2))
    rows = table[table["metric"] == metric]
    others = [
        c
        for c in rows.columns
        if c not in {x, "metric", "n", "success_rate", "n_values"}
        and c not in {"median", "q1", "q3", "iqr", "mean", "ci_low", "ci_high"}
    ]
    groups: Any = rows.groupby(others, dropna=False) if others else [((), rows)]
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        group = group.sort_values(x)
        label = ", ".join(f"{k}={v}" for k, v in zip(others, key, strict=True)) or metric
        line = ax.plot(group[x], group["mean"], marker="o", label=label)[0]
        ax.fill_between(
            group[x], group["ci_low"], group["ci_high"], color=line.get_color(), alpha=0.2
        )
    ax.set_xlabel(x)
    ax.set_ylabel(f"{metric} ({unit})" if unit else metric)
    ax.set_title(title or f"{metric}: mean and 95 % bootstrap interval")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def save_plot(ax: Axes, path: str | Path) -> None:
    """Write the figure to ``path`` (PNG) atomically and close it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    try:
        ax.figure.savefig(tmp, dpi=110, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        plt.close(ax.figure)
        if tmp.exists():
            tmp.unlink()
