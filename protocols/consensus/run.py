"""Run the consensus protocols on a fixed network and measure them (observer side).

The observer reads every robot's state to measure (groups, entropy, agreement, commits);
it never feeds anything back to the robots.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from protocols.consensus.protocol import ConsensusParams, ConsensusRobot
from protocols.rules import group_sizes
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.networks import Placement
from swarm_des.simulation import Simulation
from swarm_des.trace import Observer, TraceEvent

__all__ = ["AgreementWatch", "ConsensusMetrics", "ConsensusStall", "run_consensus_sim"]

#: Simulated seconds without progress before the observer ends a run as stalled (see
#: :class:`ConsensusStall`): 40 control periods. Normal runs on 30-1, 100-1 and 500-1
#: (d = 2, 10, 30, 10 seeds each) never went longer than 16 periods between two records;
#: a run stalled 77:23 costs about a second of wall time per simulated second at 100 robots.
STALL_SECONDS = 2.0


class AgreementWatch(Observer):
    """Exact time of first global agreement, from the robots' state-change events, and an
    exact check, at every commit event, that no robot's argmax differs from the commit.

    "No robot" means every live robot the committer can still reach through live robots
    of ``graph``: robots that crashes cut off for good can never be told anything."""

    def __init__(self, robots: int, graph: nx.Graph | None = None) -> None:
        self.decision: dict[int, int] = {}
        self.count: dict[int, int] = {}
        self.robots = robots
        self.graph = graph
        self.first = math.nan
        self.early_commit = False
        self._parts: tuple[frozenset[int], list[set[int]]] | None = None

    def on_event(self, sim: Simulation, event: TraceEvent) -> None:
        if event.kind == "commit":
            # exact check at the instant of every commit: no live robot's argmax may differ
            decision = event.get("decision")
            others = self._reachable(sim, event.robot)
            if any(sim.protocols[i].decision != decision for i in others):
                self.early_commit = True
            return
        if not math.isnan(self.first):
            return
        if event.kind == "crash":
            # a crashed robot is out of the agreement (crash-stop): one robot fewer to agree
            self.robots -= 1
            old = self.decision.pop(event.robot, None)
            if old is not None:
                self.count[old] -= 1
            if self.robots > 0 and self.robots in self.count.values():
                self.first = event.time
            return
        if event.kind != "state":
            return
        label = str(event.get("state"))
        if not label.startswith("d"):
            return
        new = int(label[1:])
        if sim.robots[event.robot].crashed:
            return
        old = self.decision.get(event.robot)
        if old is not None:
            self.count[old] -= 1
        self.decision[event.robot] = new
        self.count[new] = self.count.get(new, 0) + 1
        if self.count[new] == self.robots:
            self.first = event.time

    def parts(self, sim: Simulation) -> list[set[int]]:
        """The live robots, split where crashes cut the network (observer side)."""
        crashed = frozenset(i for i, rb in enumerate(sim.robots) if rb.crashed)
        if self._parts is None or self._parts[0] != crashed:
            if not crashed or self.graph is None:
                found = [set(range(len(sim.robots))) - crashed]
            else:
                live = self.graph.subgraph(i for i in self.graph if i not in crashed)
                found = [set(c) for c in nx.connected_components(live)]
            self._parts = (crashed, found)
        return self._parts[1]

    def _reachable(self, sim: Simulation, robot: int) -> list[int]:
        """The live robots connected to ``robot`` through live robots."""
        return sorted(next((c for c in self.parts(sim) if robot in c), ()))


class ConsensusStall:
    """Ends a run that makes no progress (observer side: the robots are told nothing).

    (Not :class:`swarm_des.stall.StallWatch`, whose key must merely stay the same: here
    progress is a *record*, so a border that flickers back and forth is no progress, and
    the robots' own time-outs extend the window.)

    Progress is a new record of the largest same-decision count among the live robots, or
    of the number of committed robots. A run with neither for ``seconds``
    is stalled: two groups locked against each other, or a part that crashes cut off and
    that can never commit (its waves cannot reach a majority). The robots' own time-outs
    get their time on top: a crash moves the last progress to the crash plus the silence
    time-out and the wave fall-back (until then, waves may wait for the crashed robot),
    and once all robots agreed, failed waves may back off for up to twice the fall-back.

    Parameters
    ----------
    seconds : float
        The window in simulated seconds; 0 never stalls.
    params : ConsensusParams
        The robots' time-outs (``silence``, ``wave_fallback``).
    """

    def __init__(self, seconds: float, params: ConsensusParams) -> None:
        self.window = seconds
        self.crash_grace = params.silence + params.wave_fallback
        self.agreed_grace = 2 * params.wave_fallback
        self.best = (-1.0, -1)  # records: largest agreeing share, committed robots
        self.last = 0.0
        self.crashes = 0
        self.stalled = False

    def check(self, now: float, agreeing: float, committed: int, crashes: int, agreed: bool) -> bool:
        """Whether the run has stalled by ``now`` (call once per control period)."""
        if self.window <= 0:
            return False
        if crashes > self.crashes:
            self.crashes = crashes
            self.last = max(self.last, now + self.crash_grace)
        share, done = self.best
        if agreeing > share or committed > done:
            self.best = (max(share, agreeing), max(done, committed))
            self.last = max(self.last, now)
        limit = self.window + (self.agreed_grace if agreed else 0.0)
        self.stalled = now - self.last > limit
        return self.stalled


@dataclass
class ConsensusMetrics:
    """What the observer measured, sampled every control period."""

    times: list[float] = field(default_factory=list)
    groups: list[int] = field(default_factory=list)
    entropy_sum: list[float] = field(default_factory=list)
    agreeing: list[float] = field(default_factory=list)
    first_agreement_time: float = math.nan  # set from AgreementWatch at the end
    early_commit: bool = False

    def sample(self, sim: Simulation, edges: np.ndarray, watch: AgreementWatch) -> None:
        """Measure the swarm now (``watch`` tells which robots crashes cut apart)."""
        robots = [r for r, rb in zip(sim.protocols, sim.robots, strict=True) if not rb.crashed]
        dec = np.array([r.decision for r in robots])
        if (dec < 0).any():
            return  # not every robot has started yet
        _, count = group_sizes(edges, np.array([r.decision for r in sim.protocols]))
        self.times.append(sim.now)
        self.groups.append(count)
        self.entropy_sum.append(_entropy_sum([r.p for r in robots if r.p is not None]))
        self.agreeing.append(float(np.bincount(dec).max() / len(dec)))
        for part in watch.parts(sim):
            members = [sim.protocols[i] for i in part]
            committed = {r.committed for r in members if r.committed >= 0}
            if committed and (
                len(committed) > 1 or any(r.decision not in committed for r in members)
            ):
                self.early_commit = True  # a robot committed while some argmax differs


def _entropy_sum(rows: list[np.ndarray]) -> float:
    """Sum of the rows' entropies in bits (:func:`protocols.rules.entropy` of each, in one
    array operation: the observer samples every period and per-row calls added up)."""
    if not rows:
        return 0.0
    m = np.array(rows, dtype=float)
    safe = np.where(m > 0, m, 1.0)  # zero entries add nothing (log2(1) = 0)
    return float(-(m * np.log2(safe)).sum())


def run_consensus_sim(
    placement: Placement,
    params: ConsensusParams,
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    initial: np.ndarray | None = None,
    stubborn: dict[int, tuple[int, int]] | None = None,
    forced: dict[int, int] | None = None,
    until: float = 600.0,
    progress: Callable[[float, float], None] | None = None,
    robot_type: type[ConsensusRobot] = ConsensusRobot,
    stall: float = STALL_SECONDS,
) -> tuple[dict[str, Any], Simulation, Any, ConsensusMetrics]:
    """Run the free-running consensus on a placed network.

    ``stubborn`` maps a robot to ``(option, k)`` and ``forced`` a robot to its forced option
    as in the reference's experiments (see :class:`protocols.consensus.protocol.ConsensusRobot`).
    With ``initial`` given, the forced options are applied to its raw rows' robots by
    :func:`protocols.rules.initial_preferences` instead: pass them there.
    ``robot_type`` replaces the robot class (tests inject broken variants to show the
    observer catches them). A run without progress for ``stall`` simulated seconds ends
    with ``stop_reason`` "stalled" (:class:`ConsensusStall`; 0 = run on to ``until``).

    Returns
    -------
    summary : dict
        ``robots, decisions, seed, agreement, decision, first_agreement_time, commit_time,
        periods, messages_sent, wall_s`` and more.
    sim, result, metrics
        The simulation, its RunResult and the observer's measurements.
    """
    cfg = config if config is not None else placement.swarm_config(awake=True)
    stub, force = stubborn or {}, forced or {}
    _check_robot_ids(cfg.robots, stubborn=stub, forced=force)

    def factory(i: int) -> ConsensusRobot:
        row = None if initial is None else initial[i]
        return robot_type(params, row, stub.get(i), force.get(i))

    watch = AgreementWatch(cfg.robots, placement.graph)
    sim = Simulation(cfg, factory, seed=seed, positions=placement.positions, observers=(watch,))
    edges = np.array(sorted(placement.graph.edges), dtype=np.int64).reshape(-1, 2)
    metrics = ConsensusMetrics()

    stalls = ConsensusStall(stall, params)

    def observe(s: Simulation) -> bool:
        metrics.sample(s, edges, watch)
        live = _live(s)
        if all(r.committed >= 0 for r in live):
            return True
        if not metrics.agreeing:
            return False  # not every robot has started
        committed = sum(r.committed >= 0 for r in live)
        crashes = len(s.protocols) - len(live)
        agreed = not math.isnan(watch.first)
        return stalls.check(s.now, metrics.agreeing[-1], committed, crashes, agreed)

    start = time.perf_counter()
    if not math.isfinite(until) and not stall > 0:
        raise ConfigError("run_consensus_sim: an infinite run needs the stall stop (stall > 0)")
    # (an infinite run is no kernel time limit: the stall stop in ``observe`` ends it)
    horizon = until if math.isfinite(until) else None
    result = sim.run(until=horizon, stop_when=observe, progress=progress)
    wall = time.perf_counter() - start
    robots = _live(sim)  # crashed robots are out of the agreement (crash-stop faults)
    done = all(r.committed >= 0 for r in robots)
    decisions = {r.committed for r in robots}
    commit_time = max(r.commit_time for r in robots) if done else math.nan
    metrics.first_agreement_time = watch.first
    summary = {
        "robots": len(sim.protocols),
        "crashed": len(sim.protocols) - len(robots),
        "decisions": params.decisions,
        "seed": seed,
        "mode": "async",
        "agreement": bool(done and len(decisions) == 1),
        "decision": int(next(iter(decisions))) if done and len(decisions) == 1 else None,
        "first_agreement_time": _num(metrics.first_agreement_time),
        "commit_time": _num(commit_time),
        "periods": _num(commit_time / cfg.control_period),
        "first_agreement_periods": _num(metrics.first_agreement_time / cfg.control_period),
        "early_commit": metrics.early_commit or watch.early_commit,
        "messages_sent": result.metrics["messages_sent"],
        "messages_by_kind": result.metrics["messages"],
        "updates": sum(r.updates for r in robots),
        "sim_time": result.sim_time,
        "stop_reason": "stalled" if stalls.stalled else result.stop_reason,
        "wall_s": round(wall, 6),
    }
    return summary, sim, result, metrics


def _check_robot_ids(n: int, **tables: dict[int, Any]) -> None:
    """Every robot named in a table (stubborn, forced) must exist."""
    for name, table in tables.items():
        bad = sorted(i for i in table if not 0 <= i < n)
        if bad:
            raise ValueError(f"{name}: robots {bad} do not exist (the swarm has {n}: 0..{n - 1})")


def _live(sim: Simulation) -> list[ConsensusRobot]:
    """The robots that have not crashed (observer side)."""
    return [r for r, rb in zip(sim.protocols, sim.robots, strict=True) if not rb.crashed]


def _num(x: float) -> float | None:
    return None if math.isnan(x) else float(x)
