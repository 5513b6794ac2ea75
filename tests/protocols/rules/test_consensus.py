"""Unit tests of the consensus and role rules in protocols.rules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from protocols import rules


def test_sharpening_multipliers_of_the_reference():
    m = rules.sharpening_multipliers(0.15, 30)
    assert m[0] == pytest.approx(0.027075, abs=1e-6)
    assert m[-1] == pytest.approx(0.039592, abs=1e-6)
    m = rules.sharpening_multipliers(0.03, 30)
    assert (m[0], m[-1]) == pytest.approx((0.016706, 0.049960), abs=1e-6)
    assert m.mean() == pytest.approx(1 / 30)
    for delta, ratio in [(0.299, 1.002), (0.15, 1.462), (0.03, 2.991), (0.003, 6.962)]:
        m = rules.sharpening_multipliers(delta, 30)
        assert m[-1] / m[0] == pytest.approx(ratio, abs=1e-3)
    with pytest.raises(ValueError, match="2 options"):
        rules.sharpening_multipliers(0.1, 1)


def test_sharpen_zero_spread_zeroes_the_smallest_entry():
    p = np.array([0.2, 0.5, 0.3])
    out = rules.sharpen(p, 0.0)
    assert out[0] == 0.0 and out.sum() == pytest.approx(1.0) and out.argmax() == 1


def test_sharpen_above_threshold_is_identity():
    p = np.array([0.2, 0.5, 0.3])
    assert rules.sharpen(p, 0.3) is p


def test_sharpen_resolves_a_top_tie_to_the_higher_index():
    out = rules.sharpen(np.array([0.4, 0.4, 0.2]), 0.1)
    assert out.argmax() == 1


@settings(max_examples=60, deadline=None)
@given(
    p=arrays(float, st.integers(2, 40), elements=st.floats(0.01, 1.0)),
    delta=st.floats(0.0, 0.2999),
)
def test_sharpen_keeps_the_argmax_and_sums_to_one(p, delta):
    p = p / p.sum()
    out = rules.sharpen(p, delta)
    assert out.sum() == pytest.approx(1.0)
    if (p == p.max()).sum() == 1:
        assert out.argmax() == p.argmax()


def test_consensus_update_branches():
    own, nb = np.array([0.6, 0.4]), [np.array([0.7, 0.3]), np.array([0.2, 0.8])]
    avg, sharpened = rules.consensus_update(own, nb, False, 1.0, [3.0, 1.0])
    assert np.allclose(avg, (own + 3 * nb[0] + nb[1]) / 5) and not sharpened
    close = [np.array([0.62, 0.38])]
    out, sharpened = rules.consensus_update(own, close, True, 0.0, [])
    assert sharpened and out[0] > 0.61
    out, sharpened = rules.consensus_update(own, close, True, 0.0, [], sharpen_allowed=False)
    assert not sharpened and np.allclose(out, [0.61, 0.39])


def test_initial_preferences_and_forcing():
    rng = np.random.default_rng(1)
    p = rules.initial_preferences(rng, 5, 4, forced={2: 3})
    assert np.allclose(p.sum(axis=1), 1) and p[2].argmax() == 3
    q = rules.force_option(np.array([0.5, 0.5]), 1)
    assert q[1] >= 0.5 and q.sum() == pytest.approx(1)


def test_entropy_and_spread():
    assert rules.entropy(np.full(30, 1 / 30)) == pytest.approx(np.log2(30))
    assert rules.entropy(np.array([1.0, 0.0])) == 0.0
    assert rules.l1_spread([np.array([1.0, 0.0]), np.array([0.0, 1.0])]) == 2.0
    assert rules.l1_spread([np.array([1.0, 0.0])]) == 0.0


def test_shifts_and_tie_break():
    v = np.array([0.0, 1.0, 0.0, 0.0])
    assert rules.shift_left(v).argmax() == 2 and rules.shift_right(v).argmax() == 0
    assert rules.tie_break_weight(5, 0, 10) > rules.tie_break_weight(5, 1, 10) > 5


def test_role_rules():
    assert rules.claim_beats(0.5, 2, 0.5, 1) and not rules.claim_beats(0.5, 1, 0.5, 2)
    taken = np.array([True, False, False])
    assert rules.best_free_role(np.array([0.9, 0.1, 0.1]), taken) == 1
    assert rules.best_free_role(np.array([0.9, 0.1]), np.array([True, True])) == -1


@settings(max_examples=300, deadline=None)
@given(
    st.integers(1, 9),
    st.integers(2, 40),
    st.integers(0, 2**32 - 1),
    st.booleans(),
    st.floats(0.0, 0.2),
)
def test_stacked_update_is_bit_for_bit_the_row_by_row_rules(k, d, seed, agree, closeness):
    # the asynchronous robots use the stacked form (fewer array operations); it must give
    # exactly the bits of the reference-shaped functions the lock-step engine composes
    rng = np.random.default_rng(seed)
    base = rng.random(d)
    # rows close together (so sharpening happens) or far apart
    raw = base + closeness * rng.random((k, d)) if closeness else rng.random((k, d))
    rows = raw / raw.sum(axis=1, keepdims=True)
    weights = list(rng.random(k) * 10 + 1)
    new, sharpened = rules.consensus_update_stacked(rows.copy(), agree, None if agree else weights)
    if not agree:
        want = rules.weighted_average(rows[0], weights[0], list(rows[1:]), weights[1:])
        assert not sharpened
    else:
        want = rules.equal_average(rows[0], list(rows[1:]))
        delta = rules.l1_spread(list(rows))
        assert sharpened == (delta < rules.SHARPEN_THRESHOLD)
        want = rules.sharpen(want, delta)
    assert new.tobytes() == want.tobytes()
