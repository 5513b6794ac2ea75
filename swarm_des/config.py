"""Frozen, validated, keyword-only configuration records, with TOML in and out.

Every record checks its fields when it is built and raises :class:`ConfigError` whose
message names the record and field, the rule that was broken and the value received::

    SwarmConfig.comm_range: must be > 0; got -1.0

Records are immutable; derive a changed copy with :meth:`SwarmConfig.replace`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from swarm_des.atomic import atomic_write_text
from swarm_des.errors import ConfigError
from swarm_des.latency import parse_latency
from swarm_des.validate import fail as _fail
from swarm_des.validate import integer as _integer
from swarm_des.validate import number as _number
from swarm_des.validate import pair as _pair

__all__ = [
    "Crash",
    "FaultConfig",
    "Partition",
    "RadioConfig",
    "SwarmConfig",
    "count_flag",
    "load_toml",
    "parse_crash",
    "parse_partition",
    "positive_flag",
    "save_toml",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class RadioConfig:
    """Radio model shared by every robot.

    Parameters
    ----------
    latency : str
        Latency model: ``const:x``, ``uniform:a,b``, ``exp:mean`` or ``lognormal:mu,sigma``
        (seconds; lognormal parameters of the underlying normal).
    loss : float
        Probability in [0, 1) that a copy of a message is lost.
    duplication : float
        Probability in [0, 1) that a delivered copy is delivered a second time.
    """

    latency: str = "uniform:0.005,0.02"
    loss: float = 0.0
    duplication: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.latency, str):
            raise _fail("RadioConfig", "latency", "a latency spec string", self.latency)
        try:
            parse_latency(self.latency)
        except ValueError as exc:
            raise ConfigError(f"RadioConfig.latency: {exc}") from None
        for name in ("loss", "duplication"):
            value = getattr(self, name)
            _number("RadioConfig", name, value, minimum=0.0)
            if not value < 1.0:
                raise _fail("RadioConfig", name, "a probability in [0, 1)", value)
            object.__setattr__(self, name, float(value))


@dataclass(frozen=True, kw_only=True, slots=True)
class Partition:
    """A set of robots cut off from all others during ``[start, end)``.

    Messages between a robot inside the set and one outside it are lost when sent in the
    window; messages within either side still flow.
    """

    robots: tuple[int, ...]
    start: float
    end: float

    def __post_init__(self) -> None:
        robots = self.robots
        if not isinstance(robots, tuple | list) or not robots:
            raise _fail("Partition", "robots", "a non-empty list of robot ids", robots)
        for r in robots:
            _integer("Partition", "robots", r, minimum=0)
        object.__setattr__(self, "robots", tuple(sorted(set(robots))))
        start = _number("Partition", "start", self.start, minimum=0.0)
        end = _number("Partition", "end", self.end)
        if not end > start:
            raise _fail("Partition", "end", f"> start ({start:g})", self.end)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    def cuts(self, a: int, b: int, t: float) -> bool:
        """Return whether the partition separates robots ``a`` and ``b`` at time ``t``."""
        if not self.start <= t < self.end:
            return False
        return (a in self.robots) != (b in self.robots)


@dataclass(frozen=True, kw_only=True, slots=True)
class Crash:
    """Crash-stop of ``robot`` at ``time``: it stops moving, sending and receiving."""

    robot: int
    time: float

    def __post_init__(self) -> None:
        _integer("Crash", "robot", self.robot, minimum=0)
        object.__setattr__(self, "time", _number("Crash", "time", self.time, minimum=0.0))


@dataclass(frozen=True, kw_only=True, slots=True)
class FaultConfig:
    """Injected faults: network partitions and crash-stops."""

    partitions: tuple[Partition, ...] = ()
    crashes: tuple[Crash, ...] = ()

    def __post_init__(self) -> None:
        for name, kind in (("partitions", Partition), ("crashes", Crash)):
            items = getattr(self, name)
            if not isinstance(items, tuple | list):
                raise _fail("FaultConfig", name, f"a list of {kind.__name__}", items)
            converted = tuple(kind(**i) if isinstance(i, Mapping) else i for i in items)
            for item in converted:
                if not isinstance(item, kind):
                    raise _fail("FaultConfig", name, f"a list of {kind.__name__}", item)
            object.__setattr__(self, name, converted)
        crashed = [c.robot for c in self.crashes]
        if len(crashed) != len(set(crashed)):
            raise _fail("FaultConfig", "crashes", "at most one crash per robot", crashed)


@dataclass(frozen=True, kw_only=True, slots=True)
class SwarmConfig:
    """Everything about the swarm and its world that does not depend on the protocol.

    Parameters
    ----------
    robots : int
        Number of robots, ids ``0 .. robots-1``.
    arena : tuple of float
        Width and height of the rectangular arena ``[0, w] x [0, h]``.
    sensing_range, comm_range : float
        Inclusive ranges of sensing and of the radio.
    speed : float
        Largest speed a robot can move at; velocities are clipped to it.
    control_period : float
        Nominal period of a robot's control tick (seconds).
    control_jitter : float
        Each tick interval is ``control_period + U(-jitter, jitter)``; must be < period.
    dormant : tuple of float
        ``(t_min, t_max)``: each robot sleeps a time drawn uniformly from it before it starts.
    range_noise, bearing_noise : float
        Standard deviations of Gaussian noise on sensed distances and bearings (0 = exact).
    snapshot_interval : float or None
        Interval of position/state snapshots in the trace; None turns them off.
    radio : RadioConfig
    faults : FaultConfig
    """

    robots: int
    arena: tuple[float, float] = (8.0, 8.0)
    sensing_range: float = 0.65
    comm_range: float = 0.65
    speed: float = 1.0
    control_period: float = 0.05
    control_jitter: float = 0.005
    dormant: tuple[float, float] = (2.0, 6.0)
    range_noise: float = 0.0
    bearing_noise: float = 0.0
    snapshot_interval: float | None = None
    radio: RadioConfig = field(default_factory=RadioConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)

    def __post_init__(self) -> None:
        own = "SwarmConfig"
        _integer(own, "robots", self.robots, minimum=1)
        arena = _pair(own, "arena", self.arena)
        if not (arena[0] > 0 and arena[1] > 0):
            raise _fail(own, "arena", "two sizes > 0", self.arena)
        object.__setattr__(self, "arena", arena)
        for name in ("sensing_range", "comm_range", "control_period"):
            object.__setattr__(
                self, name, _number(own, name, getattr(self, name), minimum=0.0, strict=True)
            )
        for name in ("speed", "control_jitter", "range_noise", "bearing_noise"):
            object.__setattr__(self, name, _number(own, name, getattr(self, name), minimum=0.0))
        if not self.control_jitter < self.control_period:
            raise _fail(
                own,
                "control_jitter",
                f"< control_period ({self.control_period:g})",
                self.control_jitter,
            )
        dormant = _pair(own, "dormant", self.dormant)
        if not 0.0 <= dormant[0] <= dormant[1]:
            raise _fail(own, "dormant", "(t_min, t_max) with 0 <= t_min <= t_max", self.dormant)
        object.__setattr__(self, "dormant", dormant)
        if self.snapshot_interval is not None:
            object.__setattr__(
                self,
                "snapshot_interval",
                _number(own, "snapshot_interval", self.snapshot_interval, minimum=0.0, strict=True),
            )
        self._check_sub("radio", RadioConfig)
        self._check_sub("faults", FaultConfig)
        for crash in self.faults.crashes:
            if crash.robot >= self.robots:
                raise _fail(
                    own, "faults.crashes", f"robot ids < robots ({self.robots})", crash.robot
                )
        for part in self.faults.partitions:
            if part.robots[-1] >= self.robots:
                raise _fail(
                    own, "faults.partitions", f"robot ids < robots ({self.robots})", part.robots[-1]
                )

    def _check_sub(self, name: str, kind: type) -> None:
        value = getattr(self, name)
        if isinstance(value, Mapping):
            value = kind(**value)
            object.__setattr__(self, name, value)
        if not isinstance(value, kind):
            raise _fail("SwarmConfig", name, f"a {kind.__name__}", value)

    def replace(self, **changes: Any) -> SwarmConfig:
        """Return a validated copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)

    # -- TOML --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Return a plain, TOML-ready dict (None values left out)."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "config") -> SwarmConfig:
        """Build a config from a mapping as read from TOML, rejecting unknown keys."""
        data = dict(data)
        _reject_unknown(cls, data, source, "swarm")
        radio = _table(data.pop("radio", {}), source, "radio")
        faults = dict(_table(data.pop("faults", {}), source, "faults"))
        _reject_unknown(RadioConfig, radio, source, "radio")
        _reject_unknown(FaultConfig, faults, source, "faults")
        faults["partitions"] = tuple(
            Partition(**_known(Partition, p, source, "partitions"))
            for p in _tables(faults.get("partitions", ()), source, "faults.partitions")
        )
        faults["crashes"] = tuple(
            Crash(**_known(Crash, c, source, "crashes"))
            for c in _tables(faults.get("crashes", ()), source, "faults.crashes")
        )
        for key in ("arena", "dormant"):
            if key in data and isinstance(data[key], list):
                data[key] = tuple(data[key])
        if "robots" not in data:
            raise ConfigError(f"{source}: SwarmConfig.robots: is required; got nothing")
        return cls(radio=RadioConfig(**radio), faults=FaultConfig(**faults), **data)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def _table(value: Any, source: str, name: str) -> Mapping[str, Any]:
    """``value`` if it is a table; a TOML scalar there (``radio = 5``) is refused by name."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{source}: [swarm] {name}: must be a table; got {value!r}")
    return value


def _tables(value: Any, source: str, name: str) -> list[Mapping[str, Any]]:
    """``value`` if it is a list of tables (``[[swarm.faults.crashes]]``), else refused."""
    if not isinstance(value, list | tuple) or not all(isinstance(v, Mapping) for v in value):
        raise ConfigError(
            f"{source}: [swarm] {name}: must be a list of tables "
            f"([[swarm.{name}]] entries); got {value!r}"
        )
    return list(value)


def _known(kind: type, data: Mapping[str, Any], source: str, table: str) -> dict[str, Any]:
    data = dict(data)
    _reject_unknown(kind, data, source, table)
    if "robots" in data and isinstance(data["robots"], list):
        data["robots"] = tuple(data["robots"])
    return data


def _reject_unknown(kind: type, data: Mapping[str, Any], source: str, table: str) -> None:
    names = {f.name for f in dataclasses.fields(kind)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"{source}: [{table}] has unknown key {unknown[0]!r}; "
            f"known keys: {', '.join(sorted(names))}"
        )


def save_toml(
    path: str | os.PathLike[str], config: SwarmConfig, extra: Mapping[str, Any] | None = None
) -> None:
    """Write ``config`` (table ``[swarm]``) and optional extra tables to ``path`` atomically."""

    doc: dict[str, Any] = {"swarm": config.to_dict()}
    if extra:
        doc.update(_plain(dict(extra)))
    atomic_write_text(Path(path), tomli_w.dumps(doc))


def load_toml(
    path: str | os.PathLike[str], *, tables: tuple[str, ...] | None = None
) -> tuple[SwarmConfig | None, dict[str, Any]]:
    """Read a TOML file; return its ``[swarm]`` config (or None) and all its tables as read.

    Parameters
    ----------
    path : path
    tables : tuple of str, optional
        The top-level tables allowed; any other table or top-level key is refused.

    Raises
    ------
    ConfigError
        If the file cannot be read as UTF-8 TOML, has an unknown table or key, or a value
        breaks a rule; the path is named.
    """
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: config file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a folder, not a config file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    if tables is not None:
        for key, value in doc.items():
            if not isinstance(value, dict):
                raise ConfigError(
                    f"{p}: unknown top-level key {key!r}; expected tables {', '.join(tables)}"
                )
            if key not in tables:
                raise ConfigError(
                    f"{p}: unknown table [{key}]; expected one of {', '.join(tables)}"
                )
    swarm = doc.get("swarm")
    if swarm is None:
        return None, doc
    try:
        for name, kind in (("radio", RadioConfig), ("faults", FaultConfig)):
            sub = swarm.get(name, {})
            if not isinstance(sub, dict):
                raise ConfigError(f"[swarm] {name}: must be a table; got {sub!r}")
            _reject_unknown(kind, sub, str(p), name)
        if "robots" not in swarm:  # a scenario may set it (a network's size): keys only
            _reject_unknown(SwarmConfig, swarm, str(p), "swarm")
            return None, doc
        return SwarmConfig.from_dict(swarm, source=str(p)), doc
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
    except TypeError as exc:
        raise ConfigError(f"{p}: {exc}") from None


# -- flag values ----------------------------------------------------------------------
# Parsers of flag text. Each error says which part is out of range, not only the format.


def parse_crash(text: str) -> Crash:
    """Parse ``ROBOT@TIME`` (``--crash 3@1.5``) into a :class:`Crash`.

    Raises
    ------
    ConfigError
        Naming the flag, what is wrong (format, id, time) and the text.
    """
    robot, sep, time = text.partition("@")
    if not sep:
        raise ConfigError(f"--crash: must be ROBOT@TIME, e.g. 3@1.5; got {text!r}")
    rid = _flag_int("--crash", "ROBOT", robot, text)
    t = _flag_float("--crash", "TIME", time, text)
    if rid < 0:
        raise ConfigError(f"--crash: ROBOT must be an id >= 0; got {text!r}")
    if not math.isfinite(t) or t < 0:
        raise ConfigError(f"--crash: TIME must be a finite time >= 0 (seconds); got {text!r}")
    return Crash(robot=rid, time=t)


def parse_partition(text: str) -> Partition:
    """Parse ``IDS@START:END`` (``--partition 0,1,2@1:3``) into a :class:`Partition`.

    Raises
    ------
    ConfigError
        Naming the flag, what is wrong (format, ids, window) and the text.
    """
    ids, sep, window = text.partition("@")
    start, sep2, end = window.partition(":")
    if not (sep and sep2):
        raise ConfigError(f"--partition: must be IDS@START:END, e.g. 0,1,2@1:3; got {text!r}")
    robots = tuple(_flag_int("--partition", "IDS", x, text) for x in ids.split(","))
    if min(robots) < 0:
        raise ConfigError(f"--partition: IDS must be robot ids >= 0; got {text!r}")
    t0 = _flag_float("--partition", "START", start, text)
    t1 = _flag_float("--partition", "END", end, text)
    if not (math.isfinite(t0) and t0 >= 0):
        raise ConfigError(f"--partition: START must be a finite time >= 0; got {text!r}")
    if not (math.isfinite(t1) and t1 > t0):
        raise ConfigError(
            f"--partition: END must be a finite time after START ({t0:g}); got {text!r}"
        )
    return Partition(robots=robots, start=t0, end=t1)


def _flag_int(flag: str, part: str, value: str, text: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise ConfigError(f"{flag}: {part} must be an integer; got {text!r}") from None


def _flag_float(flag: str, part: str, value: str, text: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise ConfigError(f"{flag}: {part} must be a number; got {text!r}") from None


def count_flag(text: str) -> int:
    """Argparse type of a count such as ``--robots``: an integer >= 1.

    Checked while parsing, so a scenario never sizes an arena from ``--robots -5``.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1; got {text!r}")
    return value


def positive_flag(text: str) -> float:
    """Argparse type of a finite number > 0 (``--degree``, ``--rto``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0; got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0; got {text!r}")
    return value


# A TOML number given for such a flag (``[protocol] degree = 8.0``) is checked as its text.
count_flag.from_number = True  # type: ignore[attr-defined]
positive_flag.from_number = True  # type: ignore[attr-defined]
