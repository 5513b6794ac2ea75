"""One root seed, a tree of independent random streams.

Each robot and each subsystem gets its own :class:`numpy.random.Generator`, derived from
the root seed by a fixed spawn key. Streams are addressed by key, not by creation order,
so adding a robot, a fault or a subsystem never shifts another stream.
"""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["BufferedUniform", "RngTree"]

# First element of every spawn key: which family of streams it belongs to.
_ROBOT, _SUBSYSTEM, _SENSING = 1, 2, 3


class RngTree:
    """Random streams for one run, all derived from ``seed``.

    Parameters
    ----------
    seed : int
        The run's root seed (non-negative).

    Examples
    --------
    >>> tree = RngTree(7)
    >>> a = tree.robot(3).random()
    >>> a == RngTree(7).robot(3).random()
    True
    """

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def _stream(self, *key: int) -> np.random.Generator:
        return np.random.Generator(
            np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=key))
        )

    def robot(self, robot_id: int) -> np.random.Generator:
        """The stream a robot's protocol draws from (``ctx.rng``)."""
        return self._stream(_ROBOT, robot_id)

    def sensing(self, robot_id: int) -> np.random.Generator:
        """The stream of a robot's sensor noise."""
        return self._stream(_SENSING, robot_id)

    def subsystem(self, name: str) -> np.random.Generator:
        """The stream of a named subsystem (``"radio"``, ``"world"``, ``"placement"`` ...)."""
        return self._stream(_SUBSYSTEM, zlib.crc32(name.encode()))

    def child_seed(self, index: int) -> int:
        """A seed for the ``index``-th run of a sweep rooted at this seed."""
        ss = np.random.SeedSequence(self.seed, spawn_key=(0, index))
        return int(ss.generate_state(1, dtype=np.uint32)[0])


class BufferedUniform:
    """Uniform [0, 1) draws served from blocks, one vectorised call per block.

    Drawing one number at a time from a Generator costs about a microsecond; the radio
    draws several per message, so it takes them from a buffer instead. The sequence is the
    same as drawing one by one from a dedicated stream, so runs stay reproducible.
    """

    __slots__ = ("_rng", "_block", "_buf", "_i")

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        self._rng = rng
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        """Return the next uniform draw in [0, 1)."""
        i = self._i
        if i >= len(self._buf):
            self._buf = self._rng.random(self._block).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]
