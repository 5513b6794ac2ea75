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
``load_run``              a run folder (``--out``) as DataFrames, with ``graph_at(t)``
``FakeContext``           a robot context with no simulator, for unit tests of protocols
``SwarmDESError``         base of every error the package raises (``ConfigError`` ...)
``run``                   one run of a scenario, as ``swarm-des run``: ``run("gossip", robots=20)``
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

_EXPORTS = {
    "Simulation": "swarm_des.simulation",
    "SwarmConfig": "swarm_des.config",
    "RadioConfig": "swarm_des.config",
    "FaultConfig": "swarm_des.config",
    "Crash": "swarm_des.config",
    "Partition": "swarm_des.config",
    "RunResult": "swarm_des.trace",
    "load_network": "swarm_des.networks",
    "place_network": "swarm_des.networks",
    "generate_network": "swarm_des.networks",
    "Placement": "swarm_des.networks",
    "FakeContext": "swarm_des.testing",
    "SwarmDESError": "swarm_des.errors",
    "ConfigError": "swarm_des.errors",
    "ProtocolError": "swarm_des.errors",
    "run": "swarm_des.facade",
    "sweep": "swarm_des.facade",
    "load_run": "swarm_des.rundata",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'swarm_des' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
