"""Benchmark: asynchronous role assignment beside the lock-step engine, same preferences.

Every seed gives both engines the same (N, N) preference matrix (the legacy stream of
``legacy_rng(seed)``, so lock-step medians are the reference's). Prints median / max periods to
finality (async) beside median / max rounds (lock-step), messages sent (async; a batch of
claims is one message) and message copies beside CLAIM transmissions (lock-step), wall and
CPU seconds of both engines, and the goal's ratio: async / lock-step, of the medians, for wall
and for CPU time. Both engines run one after the other in this process for every seed, so the
ratios compare like with like even on a loaded machine; the CPU ratio is the steadier one
when other processes share the cores. ``floor x`` is what no protocol that sends these
messages can beat: the CPU seconds the bare kernel takes to deliver the async run's median
number of copies (every robot unicasting an empty message to each neighbour every tick, as
the claim batches are unicasts, scaled to that count), over the lock-step CPU median.

Networks are shipped names (``500-1``) or generated ones, ``gen:SIZE:SEED``
(:func:`swarm_des.networks.generate_network`, as ``swarm-des network generate`` makes them).

``--method`` picks the asynchronous protocol: ``claims`` (:mod:`protocols.roles.protocol`,
every robot holds every claim) or ``tree`` (:mod:`protocols.roles.tree`, tickets travel
to role homes on a labelled tree). ``pref med`` is the mean preference value of the role
each robot ends with (median over seeds), for the async run and for the lock-step run on
the same matrix: the assignments differ, and this says how much each gave the robots
(uniform preferences: 1 would be everyone's favourite, 0.5 a random role).

Usage: python bench/roles.py [--seeds 5] [--networks 500-1,gen:500:1,gen:1000:1] [--loss 0.0]
                             [--method claims]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import dataclass
from typing import Any

from floor import kernel_cpu

from protocols.base import Protocol
from protocols.oracles.lockstep import legacy_rng, run_roles
from protocols.roles.protocol import RolesParams
from protocols.roles.run import run_roles_sim, run_tree_roles
from protocols.roles.tree import TreeRolesParams
from swarm_des.config import RadioConfig
from swarm_des.networks import (
    TrigridNetwork,
    generate_network,
    load_network,
    place_network,
)


def network(spec: str) -> TrigridNetwork:
    """A shipped network by name, or ``gen:SIZE:SEED`` generated."""
    if spec.startswith("gen:"):
        _, size, seed = spec.split(":")
        return generate_network(int(size), int(seed), name=spec)
    return load_network(spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--networks", default="500-1,gen:500:1,gen:1000:1")
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--method", choices=("claims", "tree"), default="claims")
    args = ap.parse_args()
    head = (
        f"{'net':>11} | {'async per med':>13} {'max':>6} {'msgs med':>9} {'copies med':>10} "
        f"{'wall med':>8} {'cpu med':>7} {'ok':>5} {'pref med':>8} | {'lock rnd med':>12} "
        f"{'max':>4} {'transm med':>10} {'wall med':>8} {'cpu med':>7} {'pref med':>8} | "
        f"{'wall ratio':>10} {'cpu ratio':>9} {'floor x':>7}"
    )
    print(
        f"method = {args.method}; loss = {args.loss}; "
        f"load average at start: {os.getloadavg()[0]:.2f}"
    )
    print("ratio = async median / lock-step median (the goal is <= 1)")
    print(head)
    print("-" * len(head))
    med = statistics.median
    for name in args.networks.split(","):
        net = network(name)
        placement = place_network(net)
        graph = net.to_graph()
        cfg = placement.swarm_config(awake=True, radio=RadioConfig(loss=args.loss))
        per, msgs, copies, walls, ok, rounds, trans, lwalls = [], [], [], [], 0, [], [], []
        cpus, lcpus, prefs, lprefs = [], [], [], []
        for seed in range(args.seeds):
            pref = legacy_rng(seed).random((net.size, net.size))
            t, cpu = time.perf_counter(), time.process_time()
            ref = run_roles(graph, preferences=pref)
            lwalls.append(time.perf_counter() - t)
            lcpus.append(time.process_time() - cpu)
            rounds.append(ref.rounds)
            trans.append(ref.transmissions)
            lprefs.append(_mean_pref(pref, ref.roles))
            cpu = time.process_time()
            if args.method == "tree":
                s, sim, _ = run_tree_roles(
                    placement, TreeRolesParams(), seed=seed, config=cfg, preferences=pref
                )
                roles = [r.own_role for r in sim.protocols]
                agreed = s["homes_agree"]
            else:
                s, sim, _ = run_roles_sim(
                    placement, RolesParams(), seed=seed, config=cfg, preferences=pref
                )
                roles = [r.role_of(r.me) for r in sim.protocols]
                agreed = s["views_consistent"]
            cpus.append(time.process_time() - cpu)
            prefs.append(_mean_pref(pref, roles))
            ok += s["bijection"] and agreed and s["finished"]
            per.append(s["periods"] if s["periods"] is not None else float("inf"))
            msgs.append(s["messages_sent"])
            copies.append(s["message_copies"])
            walls.append(s["wall_s"])
        floor = kernel_cpu(placement, med(copies), lambda _i: _Unicaster())
        print(
            f"{name:>11} | {med(per):>13.1f} {max(per):>6.1f} {med(msgs):>9.0f} "
            f"{med(copies):>10.0f} {med(walls):>8.2f} {med(cpus):>7.2f} "
            f"{ok:>2}/{args.seeds:<2} {med(prefs):>8.3f} | "
            f"{med(rounds):>12.1f} {max(rounds):>4} {med(trans):>10.0f} {med(lwalls):>8.2f} "
            f"{med(lcpus):>7.2f} {med(lprefs):>8.3f} | {med(walls) / med(lwalls):>10.2f} "
            f"{med(cpus) / med(lcpus):>9.2f} {floor / med(lcpus):>7.2f}",
            flush=True,
        )


def _mean_pref(pref: Any, roles: Any) -> float:
    """The mean of ``pref[i, roles[i]]`` over the robots (roles -1 count as 0)."""
    total = sum(float(pref[i, r]) for i, r in enumerate(roles) if r >= 0)
    return total / len(roles)


@dataclass(frozen=True, slots=True)
class _Beat:
    """The smallest message there is (the floor's payload)."""


class _Unicaster(Protocol):
    """Unicast a beat to every neighbour every tick, ignore what arrives: the kernel alone."""

    def __init__(self) -> None:
        self.neighbours: tuple[int, ...] = ()

    def on_start(self, ctx: Any) -> None:
        rc = ctx.config.comm_range
        self.neighbours = tuple(nb.id for nb in ctx.sense() if nb.dist <= rc)

    def on_tick(self, ctx: Any) -> None:
        for k in self.neighbours:
            ctx.send(k, _Beat())

    def on_message(self, ctx: Any, sender: int, msg: Any) -> None:
        return None


if __name__ == "__main__":
    main()
