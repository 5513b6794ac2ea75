"""Exception hierarchy of swarm-des.

Every error raised on purpose derives from :class:`SwarmDESError` and from the builtin
exception it resembles, so callers can catch either.
"""

from __future__ import annotations


class SwarmDESError(Exception):
    """Base class of every error that swarm-des raises on purpose."""


class ConfigError(SwarmDESError, ValueError):
    """A configuration value broke a rule; the message names the field, rule and value."""


class DataFileError(SwarmDESError, ValueError):
    """A data file (network, shape, trace) is malformed; the message names file and line."""


class ProtocolError(SwarmDESError, RuntimeError):
    """A protocol handler raised; carries the robot id and simulated time.

    Parameters
    ----------
    robot : int
        Id of the robot whose handler raised.
    time : float
        Simulated time of the failure.
    handler : str
        Name of the handler (``on_tick``, ``on_message`` ...).
    """

    def __init__(self, robot: int, time: float, handler: str, cause: BaseException) -> None:
        self.robot = robot
        self.time = time
        self.handler = handler
        super().__init__(
            f"robot {robot} at t={time:.6g}: {handler} raised {type(cause).__name__}: {cause}"
        )
