"""Running a mission: set-up, the observer's global predicates, and the measured outcome."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocols.aggregation.protocol import quiet_wait
from protocols.aggregation.run import arena_side, choose_seeds
from protocols.loop_formation.protocol import absent_wait
from protocols.loop_formation.run import loop_formed
from protocols.missions.protocol import (
    FULL,
    FULL_TREE,
    LOOP_FIRST,
    LOOP_FIRST_WAVE,
    MissionPlan,
    MissionRobot,
    cycle_stages,
    mission_factory,
    shape_outlines,
    shape_targets,
    stage_spec,
)
from protocols.rules.loop_measure import (
    angle_errors,
    loop_cycle,
    loop_is_simple,
    roles_in_order,
    turning_number,
)
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.shapes import Shape
from swarm_des.simulation import Simulation
from swarm_des.stall import StallWatch
from swarm_des.trace import RunResult

#: Stage lists of the missions by name.
_MISSIONS = {
    "full": FULL,
    "full-tree": FULL_TREE,
    "loop-first": LOOP_FIRST,
    "loop-first-wave": LOOP_FIRST_WAVE,
}

__all__ = ["MissionOutcome", "MissionWatch", "mission_config", "run_mission"]


def mission_config(
    robots: int, shapes: Sequence[Shape], spacing: float = 0.52, **overrides: Any
) -> SwarmConfig:
    """The demos' arena (side 8 (N/30)^(1/1.3)), grown if a target shape would not fit."""
    side = arena_side(robots)
    for s in shapes:
        pts = s.scaled(spacing)
        d = pts[:, None, :] - pts[None, :, :]
        side = max(side, float(np.sqrt((d * d).sum(axis=2).max())) + 3.0)
    fields: dict[str, Any] = {"robots": robots, "arena": (round(side, 3), round(side, 3))}
    fields.update(overrides)
    return SwarmConfig(**fields)


