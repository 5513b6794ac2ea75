"""Latency models: parsing, minimum and mean."""

import math

import numpy as np
import pytest

from swarm_des.latency import parse_latency


@pytest.mark.parametrize(
    ("spec", "minimum", "mean"),
    [
        ("const:0.01", 0.01, 0.01),
        ("uniform:0.005,0.02", 0.005, 0.0125),
        ("exp:0.05", 0.0, 0.05),
        ("lognormal:-4,0.5", 0.0, math.exp(-4 + 0.125)),
    ],
)
def test_models(spec, minimum, mean):
    model = parse_latency(spec)
    assert model.minimum == minimum
    assert model.mean == pytest.approx(mean)
    x = model.sample(np.random.default_rng(0), 200_000)
    assert x.min() >= minimum
    assert x.mean() == pytest.approx(mean, rel=0.02)


@pytest.mark.parametrize("spec", ["", "exp", "exp:", "poisson:1", "uniform:1", "const:x"])
def test_bad_specs(spec):
    with pytest.raises(ValueError):
        parse_latency(spec)
