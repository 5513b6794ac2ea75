"""Checks of configuration values, with errors in one form: ``Owner.field: must be ...; got ...``.

The kernel's configs and every protocol's parameter record use these, so a bad value is
reported the same way wherever it comes from (a flag, a TOML table, Python code).

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Gains:
...     gain: float = 1.0
...     mode: str = "fast"
...     def __post_init__(self):
...         check_fields(self, positive=("gain",), choices={"mode": ("fast", "slow")})
>>> Gains(gain=-1)
Traceback (most recent call last):
...
swarm_des.errors.ConfigError: Gains.gain: must be > 0; got -1
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from typing import Any

from swarm_des.errors import ConfigError

__all__ = ["check_fields", "fail", "integer", "number", "pair"]


def fail(owner: str, name: str, rule: str, value: Any) -> ConfigError:
    """The error for ``owner.name`` holding ``value`` against ``rule``."""
    return ConfigError(f"{owner}.{name}: must be {rule}; got {value!r}")


def number(
    owner: str,
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    strict: bool = False,
    maximum: float | None = None,
) -> float:
    """Check that ``value`` is a finite real number within bounds and return it as float."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise fail(owner, name, "a finite number", value)
    if minimum is not None:
        if strict and not value > minimum:
            raise fail(owner, name, f"> {minimum:g}", value)
        if not strict and value < minimum:
            raise fail(owner, name, f">= {minimum:g}", value)
    if maximum is not None and value > maximum:
        raise fail(owner, name, f"<= {maximum:g}", value)
    return float(value)


def integer(owner: str, name: str, value: Any, *, minimum: int) -> int:
    """Check that ``value`` is an integer (not a bool) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise fail(owner, name, "an integer", value)
    if value < minimum:
        raise fail(owner, name, f"an integer >= {minimum}", value)
    return value


def pair(owner: str, name: str, value: Any) -> tuple[float, float]:
    """Check that ``value`` is a pair of finite numbers."""
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise fail(owner, name, "a pair of numbers", value)
    return (number(owner, name, value[0]), number(owner, name, value[1]))


def check_fields(
    record: Any,
    *,
    positive: Iterable[str] = (),
    non_negative: Iterable[str] = (),
    fractions: Iterable[str] = (),
    integers: Mapping[str, int] | None = None,
    choices: Mapping[str, tuple[Any, ...]] | None = None,
    flags: Iterable[str] = (),
    ranges: Iterable[str] = (),
    custom: Iterable[str] = (),
) -> None:
    """Check every field of a dataclass record by its rule, in field order.

    Parameters
    ----------
    record : dataclass instance
        Its class name is the owner in error messages.
    positive, non_negative : iterable of str
        Fields that must be finite numbers ``> 0`` / ``>= 0``.
    fractions : iterable of str
        Fields in ``(0, 1]``.
    integers : mapping of str to int
        Integer fields and their minimum.
    choices : mapping of str to tuple
        Fields that must be one of the given values.
    flags : iterable of str
        Boolean fields.
    ranges : iterable of str
        Fields holding a pair ``(low, high)`` with ``0 <= low <= high``.
    custom : iterable of str
        Fields the record checks itself.

    Raises
    ------
    ConfigError
        On the first field that breaks its rule.
    TypeError
        If a field has no rule: every field of a parameter record must be checked.
    """
    owner = type(record).__name__
    rules: dict[str, Any] = {}
    rules.update({n: ("positive",) for n in positive})
    rules.update({n: ("non_negative",) for n in non_negative})
    rules.update({n: ("fraction",) for n in fractions})
    rules.update({n: ("integer", m) for n, m in (integers or {}).items()})
    rules.update({n: ("choice", c) for n, c in (choices or {}).items()})
    rules.update({n: ("flag",) for n in flags})
    rules.update({n: ("range",) for n in ranges})
    rules.update({n: ("custom",) for n in custom})
    names = [f.name for f in dataclasses.fields(record)]
    missing = [n for n in names if n not in rules]
    if missing:
        raise TypeError(f"{owner}: fields without a validation rule: {', '.join(missing)}")
    for name in names:
        _check(owner, name, getattr(record, name), rules[name])


def _check(owner: str, name: str, value: Any, rule: tuple[Any, ...]) -> None:
    kind = rule[0]
    if kind == "positive":
        number(owner, name, value, minimum=0.0, strict=True)
    elif kind == "non_negative":
        number(owner, name, value, minimum=0.0)
    elif kind == "fraction":
        number(owner, name, value, minimum=0.0, strict=True, maximum=1.0)
    elif kind == "integer":
        integer(owner, name, value, minimum=rule[1])
    elif kind == "choice":
        if value not in rule[1]:
            raise fail(owner, name, "one of " + ", ".join(repr(c) for c in rule[1]), value)
    elif kind == "flag":
        if not isinstance(value, bool):
            raise fail(owner, name, "true or false", value)
    elif kind == "range":
        low, high = pair(owner, name, value)
        if not 0.0 <= low <= high:
            raise fail(owner, name, "a pair (low, high) with 0 <= low <= high", value)
