"""Run the role assignment on a fixed network and check the result (observer side)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import networkx as nx
import numpy as np

from protocols.roles.protocol import ClaimLedger, RolesParams, RolesRobot
from protocols.roles.tree import TreeRolesParams, TreeRolesRobot
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.networks import Placement
from swarm_des.resources import check_memory
from swarm_des.simulation import Simulation

__all__ = [
    "BYTES_PER_VIEW_ENTRY",
    "check_assignment",
    "released_robots",
    "run_roles_sim",
    "run_tree_roles",
]

#: Every robot holds a view of every robot's claim, so a run holds N * N view entries. The
#: robots' own tables hold about 7 B per entry (a 2 B sequence number, the claim itself
#: being in the run's ledger; 2 B role count; 1 B own hop count; 2 bits per neighbour for
#: where it stands from the source); the peak resident memory of a whole run grew by about
#: 16 B per entry from N = 2,000 (154 MB) to N = 5,000 (483 MB), generated networks, the
#: messages in flight during the first flood included (44 B per entry before the ledger,
#: 70-80 B before the views were first compacted). Rounded up here: a refusal means
#: "clearly too big".
BYTES_PER_VIEW_ENTRY = 24


def check_assignment(
    robots: list[RolesRobot], live: list[bool] | None = None
) -> tuple[bool, bool, int]:
    """Observer check of a role assignment.

    ``live[i]`` False marks a crashed robot: its own frozen view does not count, and its
    role counts only as the live robots' views hold it (a claim they released, -1, holds
    no role: the live robots then share ``N - d`` roles and ``d`` roles stay free).

    Returns
    -------
    bijection : bool
        The roles held are one-to-one and every live robot holds one: a permutation of
        ``0..N-1`` when no claim was released.
    views_consistent : bool
        Every live robot's view equals the roles held.
    duplicated : int
        Number of roles held by more than one robot.
    """
    n = len(robots)
    alive = live if live is not None else [True] * n
    # a robot that crashed before it started (me = -1) never claimed a role: -1
    own = np.array([r.role_of(r.me) if r.me >= 0 else -1 for r in robots])
    live_robots = [r for r, a in zip(robots, alive, strict=True) if a]
    held = own.copy()
    dead = [i for i, a in enumerate(alive) if not a]
    if live_robots and dead:
        held[dead] = live_robots[0].role[dead]  # as the live robots see them (released: -1)
    counts = np.bincount(held[held >= 0], minlength=n)
    everyone = all(held[i] >= 0 for i, a in enumerate(alive) if a)
    bijection = bool(everyone and (counts <= 1).all() and counts.sum() == (held >= 0).sum())
    # one view at a time: all N views at once would be N * N int64s (0.8 GB at 10,000)
    consistent = all((r.role == held).all() for r in live_robots)
    return bijection, consistent, int((counts > 1).sum())


def released_robots(robots: list[RolesRobot], live: list[bool]) -> list[int]:
    """The robots whose claims the live robots released (presumed crashed), ascending:
    the union over the live robots' views (the same set in each once they are final)."""
    out: set[int] = set()
    for r, a in zip(robots, live, strict=True):
        if a:
            out.update(r.down)
    return sorted(out)


def run_roles_sim(
    placement: Placement,
    params: RolesParams,
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    preferences: np.ndarray | None = None,
    until: float = 600.0,
    progress: Callable[[float, float], None] | None = None,
) -> tuple[dict[str, Any], Simulation, Any]:
    """Run the role assignment on a placed network.

    Returns
    -------
    summary : dict
        ``robots, seed, bijection, views_consistent, final_time, periods, messages_sent,
        wall_s`` and more.
    sim, result
    """
    cfg = config if config is not None else placement.swarm_config(awake=True)
    check_memory("roles: view entries (N * N)", cfg.robots**2, BYTES_PER_VIEW_ENTRY)

    claims = ClaimLedger()  # one per run: every robot's view finds the claims there

    def factory(i: int) -> RolesRobot:
        return RolesRobot(params, None if preferences is None else preferences[i], claims)

    sim = Simulation(cfg, factory, seed=seed, positions=placement.positions)

    def all_final(s: Simulation) -> bool:
        return all(r.final for r, rb in zip(s.protocols, s.robots, strict=True) if not rb.crashed)

    start = time.perf_counter()
    if params.reference:
        result = sim.run(until=until, progress=progress)  # runs until nothing is in flight
    else:
        result = sim.run(until=until, stop_when=all_final, progress=progress)
    wall = time.perf_counter() - start
    robots = sim.protocols
    alive = [not rb.crashed for rb in sim.robots]
    bijection, consistent, duplicated = check_assignment(robots, alive)
    if params.reference:
        finished = all(r.done for r in robots)
    else:
        finished = all(r.final for r, a in zip(robots, alive, strict=True) if a)
    final_times = [r.final_time for r, a in zip(robots, alive, strict=True) if a]
    final_time = max(final_times) if finished else math.nan
    released = released_robots(robots, alive)
    m = result.metrics
    summary = {
        "robots": len(robots),
        "seed": seed,
        "crashed": alive.count(False),
        "mode": "reference" if params.reference else "default",
        "bijection": bijection,
        "views_consistent": consistent,
        "duplicated_roles": duplicated,
        # robots presumed crashed and released from the views: the live robots hold
        # N - len(released) roles, that many stay free
        "released": released,
        "roles_held": len(robots) - len(released),
        "finished": finished,
        "final_time": None if math.isnan(final_time) else float(final_time),
        "periods": None if math.isnan(final_time) else float(final_time / cfg.control_period),
        "messages_sent": m["messages_sent"],
        "message_copies": m["messages_copies"],
        "messages_by_kind": m["messages"],
        "yields": sum(r.yields for r in robots),
        "sim_time": result.sim_time,
        "stop_reason": result.stop_reason,
        "wall_s": round(wall, 6),
    }
    return summary, sim, result


