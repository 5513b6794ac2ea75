"""Hypothesis strategies: connected placements, radio models, fault plans, swarm configs.

Every strategy shrinks towards the simplest case: fewer robots, the triangle grid, seed 0;
fewer faults, later faults, shorter faults. Hypothesis is imported when a strategy is
built, so the kernel does not need it at run time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx

from swarm_des.config import Crash, FaultConfig, Partition, RadioConfig, SwarmConfig
from swarm_des.networks import (
    Placement,
    generate_network,
    place_graph,
    place_network,
    random_geometric_network,
)
from swarm_des.testing.sources import LossBurst

__all__ = [
    "PLACEMENT_KINDS",
    "FaultPlan",
    "fault_plans",
    "latency_specs",
    "make_placement",
    "placements",
    "radio_configs",
    "swarm_configs",
]

#: The connected placements :func:`placements` draws from, simplest first (it shrinks
#: towards the first).
PLACEMENT_KINDS = ("trigrid", "line", "loop", "geometric")

_SPACING = 0.52  # the triangle grid's spacing: neighbours in range, the next cells not


def make_placement(kind: str, size: int, seed: int = 0) -> Placement:
    """A connected placement of ``size`` robots whose range graph is the named graph.

    Parameters
    ----------
    kind : {"trigrid", "line", "loop", "geometric"}
        A random triangle-grid network from the generator, a path, a cycle (a triangle for
        3 robots, a path below), or a random geometric graph (resampled until connected).
    size : int
    seed : int
        Seed of the random kinds (ignored by line and loop).

    Examples
    --------
    >>> make_placement("loop", 6).graph.number_of_edges()
    6
    """
    if kind == "trigrid":
        return place_network(generate_network(size, seed))
    if kind == "geometric":
        return place_graph(random_geometric_network(size, seed))
    if kind == "line" or (kind == "loop" and size < 3):
        g = nx.path_graph(size)
        pos = {i: (i * _SPACING, 0.0) for i in g}
    elif kind == "loop":
        g = nx.cycle_graph(size)
        radius = _SPACING / (2 * math.sin(math.pi / size))  # neighbours one spacing apart
        pos = {
            i: (
                radius * math.cos(2 * math.pi * i / size),
                radius * math.sin(2 * math.pi * i / size),
            )
            for i in g
        }
    else:
        raise ValueError(f"kind: must be one of {', '.join(PLACEMENT_KINDS)}; got {kind!r}")
    nx.set_node_attributes(g, pos, "pos")
    if size == 1:
        return place_network(generate_network(1, 0))
    return place_graph(g)


def placements(
    kinds: Sequence[str] = PLACEMENT_KINDS,
    *,
    min_size: int = 2,
    max_size: int = 30,
    min_diameter: int = 0,
    max_diameter: int | None = None,
) -> Any:
    """Strategy of connected :class:`~swarm_des.networks.Placement` objects.

    Every placement's range graph is connected and is exactly its ``graph``. Sizes lie in
    ``[min_size, max_size]`` and hop diameters in ``[min_diameter, max_diameter]``.
    Shrinks towards the first kind, fewer robots and seed 0.
    """
    from hypothesis import assume
    from hypothesis import strategies as st

    bad = [k for k in kinds if k not in PLACEMENT_KINDS]
    if bad or not kinds:
        raise ValueError(f"kinds: each one of {', '.join(PLACEMENT_KINDS)}; got {list(kinds)}")
    if not 1 <= min_size <= max_size:
        raise ValueError(f"sizes: need 1 <= min_size <= max_size; got {min_size}, {max_size}")

    @st.composite
    def build(draw: Any) -> Placement:
        kind = draw(st.sampled_from(tuple(kinds)))
        hi = max_size
        if max_diameter is not None and kind == "line":
            hi = min(hi, max_diameter + 1)  # a line's diameter is its length
        elif max_diameter is not None and kind == "loop":
            hi = min(hi, 2 * max_diameter + 1)
        assume(hi >= min_size)
        size = draw(st.integers(min_size, hi))
        seed = 0
        if kind in ("trigrid", "geometric"):
            seed = draw(st.integers(0, 2**16))
        pl = make_placement(kind, size, seed)
        d = nx.diameter(pl.graph) if size > 1 else 0
        assume(d >= min_diameter and (max_diameter is None or d <= max_diameter))
        return pl

    return build()


def latency_specs() -> Any:
    """Strategy of latency spec strings of every model."""
    from hypothesis import strategies as st

    small = st.floats(0.0005, 0.05)
    return st.one_of(
        small.map(lambda x: f"const:{x!r}"),
        st.tuples(small, small).map(lambda ab: f"uniform:{min(ab)!r},{max(ab)!r}"),
        small.map(lambda m: f"exp:{m!r}"),
        st.tuples(st.floats(-7.0, -3.0), st.floats(0.0, 1.0)).map(
            lambda p: f"lognormal:{p[0]!r},{p[1]!r}"
        ),
    )


def radio_configs(
    losses: tuple[float, ...] = (0.0, 0.05, 0.2, 0.3),
    duplications: tuple[float, ...] = (0.0, 0.1, 0.3),
) -> Any:
    """Strategy of radio configs: every latency model, some loss and duplication."""
    from hypothesis import strategies as st

    return st.builds(
        RadioConfig,
        latency=latency_specs(),
        loss=st.sampled_from(losses),
        duplication=st.sampled_from(duplications),
    )


def swarm_configs(max_robots: int = 40) -> Any:
    """Strategy of small, valid swarm configs (random placement) with random radio faults.

    The robots are placed at random by the run, with no connectivity guarantee: use
    :func:`placements` when a property needs a connected network.
    """
    from hypothesis import strategies as st

    return st.builds(
        SwarmConfig,
        robots=st.integers(2, max_robots),
        arena=st.floats(1.0, 4.0).map(lambda s: (s, s)),
        dormant=st.sampled_from([(0.0, 0.0), (0.0, 0.5), (0.2, 1.0)]),
        radio=radio_configs(),
    )


@dataclass(frozen=True)
class FaultPlan:
    """Crashes, partitions that heal and bursts of loss, for one run.

    ``faults`` goes into the config (``placement.swarm_config(faults=plan.faults)``);
    ``source()`` is the schedule source of the loss bursts (None if there are none).
    """

    crashes: tuple[Crash, ...] = ()
    partitions: tuple[Partition, ...] = ()
    bursts: tuple[LossBurst, ...] = ()

    @property
    def faults(self) -> FaultConfig:
        return FaultConfig(crashes=self.crashes, partitions=self.partitions)

    @property
    def crashed(self) -> frozenset[int]:
        return frozenset(c.robot for c in self.crashes)

    def source(self) -> Any:
        """A schedule source losing the bursts' copies, or None."""
        from swarm_des.testing.sources import BurstSource

        return BurstSource(self.bursts) if self.bursts else None

    def describe(self) -> str:
        """One line per fault, in time order."""
        lines = [(c.time, f"t={c.time:.6f}  robot {c.robot} crashes") for c in self.crashes]
        lines += [
            (p.start, f"t={p.start:.6f}  robots {list(p.robots)} cut off until t={p.end:.6f}")
            for p in self.partitions
        ]
        lines += [(b.start, b.describe()) for b in self.bursts]
        return "\n".join(line for _, line in sorted(lines)) or "(no faults)"


