"""What produced a run: package and library versions, git commit, input files by hash.

The header of ``summary.json`` is built here, so that rows gathered from many runs say
what made them; input files (networks, shapes) are named by content hash, never by an
absolute path.
"""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
from pathlib import Path
from typing import Any

import swarm_des

__all__ = ["file_sha256", "git_commit", "versions"]


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


@functools.cache
def versions() -> dict[str, str]:
    """Versions of swarm-des, Python, simpy, numpy and networkx."""
    import networkx
    import numpy
    import simpy

    return {
        "swarm_des": swarm_des.__version__,
        "python": platform.python_version(),
        "simpy": simpy.__version__,
        "numpy": numpy.__version__,
        "networkx": networkx.__version__,
    }


@functools.cache
def git_commit() -> str | None:
    """The commit of the checkout the package runs from (``+dirty`` if changed), or None."""
    root = Path(swarm_des.__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None  # an installed copy, not a checkout
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def header(
    *,
    scenario: str,
    seed: int,
    config: dict[str, Any],
    inputs: dict[str, Any],
    digest: str | None,
) -> dict[str, Any]:
    """The header that opens ``summary.json``."""
    return {
        "version": swarm_des.__version__,
        "scenario": scenario,
        "seed": seed,
        "config": config,
        "inputs": inputs,
        "digest": digest,
        "versions": versions(),
        "git_commit": git_commit(),
    }
