"""Sweeps of a scenario over factors x seeds into one tidy table, resumable and fault-tolerant.

A sweep is a list of :class:`SweepRun` records, one per (factor values, seed). Each run is
the same as ``swarm-des run SCENARIO`` with those settings (:func:`run_one` goes through
:func:`swarm_des.runner.prepare`), so a sweep row and a single run never disagree.

Results come back to the client, which writes one record per run atomically under
``OUT/runs/KEY.json``; the key is a hash of the run's full parameters (scenario, every
setting, seed, package version), so a rerun skips finished runs and a changed parameter
re-runs exactly the runs it changes. A run that raises becomes a record with its error;
runs that failed are tried again on resume. When every run is done, ``results.parquet``
and ``results.csv`` hold one row per run.
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import swarm_des
from swarm_des.errors import ConfigError, DataFileError
from swarm_des.outputs import tidy
from swarm_des.trace import atomic_write_text

__all__ = [
    "SweepRun",
    "parse_grid",
    "plan",
    "read_study",
    "results_frame",
    "run_one",
    "run_sweep",
]

RESERVED = ("key", "seed", "status", "error", "version", "digest", "wall_s", "scenario")
"""Columns the sweep sets itself; no factor may take these names."""


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep.

    Attributes
    ----------
    scenario : str
    factors : dict
        The values that vary (one table column each).
    settings : dict
        Every setting of the run: the fixed ones and the factors.
    seed : int
    key : str
        Hash of scenario, settings, seed and package version.
    """

    scenario: str
    factors: dict[str, Any]
    settings: dict[str, Any]
    seed: int
    key: str


def run_key(scenario: str, settings: Mapping[str, Any], seed: int) -> str:
    """The hash that names a run: any change of a parameter changes it."""
    doc = {
        "scenario": scenario,
        "settings": tidy(dict(settings), None),
        "seed": seed,
        "version": swarm_des.__version__,
    }
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _value(text: str) -> Any:
    """A factor value from the command line: int, float, true/false, or the text."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def parse_grid(specs: Sequence[str]) -> dict[str, list[Any]]:
    """Parse ``--grid NAME=V1,V2,...`` flags (``|`` separates values that contain commas).

    Examples
    --------
    >>> parse_grid(["loss=0,0.1", "latency=uniform:0.005,0.02|exp:0.05"])
    {'loss': [0, 0.1], 'latency': ['uniform:0.005,0.02', 'exp:0.05']}
    """
    grid: dict[str, list[Any]] = {}
    for spec in specs:
        name, sep, values = spec.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not name or not values.strip():
            raise ConfigError(f"--grid: expected NAME=V1,V2,...; got {spec!r}")
        if name in grid:
            raise ConfigError(f"--grid: factor {name!r} given twice")
        parts = values.split("|") if "|" in values else values.split(",")
        grid[name] = [_value(v) for v in parts if v.strip()]
    return grid


def read_study(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a study file (TOML).

    Keys: ``scenario``; ``seeds`` (a count or a list); tables ``[settings]`` (fixed),
    ``[grid]`` (factorial: every combination), ``[zip]`` (lists of one length, varied
    together) and an array ``[[points]]`` (explicit combinations). The points, the zip rows
    and the grid are crossed.
    """
    from swarm_des.config import load_toml

    p = Path(path)
    _, doc = load_toml(p)
    known = {"scenario", "seeds", "first_seed", "settings", "grid", "zip", "points"}
    for key in doc:
        if key not in known:
            raise ConfigError(f"{p}: unknown key {key!r}; known keys: {', '.join(sorted(known))}")
    if not isinstance(doc.get("scenario"), str):
        raise ConfigError(f"{p}: scenario: is required (a scenario name)")
    for table in ("settings", "grid", "zip"):
        if not isinstance(doc.get(table, {}), dict):
            raise ConfigError(f"{p}: [{table}]: must be a table")
    for name, values in {**doc.get("grid", {}), **doc.get("zip", {})}.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{p}: factor {name!r}: must be a non-empty list; got {values!r}")
    zipped = doc.get("zip", {})
    if len({len(v) for v in zipped.values()}) > 1:
        raise ConfigError(f"{p}: [zip]: the lists must have one length")
    points = doc.get("points", [])
    if not isinstance(points, list) or not all(isinstance(x, dict) for x in points):
        raise ConfigError(f"{p}: points: must be an array of tables [[points]]")
    return doc


