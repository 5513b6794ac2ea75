"""Running loop reshaping alone: a random initial loop, the run, and its measured outcome."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocols.reshape.protocol import ReshapeParams, ReshapeProtocol
from protocols.rules.loop_measure import angle_errors, loop_cycle, loop_is_simple, roles_in_order
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.shapes import Shape, random_loop
from swarm_des.simulation import Simulation
from swarm_des.trace import RunResult

__all__ = [
    "ReshapeOutcome",
    "arena_for",
    "default_arena",
    "initial_loop",
    "run_reshape",
    "shape_arena",
    "start_loop",
]


def arena_for(robots: int, *extents: float) -> tuple[float, float]:
    """Square arena: the demos' side 8 (N/30)^(1/1.3), grown to hold every extent given."""
    side = 8.0 * (robots / 30.0) ** (1.0 / 1.3)
    side = max([side] + [e + 3.0 for e in extents])
    return (round(side, 3), round(side, 3))


def _diameter(points: np.ndarray) -> float:
    d = points[:, None, :] - points[None, :, :]
    return float(np.sqrt(np.max(np.sum(d * d, axis=2))))


def initial_loop(
    robots: int,
    spacing: float,
    arena: tuple[float, float],
    rng: np.random.Generator,
    *,
    jitter: float = 0.05,
) -> tuple[np.ndarray, list[int]]:
    """A random simple loop of side ``spacing`` centred in ``arena``, robots in random order.

    Returns the positions (indexed by robot id) and ``order``: ``order[k]`` is the robot at
    loop node k (so its role is k). Each node is jittered by up to ``jitter`` in x and y.
    A loop that does not fit in ``arena`` is refused (:class:`ConfigError`).
    """
    loop, order = _draw_loop(robots, spacing, rng, jitter)
    return _centred(loop, order, arena)


def _draw_loop(
    robots: int, spacing: float, rng: np.random.Generator, jitter: float = 0.05
) -> tuple[np.ndarray, list[int]]:
    """The loop's nodes (not yet placed) and the robot at each node, drawn from ``rng``."""
    loop = random_loop(robots, rng).scaled(spacing)
    loop += rng.uniform(-jitter, jitter, loop.shape)
    return loop, rng.permutation(robots).tolist()


def _span(loop: np.ndarray) -> np.ndarray:
    """The sides (x, y) of the loop's bounding box."""
    return loop.max(axis=0) - loop.min(axis=0)


def _centred(
    loop: np.ndarray, order: list[int], arena: tuple[float, float]
) -> tuple[np.ndarray, list[int]]:
    """The loop's nodes centred in ``arena``, as positions by robot id; refused if too big."""
    size = _span(loop)
    if np.any(size > np.asarray(arena)):
        raise ConfigError(
            f"arena: the initial loop of {len(order)} robots spans {size[0]:.3f} x "
            f"{size[1]:.3f}, larger than the arena {arena[0]:g} x {arena[1]:g}"
        )
    loop = loop + np.asarray(arena) / 2.0 - (loop.min(axis=0) + loop.max(axis=0)) / 2.0
    pos = np.empty_like(loop)
    pos[order] = loop
    return pos, order


def start_loop(robots: int, spacing: float, seed: int) -> tuple[np.ndarray, list[int]]:
    """The random initial loop of a run with root ``seed`` (nodes not yet placed)."""
    loop, order = _start_loop(robots, spacing, seed)
    return loop.copy(), list(order)


@functools.lru_cache(maxsize=2)
def _start_loop(robots: int, spacing: float, seed: int) -> tuple[np.ndarray, list[int]]:
    # drawn once for the default arena and again for the run: a loop of 300 takes seconds
    return _draw_loop(robots, spacing, np.random.default_rng([seed, 0x5E5A]))


def default_arena(shape: Shape, params: ReshapeParams, seed: int) -> tuple[float, float]:
    """The arena a reshaping run uses by default: it holds the target shape and a circle of
    the loop's length, and grows to hold the run's random initial loop where that loop
    would not fit (at 300 robots one spanned more than the circle's 49.7 + 3 units; runs
    whose loop fits keep the arena, and their traces, as they were)."""
    loop, _ = start_loop(shape.n, params.spacing, seed)
    arena = shape_arena(shape, params)
    extent = float(_span(loop).max())
    return arena if extent <= min(arena) else arena_for(shape.n, extent)


