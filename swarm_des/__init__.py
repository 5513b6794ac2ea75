"""swarm-des: discrete-event simulation of self-organising robot swarms.

The facade: the names a user needs most, importable from the package itself (each is
loaded on first use, so ``import swarm_des`` stays cheap).

========================  =================================================================
``Simulation``            wires the world, radio and robots; ``run(until=..., stop_when=...)``
``SwarmConfig``           the swarm: robots, arena, ranges, period, dormant timers
``RadioConfig``           latency model, loss, duplication
``FaultConfig``           crashes (``Crash``) and partitions (``Partition``)
``RunResult``             what a run returns: stop reason, metrics, trace, ``digest()``
``load_network``          a shipped network by name (``"100-1"``) or a network file
``place_network``         robots placed on a network (a ``Placement``)
``generate_network``      a random triangle-grid network
``FakeContext``           a robot context with no simulator, for unit tests of protocols
``SwarmDESError``         base of every error the package raises (``ConfigError`` ...)
``run``                   one run of a scenario, as ``swarm-des run`` (``run("gossip", robots=20)``)
``sweep``                 a scenario over factors x seeds into a DataFrame, as ``swarm-des sweep``
========================  =================================================================

Examples
--------
>>> import swarm_des
>>> swarm_des.SwarmConfig(robots=3).robots
3
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

