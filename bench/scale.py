"""Benchmark: consensus and role assignment on generated networks of 1,000 to 10,000 robots.

For every size the network is generated as ``swarm-des network generate`` does (the time
to generate and write it is printed), then consensus (``--d`` options) and role
assignment run on it, each in a child process of its own, one at a time, so that the peak
resident memory of that run alone is measured (``resource.getrusage`` in the child). A
child gets an address-space limit (``--mem-limit`` GB) so that a run that would outgrow
the machine fails at once with a clear line rather than swapping it.

Prints, per run: wall and CPU seconds, simulated time, messages, peak memory and whether it
succeeded (consensus: every live robot committed the same option; roles: one-to-one,
consistent views, every robot final; roles-tree, the tree role assignment of
:mod:`protocols.roles.tree`: one-to-one, every home holding its role's robot, every robot
final); then the least-squares exponent ``b`` of
``wall ~ N**b`` per protocol over the successful sizes (the goal is b <= 1.5), and the same
for CPU seconds (on a loaded machine the wall exponent mostly measures the load).

Usage: python bench/scale.py [--sizes 1000,2000,5000,10000]
       [--protocols consensus,roles,roles-tree]
       [--d 30] [--seed 1] [--until 3000] [--mem-limit 4] [--timeout 3600]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()


def _network(size: int, seed: int):  # noqa: ANN202 (a child imports the project lazily)
    from swarm_des.networks import generate_network, place_network

    return place_network(generate_network(size, seed, name=f"gen-{size}-{seed}"))


def child(protocol: str, size: int, seed: int, d: int, until: float) -> dict:
    """Run one protocol on one generated network; return its measurements."""
    placement = _network(size, seed)
    cpu = time.process_time()
    last = [0.0]

    def progress(sim_t: float, wall: float) -> None:  # to stderr: the parent shows the last
        if wall >= last[0] + 30.0:
            last[0] = wall
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            print(f"at sim {sim_t:.2f} s after {wall:.0f} s wall, {rss:.0f} MB", file=sys.stderr)
            sys.stderr.flush()

    if protocol == "consensus":
        from protocols.consensus.protocol import ConsensusParams
        from protocols.consensus.run import run_consensus_sim

        s, *_ = run_consensus_sim(
            placement, ConsensusParams(decisions=d), seed=seed, until=until, progress=progress
        )
        ok = bool(s["agreement"]) and s["commit_time"] is not None
        messages = s["messages_sent"]
    elif protocol == "roles-tree":
        from protocols.roles.run import run_tree_roles
        from protocols.roles.tree import TreeRolesParams

        s, *_ = run_tree_roles(
            placement, TreeRolesParams(), seed=seed, until=until, progress=progress
        )
        ok = bool(s["bijection"] and s["homes_agree"] and s["finished"])
        messages = s["messages_sent"]
    elif protocol == "roles":
        from protocols.roles.protocol import RolesParams
        from protocols.roles.run import run_roles_sim

        s, *_ = run_roles_sim(placement, RolesParams(), seed=seed, until=until, progress=progress)
        ok = bool(s["bijection"] and s["views_consistent"] and s["finished"])
        messages = s["messages_sent"]
    else:
        raise ValueError(f"--protocols: no protocol {protocol!r} (consensus, roles, roles-tree)")
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # Linux: kilobytes
    return {
        "wall": s["wall_s"],
        "cpu": time.process_time() - cpu,
        "sim_time": s["sim_time"],
        "messages": messages,
        "peak_mb": peak_kb / 1024.0,
        "ok": ok,
        "stop": s["stop_reason"],
    }


def _run_child(args: argparse.Namespace, protocol: str, size: int) -> dict:
    cmd = [
        sys.executable,
        str(HERE),
        "--child",
        f"{protocol}:{size}",
        "--seed",
        str(args.seed),
        "--d",
        str(args.d),
        "--until",
        str(args.until),
        "--mem-limit",
        str(args.mem_limit),
    ]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        last = (err.strip().splitlines() or ["no progress"])[-1]
        return {"error": f"over {args.timeout:.0f} s wall; last: {last}"}
    lines = out.stdout.strip().splitlines()
    if out.returncode != 0 or not lines:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": tail[:80]}
    return json.loads(lines[-1])


def exponent(sizes: list[int], walls: list[float]) -> float:
    """Least-squares slope of log(wall) against log(N)."""
    if len(sizes) < 2:
        return math.nan
    xs = [math.log(n) for n in sizes]
    ys = [math.log(w) for w in walls]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx


def _generate_timed(size: int, seed: int) -> tuple[float, int]:
    from swarm_des.networks import generate_network, write_network

    t = time.perf_counter()
    net = generate_network(size, seed)
    with tempfile.TemporaryDirectory() as tmp:
        write_network(net, Path(tmp) / f"{size}-1.txt")
    return time.perf_counter() - t, len(net.edges())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,2000,5000,10000")
    ap.add_argument("--protocols", default="consensus,roles")
    ap.add_argument("--d", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--until", type=float, default=3000.0)
    ap.add_argument("--mem-limit", type=float, default=4.0, help="GB per child")
    ap.add_argument("--timeout", type=float, default=3600.0, help="wall seconds per child")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        limit = int(args.mem_limit * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        protocol, size = args.child.split(":")
        print(json.dumps(child(protocol, int(size), args.seed, args.d, args.until)))
        return
    sizes = [int(x) for x in args.sizes.split(",")]
    protocols = args.protocols.split(",")
    unknown = set(protocols) - {"consensus", "roles", "roles-tree"}
    if unknown:
        ap.error(
            f"--protocols: unknown {', '.join(sorted(unknown))} (consensus, roles, roles-tree)"
        )
    load = os.getloadavg()[0]
    print(f"load average at start: {load:.2f}; consensus d = {args.d}; seed {args.seed}")
    head = (
        f"{'N':>6} {'protocol':>10} | {'wall s':>8} {'cpu s':>8} {'sim s':>7} {'msgs':>9} "
        f"{'peak MB':>8} {'ok':>3} | note"
    )
    walls: dict[str, tuple[list[int], list[float], list[float]]] = {
        p: ([], [], []) for p in protocols
    }
    for n in sizes:
        gen, edges = _generate_timed(n, args.seed)
        print(f"network {n}: generated and written in {gen:.2f} s ({edges} edges)", flush=True)
    print(head)
    print("-" * len(head))
    for n in sizes:
        for p in protocols:
            r = _run_child(args, p, n)
            if "error" in r:
                print(
                    f"{n:>6} {p:>10} | {'-':>8} {'-':>8} {'-':>7} {'-':>9} {'-':>8} {'no':>3} | "
                    f"{r['error']}",
                    flush=True,
                )
                continue
            print(
                f"{n:>6} {p:>10} | {r['wall']:>8.1f} {r['cpu']:>8.1f} {r['sim_time']:>7.1f} "
                f"{r['messages']:>9} {r['peak_mb']:>8.0f} {'yes' if r['ok'] else 'no':>3} | "
                f"{r['stop']}",
                flush=True,
            )
            if r["ok"]:
                walls[p][0].append(n)
                walls[p][1].append(r["wall"])
                walls[p][2].append(r["cpu"])
    for p, (ns, ws, cs) in walls.items():
        b, c = exponent(ns, ws), exponent(ns, cs)
        print(f"{p}: exponent against N over N = {ns}: wall {b:.2f}, cpu {c:.2f} (goal <= 1.5)")


if __name__ == "__main__":
    main()
