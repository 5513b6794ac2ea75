"""Checks at the kernel's API boundary: message classes and trace values.

A protocol's mistakes should fail where they are made, naming the robot and the time,
not later in the digest or the trace writer. Both checks here are kept off the hot path:
a message class is judged once, on its first send; trace values are checked per record,
and records are rare (state changes, stage ends), unlike messages.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

__all__ = ["immutable_message_type", "trace_value"]

# Classes whose instances cannot change after they are built.
_IMMUTABLE = (str, bytes, int, float, complex, bool, type(None), tuple, frozenset, range)


def immutable_message_type(kind: type) -> bool:
    """Whether instances of ``kind`` can be shared by every receiver of a broadcast.

    The radio hands the *same* object to every receiver (copying each one would cost
    more than the delivery itself), so a receiver that changed a mutable message would
    change what the others receive. Immutable means: a builtin immutable type, a tuple
    subclass (``NamedTuple``), a frozen dataclass, an enum, or a class that declares
    ``__swarm_immutable__ = True`` (for frozen records of other libraries). Only the
    outer object is judged: fields must hold values nobody mutates once sent (tuples,
    frozensets, read-only numpy arrays, or containers the sender builds fresh per send).

    Parameters
    ----------
    kind : type
        The message's class.

    Returns
    -------
    bool
    """
    if issubclass(kind, _IMMUTABLE) or issubclass(kind, enum.Enum):
        return True
    if getattr(kind, "__swarm_immutable__", False):
        return True
    params = getattr(kind, "__dataclass_params__", None)
    return dataclasses.is_dataclass(kind) and bool(params is not None and params.frozen)


def trace_value(value: Any) -> Any:
    """Return ``value`` as a trace can hold it, or raise ``ValueError`` saying why not.

    A trace value is ``None``, a bool, an int, a finite float, a str, or a tuple of trace
    values. Numpy scalars become the Python scalar of the same value (``np.float64`` and
    ``float`` already print alike, so digests do not change) and lists become tuples
    (JSON writes both as arrays; the event stays immutable). NaN and infinities are
    refused: the canonical JSON of a trace has no spelling for them.

    Parameters
    ----------
    value : object

    Returns
    -------
    object
        The value, converted as above.

    Raises
    ------
    ValueError
        For any other value, naming its type.
    """
    kind = type(value)
    if kind is int or kind is str or kind is bool or value is None:
        return value
    if kind is float:
        if not math.isfinite(value):
            raise ValueError(f"{value!r} is not finite (the JSON trace cannot hold it)")
        return value
    if kind is tuple or kind is list:
        return tuple(trace_value(v) for v in value)
    if isinstance(value, np.bool_ | np.integer | np.floating):
        return trace_value(value.item())
    if isinstance(value, int):  # IntEnum and the like: JSON writes their int
        return int(value)
    if isinstance(value, float):
        return trace_value(float(value))
    if isinstance(value, tuple):  # a NamedTuple: its JSON is its fields as an array
        return tuple(trace_value(v) for v in value)
    raise ValueError(
        f"a {kind.__name__} is not a trace value (use None, bool, int, finite float, str "
        "or a tuple of those)"
    )
