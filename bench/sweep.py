"""Sweep benchmark: the overhead of the sweep machinery over the runs themselves.

Run: ``python bench/sweep.py [--runs 100] [--robots 60] [--workers 2]``. Prints, from one
process:

* the sweep's wall time for ``--runs`` short gossip runs (distinct seeds) on a process pool
  of ``--workers``, writing its records and tables to a temporary folder;
* the sum of the runs' own wall times (``wall_s``, measured inside each run) divided by
  the workers: what a perfect scheduler with no overhead would take;
* their ratio, the overhead (goal <= 1.10).

The pool is started inside the timed sweep, so its start-up counts as overhead too.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

from swarm_des.experiment import plan, run_sweep


def measure(runs: int, robots: int, workers: int) -> tuple[float, float]:
    """Sweep wall time and the ideal time (sum of run wall times / workers)."""
    specs = plan("gossip", seeds=runs, settings={"robots": robots})
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        cpu = time.process_time()
        records = run_sweep(specs, tmp, workers=workers)
        wall = time.perf_counter() - start
        print(f"  (the client's own CPU time: {time.process_time() - cpu:.2f} s)")
    failed = [r for r in records if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"bench: {len(failed)} runs failed: {failed[0]['error']}")
    return wall, sum(r["wall_s"] for r in records) / workers


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--robots", type=int, default=60)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")  # fmt: skip
    wall, ideal = measure(args.runs, args.robots, args.workers)
    print(f"{args.runs} gossip runs of {args.robots} robots on {args.workers} workers")
    print(f"  sweep wall time                      {wall:8.2f} s")
    print(f"  sum of run wall times / workers      {ideal:8.2f} s")
    print(f"  overhead (goal <= 1.10)              {wall / ideal:8.3f}")


if __name__ == "__main__":
    main()