def run_tree_roles(
    placement: Placement,
    params: TreeRolesParams,
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    preferences: np.ndarray | None = None,
    until: float = 600.0,
    progress: Callable[[float, float], None] | None = None,
    robot: type[TreeRolesRobot] = TreeRolesRobot,
) -> tuple[dict[str, Any], Simulation, Any]:
    """Run the tree role assignment (:mod:`protocols.roles.tree`) on a placed network.

    ``robot`` may be a subclass (the tests plant bugs in one to see the checks catch them).

    The run stops when every robot is final (or at ``until``). The observer checks that
    the robots' own roles are a permutation of ``0..N-1``; there are no views to compare
    (``views_consistent`` is None), and that every home holds the ticket of the robot that
    holds its role (``homes_agree``).

    Returns
    -------
    summary : dict
        ``robots, seed, bijection, homes_agree, finished, final_time, periods,
        messages_sent, message_copies, yields`` (tickets refused or sent on by a home),
        ``first_choice`` (robots holding their favourite role), ``leftovers`` (roles got by
        an any-role ticket), ``tree_depth, sim_time, wall_s`` and more.
    sim, result
    """
    cfg = config if config is not None else placement.swarm_config(awake=True)
    if cfg.faults.crashes:
        raise ConfigError(
            f"roles (tree): {len(cfg.faults.crashes)} robot crash(es) in the faults; the tree "
            "method does not survive crashes (a crashed robot cuts its subtree off): use the "
            "claims method"
        )

    def factory(i: int) -> TreeRolesRobot:
        return robot(params, None if preferences is None else preferences[i])

    sim = Simulation(cfg, factory, seed=seed, positions=placement.positions)

    def all_final(s: Simulation) -> bool:
        return all(r.final for r in s.protocols)

    start = time.perf_counter()
    result = sim.run(until=until, stop_when=all_final, progress=progress)
    wall = time.perf_counter() - start
    robots: list[TreeRolesRobot] = sim.protocols
    n = len(robots)
    own = np.array([r.own_role for r in robots])
    counts = np.bincount(own[own >= 0], minlength=n)
    bijection = bool((own >= 0).all() and (counts == 1).all())
    by_label = {r.label: r for r in robots if r.label >= 0}
    homes_agree = bijection and all(
        (home := by_label.get(role)) is not None and home.holder is not None and home.holder[1] == i
        for i, role in enumerate(own.tolist())
    )
    finished = all(r.final for r in robots)
    final_time = max(r.final_time for r in robots) if finished else math.nan
    m = result.metrics
    summary = {
        "robots": n,
        "seed": seed,
        "mode": "tree",
        "bijection": bijection,
        "views_consistent": None,
        "homes_agree": homes_agree,
        "finished": finished,
        "final_time": None if math.isnan(final_time) else float(final_time),
        "periods": None if math.isnan(final_time) else float(final_time / cfg.control_period),
        "messages_sent": m["messages_sent"],
        "message_copies": m["messages_copies"],
        "messages_by_kind": m["messages"],
        "yields": sum(r.refusals for r in robots),
        # how the roles were got: the favourite, and by an any-role ticket (a leftover)
        "first_choice": sum(r.rank == 0 for r in robots),
        "leftovers": sum(r.rank == -1 for r in robots),
        "tree_depth": _depth(robots, params.root),
        "sim_time": result.sim_time,
        "stop_reason": result.stop_reason,
        "wall_s": round(wall, 6),
    }
    return summary, sim, result


def _depth(robots: list[TreeRolesRobot], root: int) -> int:
    """The tree's depth (observer side: the robots' parent links, from the root)."""
    tree = nx.Graph((i, r.parent) for i, r in enumerate(robots) if r.parent >= 0)
    if root not in tree:
        return 0
    return max(nx.single_source_shortest_path_length(tree, root).values())