def fault_plans(
    placement: Placement,
    *,
    horizon: float,
    min_crashes: int = 0,
    max_crashes: int = 1,
    crash_cut_vertices: bool = False,
    max_partitions: int = 1,
    max_partition_length: float = 2.0,
    max_bursts: int = 1,
    max_burst_length: float = 1.0,
    burst_loss: tuple[float, float] = (0.1, 0.9),
) -> Any:
    """Strategy of :class:`FaultPlan` objects for ``placement``'s robots.

    Parameters
    ----------
    placement : Placement
    horizon : float
        Faults happen in ``[0, horizon]``; each one shrinks towards ``horizon`` (later),
        durations towards their minimum (shorter) and counts towards 0 (fewer).
    min_crashes, max_crashes : int
        Crash-stop faults, each of a distinct robot (fewer than ``min_crashes`` only if no
        robot is left that may crash).
    crash_cut_vertices : bool
        Allow crashes of cut vertices. By default a robot is chosen only if it is not a cut
        vertex of the graph the earlier crashes left, so the live robots stay connected.
    max_partitions, max_partition_length
        Partitions that heal: a random set of robots cut off from the others for a while.
    max_bursts, max_burst_length, burst_loss
        Bursts of loss: every copy sent in the window is lost with a probability drawn
        from ``burst_loss``.
    """
    from hypothesis import strategies as st

    graph, n = placement.graph, len(placement.positions)
    # Hypothesis shrinks a float towards 0 (or the simplest integer), not towards its
    # lower bound: faults are drawn as offsets that shrink to the later, shorter end
    later = st.floats(0.0, horizon)  # how long before the horizon
    shortest = 0.01  # seconds: the shortest partition or burst

    @st.composite
    def build(draw: Any) -> FaultPlan:
        crashes: list[Crash] = []
        live = nx.Graph(graph)
        for _ in range(draw(st.integers(min_crashes, max_crashes))):
            if live.number_of_nodes() <= 1:
                break
            cut = set() if crash_cut_vertices else set(nx.articulation_points(live))
            pool = sorted(set(live) - cut)
            if not pool:
                break
            victim = draw(st.sampled_from(pool))
            crashes.append(Crash(robot=victim, time=horizon - draw(later)))
            live.remove_node(victim)
        partitions = []
        for _ in range(draw(st.integers(0, max_partitions))):
            side = draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=max(1, n - 1)))
            start = horizon - draw(later)
            length = shortest + draw(st.floats(0.0, max(max_partition_length - shortest, 0.0)))
            partitions.append(
                Partition(robots=tuple(sorted(side)), start=start, end=start + length)
            )
        bursts = []
        for _ in range(draw(st.integers(0, max_bursts))):
            start = horizon - draw(later)
            length = shortest + draw(st.floats(0.0, max(max_burst_length - shortest, 0.0)))
            lo, hi = burst_loss  # shrinks towards the lightest loss
            loss = lo + draw(st.floats(0.0, hi - lo))
            seed = draw(st.integers(0, 2**16))
            bursts.append(LossBurst(start=start, end=start + length, loss=loss, seed=seed))
        return FaultPlan(tuple(crashes), tuple(partitions), tuple(bursts))

    return build()
