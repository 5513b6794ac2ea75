"""How numbers look in every output, and run folders written as one unit.

Rounding
--------
Every float of a result (the summary in ``summary.json``, printed summaries, sweep tables,
reports) is rounded to :data:`FLOAT_DIGITS` decimal places (microseconds for times) by
:func:`tidy`. Inputs are not rounded: ``config.toml`` and the header's config keep the exact
values a re-run needs, and the trace is the exact record the digest is taken of.

Run folders
-----------
:class:`RunFolder` writes a run into a temporary sibling (``.NAME.partial-PID``) and renames
it into place when everything is written, so a folder holds one complete run or does not
exist; a folder left by a killed run is recognisable by its ``.partial`` name. An existing
non-empty destination is refused unless ``force`` is given (then it is replaced whole).
"""

from __future__ import annotations

import math
import os
import shutil
import signal
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from swarm_des.errors import SwarmDESError

__all__ = ["FLOAT_DIGITS", "OutputError", "RunFolder", "tidy"]

FLOAT_DIGITS = 6
"""Decimal places of every float in summaries, configs and tables."""


class OutputError(SwarmDESError):
    """An output destination that cannot be used."""


def tidy(value: Any, digits: int | None = FLOAT_DIGITS) -> Any:
    """Return ``value`` with plain Python types and floats rounded to ``digits`` places.

    ``digits=None`` keeps floats exact (configs: a re-run needs the very values).

    Numpy scalars and arrays become Python numbers and lists; tuples become lists;
    non-finite floats become None (JSON has no NaN).

    Examples
    --------
    >>> tidy({"t": 85.1999999999973, "p": [0.15000000000000002, float("nan")]})
    {'t': 85.2, 'p': [0.15, None]}
    """
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return {str(k): tidy(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        items = sorted(value) if isinstance(value, set | frozenset) else value
        return [tidy(v, digits) for v in items]
    if hasattr(value, "tolist") and not isinstance(value, int | float):
        return tidy(value.tolist(), digits)  # numpy scalar or array
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return None
        r = value if digits is None else round(value, digits)
        return 0.0 if r == 0 else r  # no "-0.0"
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


class RunFolder:
    """A destination folder that appears whole or not at all.

    Parameters
    ----------
    path : path
        The folder to create.
    force : bool
        Replace an existing non-empty folder.

    Notes
    -----
    The constructor checks the destination and creates the temporary sibling at once, so
    a bad ``--out`` fails before the simulation starts, not after it.
    """

    def __init__(self, path: str | os.PathLike[str], *, force: bool = False) -> None:
        text = os.fspath(path)
        if not text.strip():
            raise OutputError("--out: must name a folder; got an empty path")
        self.path = Path(text)
        self.force = force
        if self.path.exists() or self.path.is_symlink():
            if not self.path.is_dir():
                raise OutputError(f"--out: {self.path} exists and is not a folder")
            if any(self.path.iterdir()) and not force:
                raise OutputError(f"--out: {self.path} is not empty (use --force to replace it)")
        for above in self.path.absolute().parents:
            if above.exists():
                if not above.is_dir():
                    raise OutputError(f"--out: {above} is a file, so {self.path} cannot be made")
                break
        self.tmp = self.path.parent / f".{self.path.name}.partial-{os.getpid()}"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.tmp.exists():
                shutil.rmtree(self.tmp)
            self.tmp.mkdir()
        except OSError as exc:
            raise OutputError(f"--out: cannot create {self.path}: {exc.strerror or exc}") from None

    def commit(self) -> Path:
        """Move the finished folder into place (replacing the old one) and return its path.

        Ctrl-C and SIGTERM wait until the renames are done, so they never leave the
        destination missing between the two.
        """
        signals = {signal.SIGINT, signal.SIGTERM}
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
        try:
            return self._commit()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)

    def _commit(self) -> Path:
        old = None
        try:
            if self.path.exists():
                old = self.path.parent / f".{self.path.name}.old-{os.getpid()}"
                os.replace(self.path, old)
            os.replace(self.tmp, self.path)
        except OSError as exc:
            if old is not None and not self.path.exists():
                os.replace(old, self.path)  # put the previous run back
            raise OutputError(f"--out: cannot write {self.path}: {exc.strerror or exc}") from None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.path

    def discard(self) -> None:
        """Remove the temporary folder (the destination is left as it was)."""
        shutil.rmtree(self.tmp, ignore_errors=True)
