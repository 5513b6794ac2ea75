"""Memory estimates that refuse a job this machine cannot hold, before it starts.

A run of ten million robots used to allocate for a minute and then die of a
``MemoryError`` traceback (or be killed). The costs per item below were measured on the
project's machine (Python 3.11, numpy 2): peak resident memory of ``swarm-des run gossip``
grew by about 30 kB per robot between 1,000, 10,000 and 40,000 robots, and
:func:`swarm_des.networks.generate_network` peaked at 141 bytes per node (tracemalloc,
300,000 nodes). The constants round those up, so a refusal means "clearly too big".
"""

from __future__ import annotations

import resource

from swarm_des.errors import ConfigError

__all__ = ["BYTES_PER_NODE", "BYTES_PER_ROBOT", "available_memory", "check_memory"]

BYTES_PER_ROBOT = 32_000
BYTES_PER_NODE = 200


def available_memory() -> int | None:
    """Bytes this process may still allocate: free memory, or the address-space limit.

    Returns
    -------
    int or None
        The smaller of ``MemAvailable`` (Linux) and the soft ``RLIMIT_AS``; None if
        neither is known (then nothing is refused).
    """
    limits = []
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
                    break
    except OSError:
        pass
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        limits.append(soft)
    return min(limits) if limits else None


def check_memory(what: str, count: int, bytes_each: int, available: int | None = -1) -> None:
    """Refuse ``count`` items of ``bytes_each`` if they cannot fit in memory.

    Parameters
    ----------
    what : str
        The setting to name in the message, for example ``"SwarmConfig.robots"``.
    count : int
        How many items the job makes.
    bytes_each : int
        Estimated bytes per item.
    available : int or None, optional
        Bytes available; by default :func:`available_memory` (None: do not check).

    Raises
    ------
    ConfigError
        If ``count * bytes_each`` exceeds ``available``.
    """
    if available == -1:
        available = available_memory()
    need = count * bytes_each
    if available is not None and need > available:
        raise ConfigError(
            f"{what}: {count} needs about {_size(need)} of memory ({_size(bytes_each)} each), "
            f"more than the {_size(available)} available; got {count}"
        )


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1000
    raise AssertionError("unreachable")
