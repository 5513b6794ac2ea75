"""Running ordered loop formation alone: given roles, random start, measured outcome."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols.loop_formation.protocol import LoopFormationParams, LoopFormationProtocol
from protocols.rules.loop_measure import loop_cycle, loop_is_simple, roles_in_order, turning_number
from swarm_des.config import SwarmConfig
from swarm_des.simulation import Simulation
from swarm_des.trace import RunResult

__all__ = [
    "LoopFormationOutcome",
    "LoopSample",
    "loop_arena_side",
    "loop_formed",
    "packed_positions",
    "run_loop_formation",
]


#: The demos' arena is at least this many times the diameter of a round loop of N robots.
LOOP_ROOM = 1.2


def loop_arena_side(robots: int, spacing: float = LoopFormationParams.spacing) -> float:
    """Side of the square arena of the demos for ``robots`` robots.

    8 (N/30)^(1/1.3), as in the other demos, or :data:`LOOP_ROOM` times the diameter of a
    round loop of N robots ``spacing`` apart (N spacing / pi) where that is larger. The first
    grows as N^0.77 and the loop as N: the second takes over from about 110 robots on, and
    from about 240 on a round loop would not fit the first at all (at 1,000 robots it is
    165.5 across and the first side 118.7, shorter than a quarter of the loop's length; the
    loop formed there compressed and wound round twice, seed 0). Up to 100 robots (the
    30- and 100-robot demos) the side is as before.
    """
    base = 8.0 * (robots / 30.0) ** (1.0 / 1.3)
    return round(max(base, LOOP_ROOM * robots * spacing / math.pi), 3)


def packed_positions(
    robots: int,
    centre: tuple[float, float],
    spacing: float = LoopFormationParams.spacing,
    *,
    rng: np.random.Generator,
    noise: float = 0.02,
) -> np.ndarray:
    """Robots packed on a triangular grid of side ``spacing``, the ``robots`` grid points
    closest to ``centre``, each nudged by normal noise of deviation ``noise``: a gathered
    network, where a mission's loop stage starts."""
    half = int(math.sqrt(robots)) + 3
    grid = sorted(
        ((i + 0.5 * (j % 2)) * spacing, j * spacing * math.sqrt(3) / 2)
        for i in range(-half, half + 1)
        for j in range(-half, half + 1)
    )
    grid = sorted(grid, key=lambda p: p[0] ** 2 + p[1] ** 2)[:robots]
    return np.array(grid) + centre + rng.normal(0.0, noise, (robots, 2))


def loop_formed(stages: list[Any], roles: list[int]) -> bool:
    """Observer predicate: one loop of all robots, consistent both ways, in role order."""
    n = len(stages)
    if any(s.state not in ("on-loop", "done") for s in stages):
        return False
    right = [s.right for s in stages]
    if any(stages[r].left != i for i, r in enumerate(right)):
        return False
    return roles_in_order(loop_cycle(right, 0), roles, n)


@dataclass(frozen=True)
class LoopSample:
    """The founder's loop at one moment of a run (observer's view)."""

    time: float
    size: int  # robots on the founder's loop (0 before it closes)
    turning: int  # how many times it winds round (0 below 3 robots)
    simple: bool  # it does not cross itself


def _sample(sim: Simulation, founder: int) -> LoopSample:
    right = [s.right if s.right >= 0 else None for s in (p.stage for p in sim.protocols)]
    cycle = loop_cycle(right, founder)
    if len(cycle) < 3:
        return LoopSample(sim.now, len(cycle), 0, False)
    pos = sim.world.positions(sim.now)
    return LoopSample(sim.now, len(cycle), turning_number(pos, cycle), loop_is_simple(pos, cycle))


@dataclass
class LoopFormationOutcome:
    """What a loop-formation run achieved, measured by the observer."""

    completed: bool
    observer_time: float | None  # the loop first held all robots in role order
    detect_time: float | None  # the founder learnt it (counting wave back)
    end_time: float | None  # the last robot stopped
    simple: bool
    turning: int  # how many times the loop winds round (1: can be reshaped)
    sides: tuple[float, float, float]  # min, mean, max side at the end
    result: RunResult
    right: list[int]
    left: list[int]
    samples: list[LoopSample]  # every ``sample_every`` seconds (empty if 0)


class _FormedWatch:
    def __init__(self, roles: list[int]) -> None:
        self.roles = roles
        self.first: float | None = None

    def __call__(self, sim: Simulation) -> bool:
        stages = [p.stage for p in sim.protocols]
        if self.first is None and loop_formed(stages, self.roles):
            self.first = sim.now
        return all(s.finished and not s.hop_pending and s.set_left is None for s in stages)


def run_loop_formation(
    robots: int,
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    params: LoopFormationParams | None = None,
    roles: list[int] | None = None,
    positions: Any = None,
    until: float = 900.0,
    sample_every: float = 0.0,
) -> LoopFormationOutcome:
    """Form an ordered loop of ``robots`` robots with given (default: random) roles.

    Parameters
    ----------
    robots : int
    seed : int
        Root seed (also draws the default roles).
    config : SwarmConfig, optional
        Default: the demos' arena side 8 (N/30)^(1/1.3), everyone awake at t=0 (the stage
        disperses by itself).
    params : LoopFormationParams, optional
    roles : list of int, optional
        ``roles[i]`` is robot i's role: a permutation of 0..N-1.
    positions : array_like, optional
        Initial positions (default uniform in the arena).
    until : float
        Simulated-time cap.
    sample_every : float
        If > 0, the observer samples the founder's loop (size, turning, simple) every this
        many simulated seconds while it grows (``LoopFormationOutcome.samples``); the trace is
        the same either way.
    """
    params = params or LoopFormationParams()
    if config is None:
        side = loop_arena_side(robots, params.spacing)
        config = SwarmConfig(robots=robots, arena=(side, side), dormant=(0.0, 0.0))
    if roles is None:
        roles = np.random.default_rng([seed, 0x100F]).permutation(robots).tolist()
    role_of = list(roles)

    def factory(i: int) -> LoopFormationProtocol:
        return LoopFormationProtocol(role_of[i], robots, params)

    sim = Simulation(config, factory, seed=seed, positions=positions)
    watch = _FormedWatch(role_of)
    samples: list[LoopSample] = []
    if sample_every > 0.0:
        founder, k = role_of.index(0), 1
        while True:
            result = sim.run(until=min(until, k * sample_every), stop_when=watch)
            samples.append(_sample(sim, founder))
            if result.stop_reason != "until" or sim.now >= until:
                break
            k += 1
    else:
        result = sim.run(until=until, stop_when=watch)
    stages = [p.stage for p in sim.protocols]
    right = [s.right for s in stages]
    left = [s.left for s in stages]
    formed = loop_formed(stages, role_of)
    pos = sim.world.positions(sim.now)
    cycle = loop_cycle(right, 0) if formed else []
    sides = np.hypot(*(pos[right] - pos).T) if formed else np.array([np.nan])
    done = [e.time for e in result.trace if e.kind == "loop_done"]
    detected = [e.time for e in result.trace if e.kind == "loop_formed_detected"]
    return LoopFormationOutcome(
        completed=formed and len(done) == robots,
        observer_time=watch.first,
        detect_time=detected[0] if detected else None,
        end_time=max(done) if len(done) == robots else None,
        simple=bool(cycle) and loop_is_simple(pos, cycle),
        turning=turning_number(pos, cycle),
        sides=(float(np.min(sides)), float(np.mean(sides)), float(np.max(sides))),
        result=result,
        right=right,
        left=left,
        samples=samples,
    )
