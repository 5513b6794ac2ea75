"""Formation protocols of swarm-des: event-driven robot behaviours on the kernel's API.

One package per stage (``gossip``, ``aggregation``, ``consensus``, ``roles``,
``loop_formation``, ``reshape``, ``missions``), each with ``protocol.py`` (the robot),
``run.py`` (set-up and runner), ``cli.py`` (its ``swarm-des run`` scenario) and, for the
stages of a mission, ``stage.py`` (its :class:`~protocols.base.StageSpec`). Shared pieces
live in ``blocks`` (reliable links, echo wave, ring tokens, silence watch, group size,
announce), ``rules`` (the pure numerical rules) and ``oracles`` (the lock-step engines).

The facade (each name loaded on first use):

====================  =========================================================
``Protocol``          base class of robot protocols (no-op handlers)
``Context``           what a handler may use (a ``typing.Protocol``)
``StageSpec``         how a stage runs inside a mission
``ReliableLinks``     per-neighbour retransmission until acknowledged
``Announce``          tell every neighbour a final fact
``EchoWave``          waves with feedback: termination and finality detection
``SilenceWatch``      presume a neighbour crashed after a silence
``ConsensusRobot``    collective decision making (``ConsensusParams``)
``RolesRobot``        one-to-one role assignment (``RolesParams``)
``EchoMax``           max-id election with termination detection
====================  =========================================================

Examples
--------
>>> import protocols
>>> issubclass(protocols.ConsensusRobot, protocols.Protocol)
True
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {
    "Protocol": "protocols.base",
    "Context": "protocols.base",
    "StageSpec": "protocols.base",
    "ReliableLinks": "protocols.blocks.reliable",
    "Announce": "protocols.blocks.announce",
    "EchoWave": "protocols.blocks.echo_wave",
    "SilenceWatch": "protocols.blocks.silence",
    "ConsensusRobot": "protocols.consensus.protocol",
    "ConsensusParams": "protocols.consensus.protocol",
    "RolesRobot": "protocols.roles.protocol",
    "RolesParams": "protocols.roles.protocol",
    "EchoMax": "protocols.gossip.protocol",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'protocols' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
