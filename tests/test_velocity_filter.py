"""The velocity-consistency filter (offboard/control/velocity_filter.py) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.control.velocity_filter import VelocityConsistencyFilter


def feed(f: VelocityConsistencyFilter, t: np.ndarray, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.array([f.update(float(tk), tuple(pk), tuple(vk)) for tk, pk, vk in zip(t, p, v)])


def test_consistent_position_and_velocity_pass_through_unchanged() -> None:
    """p = a t²/2 + v0 t, v = a t + v0: the trapezoid integrates v exactly, so the innovation is 0
    at every sample and the output is the input velocity, at uneven sampling too."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.004, 0.012, 2000))
    a, v0 = np.array([0.3, -0.2, 0.05]), np.array([1.0, 0.5, -0.2])
    p = 0.5 * a * t[:, None] ** 2 + v0 * t[:, None]
    v = a * t[:, None] + v0
    out = feed(VelocityConsistencyFilter(3.0), t, p, v)
    assert np.abs(out - v).max() < 1e-9


def test_a_constant_velocity_bias_is_removed_critically_damped() -> None:
    """v = v_true + b (a step at t = 0) with p consistent with v_true: the output error is
    s²/(s + ω)² of the step, b (1 − ωt) e^(−ωt), to the discretization error O(ωh); and b̂ → b."""
    w, h, b = 2.0, 0.002, np.array([-0.016, 0.015, 0.3])
    t = np.arange(0.0, 6.0, h)
    p = np.zeros((len(t), 3))
    f = VelocityConsistencyFilter(w)
    out = feed(f, t, p, np.tile(b, (len(t), 1)))
    expect = b * (1.0 - w * t[:, None]) * np.exp(-w * t[:, None])
    assert np.abs(out - expect).max() < 0.01 * np.abs(b).max()
    assert np.abs(out[-1]).max() < 1e-3 * np.abs(b).max()  # after 12/ω: the bias is gone
    assert f.bias == pytest.approx(tuple(b), rel=2e-3)


def test_low_frequency_inconsistency_goes_high_frequency_velocity_stays() -> None:
    """v = ṗ + a slow wander (0.05 rad/s) + a fast one (40 rad/s): the slow part is removed, the
    fast part passes (the filter does not smooth velocity; it only makes it agree with position)."""
    h = 0.004
    t = np.arange(0.0, 200.0, h)
    slow, fast = 0.3 * np.sin(0.05 * t), 0.01 * np.sin(40.0 * t)
    p = np.column_stack([np.sin(0.7 * t)] * 3)
    v = np.column_stack([0.7 * np.cos(0.7 * t) + slow + fast] * 3)
    out = feed(VelocityConsistencyFilter(2.0), t, p, v)[len(t) // 2:, 0]
    err = out - 0.7 * np.cos(0.7 * t[len(t) // 2:])
    # The slow part leaks as |s²/(s + ω)²| = (0.05/2)² ≈ 6e-4 of its amplitude; the fast part passes
    # changed by |(2ωs + ω²)/(s + ω)²| ≈ 2ω/40 = 0.1 of its amplitude.
    assert np.abs(err - fast[len(t) // 2:]).max() < 0.3 * 0.01
    assert np.std(err) == pytest.approx(0.01 / math.sqrt(2), rel=0.2)


def test_repeated_samples_are_ignored_and_a_gap_restarts() -> None:
    f = VelocityConsistencyFilter(2.0, max_gap_s=0.5)
    first = f.update(0.0, (0.0, 0.0, 0.0), (0.1, 0.0, 0.0))
    assert first == (0.1, 0.0, 0.0)
    for k in range(1, 200):
        f.update(k * 0.01, (0.0, 0.0, 0.0), (0.1, 0.0, 0.0))
    held = f.bias
    assert held[0] > 0.01
    again = f.update(1.99, (5.0, 5.0, 5.0), (0.1, 0.0, 0.0))  # same time: nothing moves
    assert f.bias == held and again == f.update(1.99, (5.0, 5.0, 5.0), (0.1, 0.0, 0.0))
    assert f.update(1.0, (5.0, 5.0, 5.0), (0.1, 0.0, 0.0)) == again  # older: ignored too
    assert f.update(3.0, (9.0, 9.0, 9.0), (0.2, 0.0, 0.0)) == (0.2, 0.0, 0.0)  # gap > 0.5 s: restart
    assert f.bias == (0.0, 0.0, 0.0)


def test_bad_bandwidth_is_refused() -> None:
    for w in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="omega_rad_s"):
            VelocityConsistencyFilter(w)
