"""The Python facade: :func:`swarm_des.run` and :func:`swarm_des.sweep`.

Both take the settings of ``swarm-des run SCENARIO`` as keywords (``network="100-1"``,
``loss=0.1``, ``moving=True``) and go through the same code as the command, so they give
exactly what it gives.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["run", "sweep"]


def run(scenario: str, **settings: Any) -> Any:
    """Run ``scenario`` once; return its :class:`~swarm_des.runner.RunOutcome`.

    ``out=FOLDER`` (and ``force=True``) writes the run folder as ``--out`` does.

    Examples
    --------
    >>> import swarm_des
    >>> r = swarm_des.run("gossip", robots=12, seed=1)  # doctest: +SKIP
    >>> r.summary["converged"], r.digest[:8]  # doctest: +SKIP
    (True, '...')
    """
    from swarm_des.outputs import RunFolder
    from swarm_des.runner import execute, prepare, settings_argv

    p = prepare(settings_argv(scenario, {**settings, "quiet": True}))
    folder = RunFolder(p.args.out, force=p.args.force) if p.args.out is not None else None
    try:
        outcome = execute(p, folder=folder)
        if folder is not None:
            folder.commit()
    finally:
        if folder is not None:
            folder.discard()
    return outcome


def sweep(
    scenario: str,
    *,
    grid: Mapping[str, Sequence[Any]] | None = None,
    seeds: int | Sequence[int] = 1,
    executor: str | Any = "process",
    workers: int | None = None,
    out: str | os.PathLike[str] | None = None,
    zipped: Mapping[str, Sequence[Any]] | None = None,
    points: Sequence[Mapping[str, Any]] = (),
    first_seed: int = 0,
    batch: int = 1,
    progress: bool = False,
    **settings: Any,
) -> Any:
    """Run ``scenario`` over ``grid`` x ``seeds``; return a pandas DataFrame, one row per run.

    Parameters
    ----------
    grid : dict
        Factor name -> values, crossed (``{"loss": [0, 0.1]}``).
    seeds : int or list of int
    executor : {"process", "serial", "dask-local"} or distributed.Client
        Where the runs go: a process pool of ``workers``, this process, a new local Dask
        cluster of ``workers``, or an existing Dask client (left open).
    out : path, optional
        Sweep folder: resumable records and ``results.parquet`` / ``results.csv``.
    **settings
        Fixed settings of every run, as for :func:`run`.
    """
    from swarm_des.errors import ConfigError
    from swarm_des.experiment import (
        close_client,
        dask_client,
        plan,
        results_frame,
        run_sweep,
    )

    runs = plan(
        scenario,
        grid=grid,
        zipped=zipped,
        points=points,
        seeds=seeds,
        first_seed=first_seed,
        settings=settings,
    )
    client, own = None, False
    if executor == "serial":
        workers = 1
    elif executor == "dask-local":
        client, own = dask_client(local_workers=workers or os.cpu_count() or 1), True
    elif executor != "process":
        if not hasattr(executor, "submit") or not hasattr(executor, "scheduler_info"):
            raise ConfigError(
                "sweep.executor: must be 'process', 'serial', 'dask-local' or a Dask client; "
                f"got {executor!r}"
            )
        client = executor
    try:
        records = run_sweep(
            runs, out, workers=workers, client=client, batch=batch, quiet=not progress
        )
    finally:
        if own:
            close_client(client)
    return results_frame(records)