def _combinations(
    grid: Mapping[str, list[Any]],
    zipped: Mapping[str, list[Any]] | None = None,
    points: Sequence[Mapping[str, Any]] = (),
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = [dict(p) for p in points] or [{}]
    if zipped:
        names = list(zipped)
        zrows = [dict(zip(names, vals, strict=True)) for vals in zip(*zipped.values(), strict=True)]
        rows = [{**r, **z} for r in rows for z in zrows]
    names = list(grid)
    grows = [dict(zip(names, c, strict=True)) for c in itertools.product(*grid.values())]
    return [{**r, **g} for r in rows for g in grows]


def plan(
    scenario: str,
    *,
    grid: Mapping[str, Sequence[Any]] | None = None,
    zipped: Mapping[str, Sequence[Any]] | None = None,
    points: Sequence[Mapping[str, Any]] = (),
    seeds: int | Sequence[int] = 1,
    first_seed: int = 0,
    settings: Mapping[str, Any] | None = None,
) -> list[SweepRun]:
    """The runs of a sweep: every combination of the factors, for every seed.

    Parameters
    ----------
    seeds : int or list of int
        A count (seeds ``first_seed .. first_seed + n - 1``) or the seeds themselves.
    settings : dict
        Fixed settings of every run, as keyword settings of :func:`swarm_des.run`.
    """
    combos = _combinations(
        {k: list(v) for k, v in (grid or {}).items()},
        {k: list(v) for k, v in (zipped or {}).items()},
        points,
    )
    if isinstance(seeds, int):
        seed_list = list(range(first_seed, first_seed + seeds))
    else:
        seed_list = list(seeds)
    if not seed_list:
        raise ConfigError("--seeds: must give at least one seed")
    for s in seed_list:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ConfigError(f"--seeds: seeds must be integers >= 0; got {s!r}")
    fixed = dict(settings or {})
    for name in {k for c in combos for k in c}:
        if name in RESERVED:
            raise ConfigError(f"--grid: {name!r} is set by the sweep itself; not a factor")
    runs = []
    seen: set[str] = set()
    for combo in combos:
        merged = {**fixed, **combo}
        for seed in seed_list:
            key = run_key(scenario, merged, seed)
            if key in seen:
                raise ConfigError(f"sweep: run {combo} seed {seed} is listed twice")
            seen.add(key)
            runs.append(SweepRun(scenario, dict(combo), merged, seed, key))
    return runs


# ---- running --------------------------------------------------------------------------------


def run_one(run: SweepRun) -> dict[str, Any]:
    """Run one sweep run; never raises (an error becomes the record's ``error``)."""
    from swarm_des.runner import execute, prepare, settings_argv

    start = time.perf_counter()
    record: dict[str, Any] = {
        "key": run.key,
        "scenario": run.scenario,
        "factors": tidy(run.factors, None),
        "settings": tidy(run.settings, None),
        "seed": run.seed,
        "version": swarm_des.__version__,
    }
    try:
        argv = settings_argv(run.scenario, {**run.settings, "seed": run.seed, "quiet": True})
        outcome = execute(prepare(argv))
        record.update(status="ok", error=None, summary=outcome.summary, digest=outcome.digest)
        record["wall_s"] = tidy(time.perf_counter() - start)  # the whole run, set-up included
    except Exception as exc:  # a failing run is a row, the sweep goes on
        record.update(
            status="error",
            error=f"run {run.key}: {type(exc).__name__}: {exc}",
            summary={},
            digest=None,
            wall_s=tidy(time.perf_counter() - start),
        )
    return record


def run_batch(runs: Sequence[SweepRun]) -> list[dict[str, Any]]:
    """Several runs in one task (fewer round trips to a remote cluster)."""
    return [run_one(r) for r in runs]


def _die_with_parent() -> None:
    """Worker initialiser: the kernel kills this worker when the sweep's process dies."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the pool's own shutdown still ends workers on a normal exit
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the client's to handle
    # A forked worker inherits the command line's SIGTERM handler, which raises so that the
    # client cleans up; a worker the interrupted client terminates has nothing to clean up
    # and would only print that exception's traceback.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Progress:
    """Done/total, failures and ETA on stderr: a tqdm bar on a terminal, else plain lines."""

    def __init__(self, total: int, *, quiet: bool, skipped: int = 0) -> None:
        self.total, self.done, self.failed = total, skipped, 0
        self.quiet = quiet
        self.start = time.perf_counter()
        self.skipped = skipped
        self.bar = None
        self._last = 0.0
        if quiet:
            return
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=skipped, file=sys.stderr, unit="run")
        elif skipped:
            sys.stderr.write(f"[sweep] {skipped}/{total} already done\n")

    def update(self, record: Mapping[str, Any]) -> None:
        """Count one finished run."""
        self.done += 1
        self.failed += record.get("status") != "ok"
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failed, refresh=False)
            self.bar.update(1)
            return
        now = time.perf_counter()
        step = max(1, self.total // 20)
        if self.done == self.total or self.done % step == 0 or now - self._last > 10:
            self._last = now
            fresh = self.done - self.skipped
            rate = fresh / (now - self.start) if now > self.start else 0.0
            eta = (self.total - self.done) / rate if rate > 0 else math.nan
            eta_text = f"{eta:.0f} s" if math.isfinite(eta) else "?"
            sys.stderr.write(
                f"[sweep] {self.done}/{self.total} done, {self.failed} failed, eta {eta_text}\n"
            )
            sys.stderr.flush()

    def close(self) -> None:
        """Close the bar."""
        if self.bar is not None:
            self.bar.close()


def _store(out: Path | None, record: Mapping[str, Any]) -> None:
    """Write a run's record: a temporary file renamed into place, so a kill mid-write leaves
    no half record. No fsync: it guards against power loss, not against a killed sweep,
    and it cost more than the runs themselves on short runs."""
    if out is None:
        return
    path = out / "runs" / f"{record['key']}.json"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(record, allow_nan=False) + "\n", "utf-8")  # order kept: columns
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _load_done(out: Path, runs: Sequence[SweepRun]) -> dict[str, dict[str, Any]]:
    done = {}
    for r in runs:
        path = out / "runs" / f"{r.key}.json"
        if path.is_file():
            try:
                record = json.loads(path.read_text(encoding="utf-8"))
            except json.JSONDecodeError as exc:
                raise DataFileError(f"{path}:{exc.lineno}: not a sweep record: {exc.msg}") from None
            if record.get("status") == "ok":
                done[r.key] = record
    return done


def _load_table_libraries() -> None:
    import pandas  # noqa: F401  (half a second the client would otherwise spend at the end)


def _run_process_pool(
    batches: list[list[SweepRun]], workers: int, emit: Callable[[dict[str, Any]], None]
) -> None:
    from swarm_des.runner import registry

    for name in sorted({r.scenario for b in batches for r in b}):
        registry(name)  # built before the workers fork: each inherits it, none rebuilds it
    pool = ProcessPoolExecutor(workers, initializer=_die_with_parent)
    pending: set[Future[list[dict[str, Any]]]] = set()
    queue = iter(batches)
    try:
        # keep only a few tasks queued per worker, so a killed sweep has little in flight
        for batch in itertools.islice(queue, 2 * workers):
            pending.add(pool.submit(run_batch, batch))
        if len(getattr(pool, "_processes", ())) == workers:
            # every worker is forked (no fork may meet a thread mid-import): the table's
            # libraries load while the runs run
            threading.Thread(target=_load_table_libraries, daemon=True).start()
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                for record in f.result():
                    emit(record)
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(run_batch, nxt))
        # inside the try: a Ctrl-C while the idle workers are told to exit left them
        # waiting for work, and the interpreter's exit then joined them for ever
        pool.shutdown(wait=True)
    except BaseException:
        for f in pending:
            f.cancel()
        # (None once a shutdown has finished)
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()  # runs in flight are lost; finished ones are stored
        pool.shutdown(wait=True, cancel_futures=True)
        raise


def _run_dask(
    batches: list[list[SweepRun]], client: Any, emit: Callable[[dict[str, Any]], None]
) -> None:
    from distributed import as_completed

    futures = [client.submit(run_batch, b, pure=False) for b in batches]
    try:
        for future in as_completed(futures):
            for record in future.result():
                emit(record)
    except BaseException:
        client.cancel(futures)
        raise


def dask_client(*, scheduler: str | None = None, local_workers: int | None = None) -> Any:
    """A Dask client on ``scheduler`` or on a new local cluster (needs the ``dask`` extra)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("dask: needs the 'dask' extra: pip install 'swarm-des[dask]'") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--scheduler: cannot reach {scheduler}: {exc}") from None
    cluster = LocalCluster(
        n_workers=local_workers or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=50,
    )
    client = Client(cluster)
    client._swarm_des_cluster = cluster  # closed with the client in close_client
    return client


def close_client(client: Any) -> None:
    """Close a client (and the local cluster it started)."""
    cluster = getattr(client, "_swarm_des_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def run_sweep(
    runs: Sequence[SweepRun],
    out: str | os.PathLike[str] | None = None,
    *,
    workers: int | None = None,
    client: Any = None,
    batch: int = 1,
    quiet: bool = True,
) -> list[dict[str, Any]]:
    """Run every run not finished yet; return every run's record, in the order of ``runs``.

    Parameters
    ----------
    runs : list of SweepRun
    out : path, optional
        Sweep folder: records under ``runs/``, then ``results.parquet`` and ``results.csv``.
    workers : int, optional
        Process-pool size (default: the machine's cores); 1 runs in this process.
    client : distributed.Client, optional
        Run on this Dask cluster instead of a process pool.
    batch : int
        Runs per task.
    quiet : bool
        No progress on stderr.
    """
    if batch < 1:
        raise ConfigError(f"--batch: must be >= 1; got {batch}")
    folder = Path(out) if out is not None else None
    if folder is not None:
        if folder.exists() and not folder.is_dir():
            raise ConfigError(f"--out: {folder} exists and is not a folder")
        try:
            (folder / "runs").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out: cannot create {folder}: {exc.strerror or exc}") from None
    done = _load_done(folder, runs) if folder is not None else {}
    todo = [r for r in runs if r.key not in done]
    progress = Progress(len(runs), quiet=quiet, skipped=len(runs) - len(todo))
    records = dict(done)

    def emit(record: dict[str, Any]) -> None:
        _store(folder, record)
        records[record["key"]] = record
        progress.update(record)

    batches = [todo[i : i + batch] for i in range(0, len(todo), batch)]
    try:
        if not batches:
            pass
        elif client is not None:
            _run_dask(batches, client, emit)
        elif (workers or os.cpu_count() or 1) == 1:
            for b in batches:
                for record in run_batch(b):
                    emit(record)
        else:
            _run_process_pool(batches, workers or os.cpu_count() or 1, emit)
    finally:
        progress.close()
    ordered = [records[r.key] for r in runs]
    if folder is not None:
        write_results(folder, ordered)
    return ordered


# ---- the table ------------------------------------------------------------------------------


def _flatten(prefix: str, value: Any, row: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}", v, row)
    elif isinstance(value, list):
        row[prefix] = json.dumps(value)
    else:
        row[prefix] = value


def rows(records: Iterable[Mapping[str, Any]]) -> Iterator[dict[str, Any]]:
    """One flat row per record: key, factors, seed, status, error, metrics, provenance."""
    for rec in records:
        row: dict[str, Any] = {"key": rec["key"], "scenario": rec["scenario"]}
        row.update(rec.get("factors", {}))
        row.update(seed=rec["seed"], status=rec["status"], error=rec.get("error"))
        for name, value in (rec.get("summary") or {}).items():
            if name in row or name in RESERVED:
                continue  # a factor or a sweep column already says it: no duplicate
            _flatten(name, value, row)
        row.update(version=rec.get("version"), digest=rec.get("digest"), wall_s=rec.get("wall_s"))
        yield row


def results_frame(records: Iterable[Mapping[str, Any]]) -> Any:
    """The records as a pandas DataFrame, one row per run."""
    import pandas as pd

    frame = pd.DataFrame(list(rows(records)))
    for col in frame.columns:
        if frame[col].dtype == object:
            kinds = {type(v) for v in frame[col] if v is not None and v == v}
            if len(kinds) > 1 and not kinds <= {int, float}:
                # mixed kinds (a metric that is a number in one run and text in another):
                # text, so that Parquet can store the column
                frame[col] = [None if v is None else str(v) for v in frame[col]]
    return frame


def write_results(folder: Path, records: Sequence[Mapping[str, Any]]) -> Any:
    """Write ``results.parquet`` and ``results.csv`` atomically; return the DataFrame."""
    frame = results_frame(records)
    pq_tmp = folder / f".results.parquet.{os.getpid()}.tmp"
    try:
        frame.to_parquet(pq_tmp, index=False)
        os.replace(pq_tmp, folder / "results.parquet")
    finally:
        if pq_tmp.exists():
            pq_tmp.unlink()
    atomic_write_text(folder / "results.csv", frame.to_csv(index=False))
    return frame
