"""Sweeps: many runs over configs x seeds, behind any ``concurrent.futures`` executor.

Each run writes its own JSON result file atomically, named by its key, so an interrupted
sweep resumes where it stopped: runs whose file exists are not run again. Per-run seeds
are spawned from one root seed (:func:`sweep_seeds`), so results never depend on how runs
were scheduled. Beyond one machine, pass :func:`dask_executor` (needs the ``dask``
extra); tasks then go out in batches of seeds.

Examples
--------
>>> specs = [RunSpec(key=f"n30-{s}", seed=s, params={"robots": 30}) for s in sweep_seeds(1, 3)]
>>> len(specs)
3
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_des.errors import ConfigError, DataFileError
from swarm_des.rng import RngTree
from swarm_des.trace import atomic_write_text

__all__ = ["RunSpec", "dask_executor", "run_many", "sweep_seeds"]

Task = Callable[["RunSpec"], dict[str, Any]]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Attributes
    ----------
    key : str
        Unique name of the run; its result file is ``KEY.json``.
    seed : int
        The run's root seed.
    params : dict
        Whatever the task needs (JSON-able), for example a config as a dict.
    """

    key: str
    seed: int
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.key or any(c in self.key for c in "/\\\0") or self.key.startswith("."):
            raise ConfigError(f"RunSpec.key: must be a plain file name; got {self.key!r}")


def sweep_seeds(root: int, count: int) -> list[int]:
    """``count`` run seeds spawned from ``root`` (the same for any scheduling)."""
    tree = RngTree(root)
    return [tree.child_seed(i) for i in range(count)]


def _run_batch(task: Task, batch: Sequence[RunSpec], out_dir: str) -> list[str]:
    done = []
    for spec in batch:
        result = task(spec)
        record = {"key": spec.key, "seed": spec.seed, "params": spec.params, "result": result}
        atomic_write_text(
            Path(out_dir) / f"{spec.key}.json", json.dumps(record, sort_keys=True, indent=1) + "\n"
        )
        done.append(spec.key)
    return done


def _load(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DataFileError(f"{path}:{exc.lineno}: not a sweep result: {exc.msg}") from None


def run_many(
    task: Task,
    specs: Iterable[RunSpec],
    out_dir: str | os.PathLike[str],
    *,
    executor: Executor | None = None,
    batch: int = 1,
    max_workers: int | None = None,
) -> dict[str, dict[str, Any]]:
    """Run ``task`` for every spec not done yet; return every result by key.

    Parameters
    ----------
    task : callable
        ``task(spec) -> dict``; a module-level function, so process pools can pickle it.
    specs : iterable of RunSpec
    out_dir : path
        Folder of the result files; existing ones are taken as done (resume).
    executor : concurrent.futures.Executor, optional
        Default: a process pool of ``max_workers``.
    batch : int
        Runs per submitted task (larger batches suit remote clusters).
    """
    specs = list(specs)
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        dup = sorted(k for k in set(keys) if keys.count(k) > 1)[0]
        raise ConfigError(f"run_many.specs: keys must be unique; {dup!r} repeats")
    if batch < 1:
        raise ConfigError(f"run_many.batch: must be >= 1; got {batch}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    todo = [s for s in specs if not (out / f"{s.key}.json").exists()]
    batches = [todo[i : i + batch] for i in range(0, len(todo), batch)]
    if batches:
        own = executor is None
        pool = executor if executor is not None else ProcessPoolExecutor(max_workers)
        try:
            futures = [pool.submit(_run_batch, task, b, str(out)) for b in batches]
            try:
                for f in futures:
                    f.result()  # re-raises a task's error; finished files stay for the resume
            except BaseException:
                for f in futures:
                    f.cancel()  # what has not started will run on resume
                wait(futures)  # what has started finishes (atomically) or fails
                raise
        finally:
            if own:
                pool.shutdown()
    return {k: _load(out / f"{k}.json") for k in keys}


def dask_executor(address: str) -> Executor:
    """A ``concurrent.futures`` executor on the Dask cluster at ``address``.

    Needs the ``dask`` extra (``pip install 'swarm-des[dask]'``).
    """
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(
            "dask_executor: needs the 'dask' extra: pip install 'swarm-des[dask]'"
        ) from None
    return Client(address).get_executor()
