"""The kernel's floor: CPU seconds the bare kernel takes to deliver a number of copies.

A protocol that sends those copies cannot cost less than this, so a benchmark prints it over
the lock-step engine's CPU (``floor x``) beside its own ratio. Shared by ``bench/consensus.py``
(broadcasts) and ``bench/roles.py`` (unicasts).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from protocols.base import Protocol
from swarm_des.networks import Placement
from swarm_des.simulation import Simulation


def kernel_cpu(placement: Placement, copies: float, make: Callable[[int], Protocol]) -> float:
    """CPU seconds the bare kernel takes to deliver ``copies`` copies on ``placement``.

    ``make`` builds a robot that sends one copy per neighbour per tick and ignores what
    arrives; the run lasts long enough to deliver about ``copies`` copies, and the CPU is
    scaled to exactly ``copies``.
    """
    cfg = placement.swarm_config(awake=True)
    per_period = 2 * placement.graph.number_of_edges()  # a copy per neighbour per tick
    until = cfg.control_period * (1.0 + math.ceil(copies / max(per_period, 1)))
    sim = Simulation(cfg, make, seed=0, positions=placement.positions)
    cpu = time.process_time()
    sim.run(until=until)
    cpu = time.process_time() - cpu
    return cpu * copies / max(sim.radio.counters.delivered, 1)
