"""Summaries of a sweep table: per group of factors, n, success, median, IQR, mean and a
95 % bootstrap interval (scipy.stats.bootstrap) of chosen metrics.

The factors of a table written by ``swarm-des sweep`` are its columns between
``scenario`` and ``seed``; the bootstrap is seeded, so a report is the same every time.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from swarm_des.errors import ConfigError, DataFileError

__all__ = ["SUCCESS_COLUMNS", "factor_columns", "load_results", "summarise", "unit_of"]

SUCCESS_COLUMNS = ("agreement", "completed", "converged", "aggregated")
"""Columns taken as a run's success, the first present one (else ``status == "ok"``)."""


def load_results(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read ``results.parquet`` or ``results.csv`` (or a sweep folder holding them)."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.parquet" if (p / "results.parquet").is_file() else p / "results.csv"
    if not p.is_file():
        raise DataFileError(f"{p}: no such results table")
    try:
        if p.suffix == ".parquet":
            return pd.read_parquet(p)
        return pd.read_csv(p)
    except Exception as exc:  # pyarrow and pandas raise many kinds
        raise DataFileError(f"{p}: not a results table: {exc}") from None


def factor_columns(frame: pd.DataFrame) -> list[str]:
    """The factor columns of a sweep table (between ``scenario`` and ``seed``)."""
    cols = list(frame.columns)
    if "scenario" in cols and "seed" in cols and cols.index("scenario") < cols.index("seed"):
        return cols[cols.index("scenario") + 1 : cols.index("seed")]
    return []


def unit_of(metric: str) -> str:
    """A metric's unit, from its name (``*_s``, ``*_time``: s; ``periods``; messages)."""
    if metric.endswith(("_s", "_time")) or metric == "sim_time":
        return "s"
    if "periods" in metric:
        return "control periods"
    if metric.startswith(("messages", "message_")):
        return "messages"
    return ""


def _interval(values: np.ndarray) -> tuple[float, float]:
    if len(values) < 2 or np.all(values == values[0]):
        return float(values.mean()), float(values.mean())
    res = stats.bootstrap(
        (values,),
        np.mean,
        confidence_level=0.95,
        n_resamples=2000,
        method="percentile",
        rng=np.random.default_rng(0),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def success_column(frame: pd.DataFrame, success: str | None = None) -> pd.Series:
    """Whether each run succeeded: ``status == "ok"`` and the success column true."""
    ok = frame["status"] == "ok" if "status" in frame else pd.Series(True, index=frame.index)
    col = success or next((c for c in SUCCESS_COLUMNS if c in frame), None)
    if col is None:
        return ok
    if col not in frame:
        raise ConfigError(f"--success: no column {col!r} in the table")
    return ok & frame[col].fillna(False).astype(bool)


def summarise(
    frame: pd.DataFrame,
    metrics: Sequence[str],
    *,
    by: Sequence[str] | None = None,
    success: str | None = None,
) -> pd.DataFrame:
    """One row per group of ``by`` (default: the factors) and metric.

    Columns: the factors, ``metric``, ``n`` (runs), ``success_rate``, ``n_values`` (runs
    with a value), ``median``, ``q1``, ``q3``, ``iqr``, ``mean``, ``ci_low``, ``ci_high``.
    Statistics are over the successful runs (a run that did not agree has no agreement time).
    """
    by = list(factor_columns(frame) if by is None else by)
    for col in [*by, *metrics]:
        if col not in frame:
            raise ConfigError(f"report: no column {col!r}; columns: {', '.join(frame.columns)}")
    frame = frame.assign(_success=success_column(frame, success))
    groups = frame.groupby(by, sort=True, dropna=False) if by else [((), frame)]
    out: list[dict[str, Any]] = []
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        for metric in metrics:
            values = pd.to_numeric(group.loc[group["_success"], metric], errors="coerce")
            values = values.dropna().to_numpy(dtype=float)
            row: dict[str, Any] = dict(zip(by, key, strict=True))
            row.update(metric=metric, n=len(group), success_rate=float(group["_success"].mean()))
            row["n_values"] = len(values)
            if len(values):
                q1, med, q3 = np.percentile(values, [25, 50, 75])
                low, high = _interval(values)
                row.update(median=med, q1=q1, q3=q3, iqr=q3 - q1, mean=values.mean())
                row.update(ci_low=low, ci_high=high)
            out.append(row)
    table = pd.DataFrame(out)
    num = table.select_dtypes("number").columns
    table[num] = table[num].round(6)  # the outputs' one precision (swarm_des.outputs)
    return table
