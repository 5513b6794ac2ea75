"""Benchmark: asynchronous role assignment beside the lock-step engine, same preferences.

Every seed gives both engines the same (N, N) preference matrix (the legacy stream of
``legacy_rng(seed)``, so lock-step medians are the reference's). Prints median / max periods to
finality (async) beside median / max rounds (lock-step), messages sent (async; a batch of
claims is one message) and message copies beside CLAIM transmissions (lock-step), and wall
seconds.

Usage: python bench/roles.py [--seeds 10] [--networks 30-1,100-1,500-1] [--loss 0.0]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from protocols.oracles.lockstep import legacy_rng, run_roles
from protocols.roles.protocol import RolesParams
from protocols.roles.run import run_roles_sim
from swarm_des.config import RadioConfig
from swarm_des.networks import load_network, place_network


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--networks", default="30-1,100-1,500-1")
    ap.add_argument("--loss", type=float, default=0.0)
    args = ap.parse_args()
    head = (
        f"{'net':>6} | {'async per med':>13} {'max':>6} {'msgs med':>9} {'copies med':>10} "
        f"{'wall med':>8} {'max':>6} {'cpu med':>7} {'ok':>5} | {'lock rnd med':>12} {'max':>4} "
        f"{'transm med':>10} {'wall med':>8}"
    )
    print(f"loss = {args.loss}; load average at start: {os.getloadavg()[0]:.2f}")
    print(head)
    print("-" * len(head))
    med = statistics.median
    for name in args.networks.split(","):
        net = load_network(name)
        placement = place_network(net)
        graph = net.to_graph()
        cfg = placement.swarm_config(awake=True, radio=RadioConfig(loss=args.loss))
        per, msgs, copies, walls, ok, rounds, trans, lwalls = [], [], [], [], 0, [], [], []
        cpus = []
        for seed in range(args.seeds):
            pref = legacy_rng(seed).random((net.size, net.size))
            t = time.perf_counter()
            ref = run_roles(graph, preferences=pref)
            lwalls.append(time.perf_counter() - t)
            rounds.append(ref.rounds)
            trans.append(ref.transmissions)
            cpu = time.process_time()
            s, *_ = run_roles_sim(placement, RolesParams(), seed=seed, config=cfg, preferences=pref)
            ok += s["bijection"] and s["views_consistent"] and s["finished"]
            per.append(s["periods"] if s["periods"] is not None else float("inf"))
            msgs.append(s["messages_sent"])
            copies.append(s["message_copies"])
            walls.append(s["wall_s"])
            cpus.append(time.process_time() - cpu)
        print(
            f"{name:>6} | {med(per):>13.1f} {max(per):>6.1f} {med(msgs):>9.0f} "
            f"{med(copies):>10.0f} {med(walls):>8.2f} {max(walls):>6.2f} {med(cpus):>7.2f} "
            f"{ok:>2}/{args.seeds:<2} | "
            f"{med(rounds):>12.1f} {max(rounds):>4} {med(trans):>10.0f} {med(lwalls):>8.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
