"""Latency models of the radio, parsed from short specs such as ``exp:0.05``.

=====================  ==========================================  ===============
spec                   distribution (seconds)                      minimum
=====================  ==========================================  ===============
``const:x``            always ``x``                                ``x``
``uniform:a,b``        uniform on ``[a, b]``                       ``a``
``exp:mean``           exponential with that mean                  0
``lognormal:mu,sigma`` ``exp(N(mu, sigma^2))``                     0
=====================  ==========================================  ===============
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LatencyModel", "parse_latency"]

_ARITY = {"const": 1, "uniform": 2, "exp": 1, "lognormal": 2}
_LOG_MAX = math.log(1e300)  # exp() of more than this is too close to float overflow


@dataclass(frozen=True, slots=True)
class LatencyModel:
    """A parsed latency distribution.

    Attributes
    ----------
    kind : str
        One of ``const``, ``uniform``, ``exp``, ``lognormal``.
    params : tuple of float
        The distribution's parameters, as in the spec string.
    """

    kind: str
    params: tuple[float, ...]

    @property
    def minimum(self) -> float:
        """Smallest latency the model can produce."""
        if self.kind in ("const", "uniform"):
            return self.params[0]
        return 0.0

    @property
    def median(self) -> float:
        """Typical latency: half the copies take longer (``inf`` if it overflows a float)."""
        p = self.params
        if self.kind == "exp":
            return p[0] * math.log(2.0)
        if self.kind == "lognormal":
            return math.exp(p[0]) if p[0] < _LOG_MAX else math.inf
        return self.mean  # const and uniform are symmetric: the median is the mean

    @property
    def mean(self) -> float:
        """Expected latency."""
        p = self.params
        if self.kind == "const":
            return p[0]
        if self.kind == "uniform":
            return (p[0] + p[1]) / 2
        if self.kind == "exp":
            return p[0]
        return math.exp(p[0] + p[1] ** 2 / 2)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` latencies from ``rng`` in one vectorised call."""
        p = self.params
        if self.kind == "const":
            return np.full(n, p[0])
        if self.kind == "uniform":
            return rng.uniform(p[0], p[1], n)
        if self.kind == "exp":
            return rng.exponential(p[0], n)
        return rng.lognormal(p[0], p[1], n)


def parse_latency(spec: str) -> LatencyModel:
    """Parse a latency spec string.

    Parameters
    ----------
    spec : str
        For example ``"const:0.01"``, ``"uniform:0.005,0.02"``, ``"exp:0.05"``,
        ``"lognormal:-4,0.5"``.

    Raises
    ------
    ValueError
        Naming the spec and what is wrong with it.

    Examples
    --------
    >>> parse_latency("uniform:0.005,0.02").minimum
    0.005
    """
    kind, sep, rest = spec.partition(":")
    if not sep or kind not in _ARITY:
        raise ValueError(
            f"must be one of const:x, uniform:a,b, exp:mean, lognormal:mu,sigma; got {spec!r}"
        )
    try:
        params = tuple(float(x) for x in rest.split(","))
    except ValueError:
        raise ValueError(f"parameters of {kind!r} must be numbers; got {spec!r}") from None
    if len(params) != _ARITY[kind] or not all(math.isfinite(x) for x in params):
        raise ValueError(f"{kind!r} takes {_ARITY[kind]} finite number(s); got {spec!r}")
    if kind == "const" and params[0] < 0:
        raise ValueError(f"const latency must be >= 0; got {spec!r}")
    if kind == "uniform" and not 0 <= params[0] <= params[1]:
        raise ValueError(f"uniform bounds must satisfy 0 <= a <= b; got {spec!r}")
    if kind == "exp" and not params[0] > 0:
        raise ValueError(f"exp mean must be > 0; got {spec!r}")
    if kind == "lognormal" and not params[1] >= 0:
        raise ValueError(f"lognormal sigma must be >= 0; got {spec!r}")
    if kind == "lognormal" and not params[0] + 6 * params[1] < _LOG_MAX:
        # such draws overflow to inf: copies would be scheduled for "never", silently
        raise ValueError(
            f"lognormal latency exp(mu + 6 sigma) overflows a float, so copies would never "
            f"arrive; got {spec!r}"
        )
    return LatencyModel(kind, params)
