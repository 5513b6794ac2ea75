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

    "No robot" means every live robot of the *part* the decision was made in: the robots
    the wave's root could reach at that instant through live robots of ``graph`` and
    links no partition of ``partitions`` cut. Robots that crashes or partitions cut off
    can be told nothing, and decide in their own part. A robot that adopts a decision of
    another part (told it after the cut healed; the event says ``adopted``) is recorded
    in :attr:`adopted`, not checked.

    Attributes
    ----------
    decided : dict
        Wave ``k`` -> ``(time, decision, robots of its part)`` at the root's commit.
    adopted : list of int
        The robots that adopted another part's decision.
    """

    def __init__(
        self, robots: int, graph: nx.Graph | None = None, partitions: tuple[Any, ...] = ()
    ) -> None:
        self.decision: dict[int, int] = {}
        self.count: dict[int, int] = {}
        self.robots = robots
        self.graph = graph
        self.partitions = tuple(partitions)
        self.first = math.nan
        self.early_commit = False
        self.decided: dict[Any, tuple[float, int, frozenset[int]]] = {}
        self.adopted: list[int] = []
        self._parts: tuple[Any, list[set[int]]] | None = None

    def on_event(self, sim: Simulation, event: TraceEvent) -> None:
        if event.kind == "commit":
            self._on_commit(sim, event)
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

    def _on_commit(self, sim: Simulation, event: TraceEvent) -> None:
        """Exact check at the instant of every commit: no robot of the decision's part
        may hold another argmax (the root's commit fixes the part; later commits of the
        same wave are checked against that part)."""
        decision = event.get("decision")
        if event.get("adopted"):
            self.adopted.append(event.robot)
            return
        k = event.get("k")
        if k not in self.decided:
            part = frozenset(self._reachable(sim, event.robot))
            self.decided[k] = (event.time, int(decision), part)
        part = self.decided[k][2]
        protocols, robots = sim.protocols, sim.robots
        if any(protocols[i].decision != decision for i in part if not robots[i].crashed):
            self.early_commit = True

    def parts(self, sim: Simulation) -> list[set[int]]:
        """The live robots, split where crashes and the partitions active now cut the
        network (observer side)."""
        now = sim.now
        crashed = frozenset(i for i, rb in enumerate(sim.robots) if rb.crashed)
        active = tuple(p for p in self.partitions if p.start <= now < p.end)
        key = (crashed, active)
        if self._parts is None or self._parts[0] != key:
            if (not crashed and not active) or self.graph is None:
                found = [set(range(len(sim.robots))) - crashed]
            else:
                live = nx.Graph(self.graph.subgraph(i for i in self.graph if i not in crashed))
                cut = [(a, b) for a, b in live.edges if any(p.cuts(a, b, now) for p in active)]
                live.remove_edges_from(cut)
                found = [set(c) for c in nx.connected_components(live)]
            self._parts = (key, found)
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
    is stalled: two groups locked against each other, or waves that wait for a robot
    that never answers. The robots' own time-outs get their time on top: a crash, or the
    start of a partition, moves the last progress to that time plus the silence
    time-out, the quiet time a cut-off part waits before it decides on its own and the
    wave fall-back (until then, waves may wait for the robots cut off), and once all
    robots agreed, failed waves may back off for up to twice the fall-back.

    Parameters
    ----------
    seconds : float
        The window in simulated seconds; 0 never stalls.
    params : ConsensusParams
        The robots' time-outs (``silence``, ``part_quiet``, ``wave_fallback``).
    partitions : tuple of Partition, optional
        The run's partitions (the observer knows the fault plan; the robots do not).
    """

    def __init__(
        self, seconds: float, params: ConsensusParams, partitions: tuple[Any, ...] = ()
    ) -> None:
        self.window = seconds
        self.crash_grace = params.silence + params.part_quiet + params.wave_fallback
        self._cuts = sorted(p.start for p in partitions)  # partition starts not yet passed
        self.agreed_grace = 2 * params.wave_fallback
        self.best = (-1.0, -1)  # records: largest agreeing share, committed robots
        self.last = 0.0
        self.crashes = 0
        self.stalled = False

    def check(
        self, now: float, agreeing: float, committed: int, crashes: int, agreed: bool
    ) -> bool:
        """Whether the run has stalled by ``now`` (call once per control period)."""
        if self.window <= 0:
            return False
        if crashes > self.crashes:
            self.crashes = crashes
            self.last = max(self.last, now + self.crash_grace)
        while self._cuts and self._cuts[0] <= now:
            self.last = max(self.last, self._cuts.pop(0) + self.crash_grace)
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
        protocols, crashed = sim.protocols, [rb.crashed for rb in sim.robots]
        for _, decision, part in watch.decided.values():
            # every live robot of the part a decision was made in holds it, committed or
            # not yet told (a robot of another part that adopted it later may not have)
            for i in part:
                r = protocols[i]
                if crashed[i] or r.adopted:
                    continue
                if r.decision != decision or r.committed not in (-1, decision):
                    self.early_commit = True  # a robot committed while some argmax differs
                    return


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

    watch = AgreementWatch(cfg.robots, placement.graph, cfg.faults.partitions)
    sim = Simulation(cfg, factory, seed=seed, positions=placement.positions, observers=(watch,))
    edges = np.array(sorted(placement.graph.edges), dtype=np.int64).reshape(-1, 2)
    metrics = ConsensusMetrics()

    stalls = ConsensusStall(stall, params, cfg.faults.partitions)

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
    parts = decided_parts(sim, watch)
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
        "parts": parts,
        "messages_sent": result.metrics["messages_sent"],
        "messages_by_kind": result.metrics["messages"],
        "updates": sum(r.updates for r in robots),
        "sim_time": result.sim_time,
        "stop_reason": "stalled" if stalls.stalled else result.stop_reason,
        "wall_s": round(wall, 6),
    }
    return summary, sim, result, metrics


def decided_parts(sim: Simulation, watch: AgreementWatch) -> list[dict[str, Any]]:
    """One record per decision the live robots committed: the robots (those that adopted
    it from another part listed apart), the decision, when its root decided and when the
    last robot committed; then the live robots that never committed, if any (observer
    side). One connected part per decision unless a partition healed in between."""
    live = _live(sim)
    out: list[dict[str, Any]] = []
    by_wave: dict[Any, list[ConsensusRobot]] = {}
    for r in live:
        if r.committed >= 0:
            by_wave.setdefault(r.commit_wave, []).append(r)
    for k in sorted(by_wave):
        members = by_wave[k]
        decided = watch.decided.get(k)
        out.append(
            {
                "robots": sorted(r.me for r in members if not r.adopted),
                "adopted": sorted(r.me for r in members if r.adopted),
                "decision": int(members[0].committed),
                "decided_at": None if decided is None else float(decided[0]),
                "commit_time": float(max(r.commit_time for r in members)),
            }
        )
    waiting = sorted(r.me for r in live if r.committed < 0)
    if waiting:
        none = {"decision": None, "decided_at": None, "commit_time": None}
        out.append({"robots": waiting, "adopted": [], **none})
    return out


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
