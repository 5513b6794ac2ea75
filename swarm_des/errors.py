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

    Build it with :meth:`from_handler`. All fields travel in ``args`` so the error
    survives being re-created from its args (simpy does that when a process fails).

    Attributes
    ----------
    robot : int
        Id of the robot whose handler raised.
    time : float
        Simulated time of the failure.
    handler : str
        Name of the handler (``on_tick``, ``on_message`` ...).
    """

    def __init__(self, message: str, robot: int, time: float, handler: str) -> None:
        super().__init__(message, robot, time, handler)
        self.robot = robot
        self.time = time
        self.handler = handler

    @classmethod
    def from_handler(
        cls, robot: int, time: float, handler: str, cause: BaseException
    ) -> ProtocolError:
        """The error for ``cause`` raised by ``handler`` of ``robot`` at ``time``."""
        message = f"robot {robot} at t={time:.6g}: {handler} raised {type(cause).__name__}: {cause}"
        return cls(message, robot, time, handler)

    def __str__(self) -> str:
        return str(self.args[0])