def shape_arena(shape: Shape, params: ReshapeParams) -> tuple[float, float]:
    """The arena for ``shape`` and a circle of the loop's length (before any initial loop)."""
    return arena_for(
        shape.n, _diameter(shape.scaled(params.spacing)), params.spacing * shape.n / math.pi
    )


@dataclass
class ReshapeOutcome:
    """What a reshaping run achieved, measured by the observer."""

    completed: bool
    final_angle_error: float
    observer_time: float | None  # first time every error was < threshold
    detect_time: float | None  # when role 0 learnt it (the done wave starts)
    end_time: float | None  # when the last robot stopped
    stretch_time: float | None  # when role 0 learnt the stretch phase was over
    simple: bool
    result: RunResult
    order: list[int] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)


class _ErrorWatch:
    """stop_when hook: records when the global predicate first held; stops a finished run.

    The run is stopped once every robot has stopped and no wave hop is unacknowledged:
    nothing can change any more, and periodic snapshots would otherwise keep it going.
    """

    def __init__(
        self, left: list[int], right: list[int], targets: np.ndarray, threshold: float
    ) -> None:
        self.left, self.right, self.targets, self.threshold = left, right, targets, threshold
        self.first: float | None = None

    def __call__(self, sim: Simulation) -> bool:
        if self.first is None:
            stages = [p.stage for p in sim.protocols]
            if all(s.phase != "stretch" for s in stages):
                err = angle_errors(
                    sim.world.positions(sim.now), self.left, self.right, self.targets
                )
                if float(err.max()) < self.threshold:
                    self.first = sim.now
        return all(p.stage.finished and p.stage.relay.pending is None for p in sim.protocols)


def run_reshape(
    shape: Shape,
    *,
    seed: int = 0,
    config: SwarmConfig | None = None,
    params: ReshapeParams | None = None,
    until: float = 600.0,
    start: tuple[np.ndarray, list[int]] | None = None,
) -> ReshapeOutcome:
    """Reshape a random loop of ``shape.n`` robots into ``shape``.

    Parameters
    ----------
    shape : Shape
        The target; ``shape.n`` is the number of robots.
    seed : int
        Root seed of the run (also draws the initial loop).
    config : SwarmConfig, optional
        Defaults: ``robots = shape.n``, everyone awake at t=0, an arena that holds the shape.
    params : ReshapeParams, optional
    until : float
        Simulated time limit.
    start : (positions, order), optional
        Initial loop instead of a random one.
    """
    n = shape.n
    params = params or ReshapeParams()
    if config is None:
        config = SwarmConfig(robots=n, arena=default_arena(shape, params, seed), dormant=(0.0, 0.0))
    positions, order = (
        start if start is not None else _centred(*start_loop(n, params.spacing, seed), config.arena)
    )
    role = [0] * n
    left, right = [0] * n, [0] * n
    for k, robot in enumerate(order):
        role[robot] = k
        left[robot] = order[(k - 1) % n]
        right[robot] = order[(k + 1) % n]
    angles = shape.angles
    targets = angles[np.asarray(role)]

    def factory(i: int) -> ReshapeProtocol:
        return ReshapeProtocol(left[i], right[i], role[i], angles, params)

    sim = Simulation(config, factory, seed=seed, positions=positions)
    watch = _ErrorWatch(left, right, targets, params.threshold)
    result = sim.run(until=until, stop_when=watch)
    pos = sim.world.positions(sim.now)
    err = float(angle_errors(pos, left, right, targets).max())
    cycle = loop_cycle(right, order[0])
    simple = loop_is_simple(pos, cycle)
    done = [e.time for e in result.trace if e.kind == "reshape_done"]
    detected = {e.get("phase"): e.time for e in result.trace if e.kind == "reshape_detected"}
    completed = (
        len(done) == n and err < params.threshold and simple and roles_in_order(cycle, role, n)
    )
    return ReshapeOutcome(
        completed=completed,
        final_angle_error=err,
        observer_time=watch.first,
        detect_time=detected.get("reshape"),
        end_time=max(done) if len(done) == n else None,
        stretch_time=detected.get("stretch"),
        simple=simple,
        result=result,
        order=order,
        extra={"left": left, "right": right, "role": role},
    )