class MissionWatch:
    """Observer (a ``stop_when`` hook): when each stage's global predicate first held.

    It reads the robots' states only to measure; it stops the run when every robot has
    finished the mission and nothing is left to acknowledge.
    """

    def __init__(self, plan: MissionPlan) -> None:
        self.plan = plan
        self.first: dict[str, float] = {}

    def __call__(self, sim: Simulation) -> bool:
        # the crashed robots are out of the mission: the predicates are over the live ones
        robots = _live(sim)
        for k, name in enumerate(self.plan.stages):
            if name not in self.first and self._holds(sim, robots, k, name):
                self.first[name] = sim.now
        return all(r.finished for r in robots)

    def progress(self, sim: Simulation) -> tuple[Any, ...]:
        """The stall detector's key: what counts as progress of every live robot.

        A robot's stage index and whether it started it, and within the stage what only
        moves forward when the stage does: the loop links of a robot on the loop (a free
        robot's wandering and climbing come and go without progress), the phase of a
        reshaping robot and the initiator's wave count (a blocked loop stops its waves), the
        state label of the other stages (votes, roles, groups).
        """
        key: list[Any] = []
        for r, ctx in zip(sim.protocols, sim.robots, strict=True):
            if ctx.crashed:
                key.append(None)
                continue
            mark: Any = ctx.state
            if r.inner is not None and r.started and r.kind == "loop":
                st = r.inner.stage
                mark = (st.left, st.right) if st.state in ("on-loop", "done") else None
            elif r.inner is not None and r.started and r.kind == "reshape":
                # a phase can take minutes on a large loop: the initiator's waves going
                # round count as progress (a blocked loop stops them)
                st = r.inner.stage
                mark = (st.phase, st.relay.started if st.initiator else 0)
            key.append((r.index, r.started, mark))
        return tuple(key)

    def grace(self, sim: Simulation) -> float:
        """The stall detector's grace: what the stage under way may wait unchanged.

        Aggregation ends on its own by the quiet-group rule only after a dominant group has
        stayed unchanged for ``quiet_factor`` times the mean time a free robot needs to
        find it; the last free robot's search alone can outlast the stall limit in a large
        arena (300 robots: one robot searched for more than 300 s while 299 waited). The
        wait is longest for the smallest dominant group, just over half the swarm. Loop
        formation likewise waits :func:`absent_wait` for robots that have not joined."""
        stage = self.stalled_stage(sim)
        name = "" if stage is None else stage.partition("@")[0]
        if name.startswith("aggregate"):
            wait = quiet_wait(self.plan.aggregation, sim.config, sim.config.robots // 2 + 1)
        elif name == "loop":
            wait = absent_wait(self.plan.loop, sim.config, sim.config.robots)
        else:
            return 0.0
        return wait if math.isfinite(wait) else 0.0

    def stalled_stage(self, sim: Simulation) -> str | None:
        """The earliest stage a live robot has not finished (what the stall holds up)."""
        live = [r for r, ctx in zip(sim.protocols, sim.robots, strict=True) if not ctx.crashed]
        open_ = [r.index for r in live if not r.finished]
        return self.plan.stages[min(open_)] if open_ else None

    def _holds(self, sim: Simulation, robots: list[MissionRobot], k: int, name: str) -> bool:
        # Each stage's global predicate over what every robot holds now, whether it is still
        # in the stage or already past it; robots not yet in the stage make it false.
        name = name.partition("@")[0]
        if name in ("aggregate", "aggregate-loop"):
            if any(r.index > k for r in robots):
                return True
            if any(r.index != k for r in robots):
                return False
            gids = {r.inner.gid for r in robots}
            return len(gids) == 1 and -1 not in gids
        if any(r.index < k or (r.index == k and not r.started) for r in robots):
            return False
        n = len(robots)
        if name in ("decide", "decide-loop"):
            return len({_decision(r, k) for r in robots}) == 1
        if name == "order":
            return all(r.order >= 0 for r in robots)
        if name == "roles-loop":
            return len({_offset(r, k) for r in robots}) == 1
        if name == "roles":
            return sorted(_role(r, k, i) for i, r in enumerate(robots)) == list(range(n))
        if name == "tree-roles":
            if any(r.index > k for r in robots):
                return True  # a robot moves on only on Done, once every robot knows its role
            holders = [r.inner.holder[1] for r in robots if r.inner.holder is not None]
            return sorted(holders) == list(range(n))
        if name == "ring-roles":
            if any(r.role < 0 for r in robots):
                return False
            return roles_in_order(
                loop_cycle([r.right for r in robots], 0), [r.role for r in robots], n
            )
        if name == "loop":
            if len(robots) < len(sim.robots):
                return _live_loop_formed(robots, k)
            return loop_formed([_LoopView(r, k) for r in robots], [r.role for r in robots])
        if name == "reshape":
            err = _angle_errors(sim, robots, self.plan)
            return float(err.max()) < self.plan.reshape.threshold
        return False


def _live(sim: Simulation) -> list[MissionRobot]:
    """The protocols of the robots that have not crashed (observer side)."""
    return [p for p, ctx in zip(sim.protocols, sim.robots, strict=True) if not ctx.crashed]


def _live_loop_formed(robots: list[MissionRobot], k: int) -> bool:
    """One loop of all live robots, consistent both ways, roles rising with one wrap."""
    views = {r.robot_id: _LoopView(r, k) for r in robots}
    if any(v.state not in ("on-loop", "done") for v in views.values()):
        return False
    if any(views.get(v.right) is None or views[v.right].left != i for i, v in views.items()):
        return False
    cycle = _live_cycle({i: v.right for i, v in views.items()})
    if len(cycle) != len(views):
        return False
    # roles before the done wave renumbered them (a gap where a robot crashed), or after
    by_id = {r.robot_id: r for r in robots}
    roles = [by_id[i].role if by_id[i].index != k else by_id[i].inner.stage.role for i in cycle]
    return sum(b < a for a, b in zip(roles, roles[1:] + roles[:1], strict=True)) == 1


def _live_cycle(right: dict[int, int]) -> list[int]:
    """Walk right from the smallest live id until the walk closes (or leaves the live set)."""
    if not right:
        return []
    start = min(right)
    seen, node = [start], right[start]
    while node != start and node in right and node not in seen:
        seen.append(node)
        node = right[node]
    return seen if node == start else []


def _decision(r: MissionRobot, k: int) -> int:
    return int(r.inner.decision) if r.index == k else r.decision


def _offset(r: MissionRobot, k: int) -> int:
    if r.index == k:
        return (int(r.inner.decision) - r.order) % len(r.plan.targets[0])
    return r.offset


def _role(r: MissionRobot, k: int, i: int) -> int:
    return int(r.inner.role[i]) if r.index == k else r.role


class _LoopView:
    """A robot's loop state for :func:`loop_formed`, in the loop stage or past it."""

    def __init__(self, r: MissionRobot, k: int) -> None:
        if r.index == k:
            st = r.inner.stage
            self.state, self.left, self.right = st.state, st.left, st.right
        else:
            self.state, self.left, self.right = "done", r.left, r.right


def _target(plan: MissionPlan, r: MissionRobot) -> float:
    # while reshaping, the stage's own role and size (a resize wave may have renumbered it)
    if r.kind == "reshape" and r.inner is not None:
        st = r.inner.stage
        return float(st.targets[st.role])
    return plan.targets_for(max(r.decision, 0), r.size)[r.role]


def _angle_errors(sim: Simulation, robots: list[MissionRobot], plan: MissionPlan) -> np.ndarray:
    targets = np.array([_target(plan, r) for r in robots])
    pos = sim.world.positions(sim.now)
    left, right = [_side(r, "left") for r in robots], [_side(r, "right") for r in robots]
    if len(robots) < len(sim.robots):
        # crashed robots: the live ones renumbered (a neighbour that is not live: no angle)
        at = {r.robot_id: k for k, r in enumerate(robots)}
        if any(i not in at for i in left + right):
            return np.full(len(robots), np.inf)
        return angle_errors(
            pos[[r.robot_id for r in robots]],
            [at[i] for i in left],
            [at[i] for i in right],
            targets,
        )
    return angle_errors(pos, left, right, targets)


def _side(r: MissionRobot, side: str) -> int:
    # while reshaping, the stage's own neighbours (a bridge may have replaced one)
    if r.kind == "reshape" and r.inner is not None:
        return int(getattr(r.inner.stage, side))
    return int(getattr(r, side))


@dataclass
class MissionOutcome:
    """What a mission achieved (observer measurements) and its records."""

    completed: bool
    shape: str | None
    decided: int
    final_angle_error: float | None
    roles_in_order: bool
    simple: bool
    stage_times: dict[str, dict[str, float | None]]
    result: RunResult
    order: list[int] = field(default_factory=list)
    by_role: list[int] = field(default_factory=list)  # by_role[k]: the robot of role k
    mission: str = "full"
    stall: dict[str, Any] = field(default_factory=dict)  # the stall detector's report
    live: int = 0  # robots that did not crash
    turning: int = 0  # how many times the final loop winds round (1: reshapable)


def run_mission(
    shapes: Sequence[Shape],
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    plan: MissionPlan | None = None,
    seed_fraction: float = 0.1,
    until: float = 3000.0,
    progress: Callable[[float, float], None] | None = None,
    mission: str = "full",
    observers: Sequence[Any] = (),
    cycles: int = 1,
    stall: float = 300.0,
) -> MissionOutcome:
    """Run the ``full`` mission with the given shape options (all of ``N`` nodes).

    Parameters
    ----------
    shapes : sequence of Shape
        The options the swarm decides among; ``shapes[0].n`` is the number of robots.
    seed : int
    config : SwarmConfig, optional
        Default: :func:`mission_config`.
    plan : MissionPlan, optional
        Default: the stages of :data:`~protocols.missions.protocol.FULL` with default parameters.
    seed_fraction : float
        Fraction of aggregation seed robots (the reference's 10 %).
    until : float
        Simulated-time cap.
    mission : {"full", "full-tree", "loop-first", "loop-first-wave"}
        Which stages (when ``plan`` is not given); ``full-tree`` is ``full`` with the tree
        role assignment (refused with crash faults).
    observers : sequence of Observer
        Extra observers of the run (e.g. a benchmark's wall clock).
    cycles : int
        Repeat the mission this many times, each from where the last one ended.
    stall : float
        The stall limit: the run ends with ``stop_reason: stalled`` once no live robot has
        made progress (:meth:`MissionWatch.progress`) for this many simulated seconds.
    """
    n = shapes[0].n
    if config is None:
        config = mission_config(n, shapes)
    stages = plan.stages if plan is not None else _MISSIONS[mission]
    fragile = [s for s in stages if not stage_spec(s).crash_safe]
    if config.faults.crashes and fragile:
        raise ConfigError(
            f"mission {mission}: {len(config.faults.crashes)} robot crash(es) in the faults; "
            f"the {fragile[0]} stage does not survive crashes (for role assignment, plan the "
            "claims stage, roles)"
        )
    if plan is None:
        targets, names = shape_targets(shapes)
        plan = MissionPlan(
            targets=targets,
            names=names,
            stages=cycle_stages(_MISSIONS[mission], cycles),
            seeds=choose_seeds(n, seed_fraction, seed),
            outlines=shape_outlines(shapes),
        )
    sim = Simulation(config, mission_factory(plan), seed=seed, observers=observers)
    watch = MissionWatch(plan)
    stalls = StallWatch(watch.progress, stall, watch.stalled_stage, grace=watch.grace)
    result = sim.run(until=until, stop_when=watch, progress=progress, stall=stalls)
    out = summarise(sim, plan, watch, result, mission)
    out.stall = stalls.report()
    return out


def summarise(
    sim: Simulation,
    plan: MissionPlan,
    watch: MissionWatch,
    result: RunResult,
    mission: str = "full",
) -> MissionOutcome:
    """Measure the end state and collect the stage times from the trace.

    Crashed robots are out of the mission: it is complete when every live robot finished,
    in one simple loop in role order, at the shape for as many robots as are live.
    """
    robots = _live(sim)
    n = len(robots)
    finished = all(r.finished for r in robots)
    decisions = {r.decision for r in robots}
    decided = decisions.pop() if len(decisions) == 1 else -1
    err: float | None = None
    in_order = simple = False
    turning = 0
    order: list[int] = []
    if robots and all(r.left >= 0 and r.right >= 0 and r.role >= 0 for r in robots):
        order = _live_cycle({r.robot_id: r.right for r in robots})
        in_order = roles_in_order(order, {r.robot_id: r.role for r in robots}, n)
        pos = sim.world.positions(sim.now)
        simple = loop_is_simple(pos, order)
        turning = turning_number(pos, order)
        if decided >= 0:
            err = float(_angle_errors(sim, robots, plan).max())
    completed = bool(
        finished
        and decided >= 0
        and in_order
        and simple
        and err is not None
        and err < plan.reshape.threshold
    )
    return MissionOutcome(
        completed=completed,
        shape=plan.names[decided] if decided >= 0 else None,
        decided=decided,
        final_angle_error=err,
        roles_in_order=in_order,
        simple=simple,
        turning=turning,
        stage_times=stage_times(result, plan, watch),
        result=result,
        order=order,
        by_role=[r.robot_id for r in sorted(robots, key=lambda r: r.role)] if in_order else [],
        mission=mission,
        live=n,
    )


def stage_times(
    result: RunResult, plan: MissionPlan, watch: MissionWatch
) -> dict[str, dict[str, float | None]]:
    """Per stage: first start, first and last robot detection (end), observer's first hold."""
    starts: dict[str, list[float]] = {s: [] for s in plan.stages}
    ends: dict[str, list[float]] = {s: [] for s in plan.stages}
    for e in result.trace:
        if e.kind == "stage_start":
            starts[str(e.get("stage"))].append(e.time)
        elif e.kind == "stage_end":
            ends[str(e.get("stage"))].append(e.time)
    out: dict[str, dict[str, float | None]] = {}
    for s in plan.stages:
        out[s] = {
            "start": min(starts[s]) if starts[s] else None,
            "observer_done": watch.first.get(s),
            "first_detected": min(ends[s]) if ends[s] else None,
            "end": max(ends[s]) if ends[s] else None,
        }
    return out


def _round(x: float | None) -> float | None:
    return None if x is None or math.isnan(x) else round(x, 3)
