"""The discrete disturbance observer against closed-form answers."""

from __future__ import annotations

import math

import pytest

from offboard.control.ndo import DisturbanceObserver

A = 10.0  # the paper's observer gain


def _run_double_integrator(d_of_t, dts, w_of_k, a=A):
    """Exact double integrator v̇ = w + d with w, d held per step; returns (times, d̃ list)."""
    obs = DisturbanceObserver(a)
    v, t = 0.3, 0.0
    obs.update(v, 0.0)
    errs, times = [d_of_t(t) - obs.d_hat], [t]
    for k, dt in enumerate(dts):
        w = w_of_k(k)
        obs.applied(w)
        v += (w + d_of_t(t)) * dt  # exact for inputs held over the step
        t += dt
        obs.update(v, dt)
        errs.append(d_of_t(t) - obs.d_hat)
        times.append(t)
    return times, errs


def test_constant_disturbance_error_decays_exactly_as_exp_minus_a_t() -> None:
    # Given a constant d = 0.7 and an arbitrary known input, d̃(t) = e^(−a t) d̃(0) (analytic).
    times, errs = _run_double_integrator(lambda t: 0.7, [0.001] * 2000, lambda k: math.sin(0.01 * k))
    for t, e in zip(times, errs):
        assert e == pytest.approx(0.7 * math.exp(-A * t), rel=1e-9, abs=1e-12)


def test_exact_decay_holds_for_uneven_steps() -> None:
    dts = [0.001, 0.004, 0.0025, 0.01, 0.0007] * 100
    times, errs = _run_double_integrator(lambda t: -1.3, dts, lambda k: 2.0 * (k % 3))
    for t, e in zip(times, errs):
        assert e == pytest.approx(-1.3 * math.exp(-A * t), rel=1e-9, abs=1e-12)


def test_sinusoid_steady_error_amplitude_is_omega_over_sqrt_omega2_plus_a2() -> None:
    # d̂ is d low-passed by a/(s + a): steady error amplitude |jω/(jω + a)| = ω/√(ω² + a²) ≈ 0.0499.
    w = 0.5
    dt = 0.001
    times, errs = _run_double_integrator(lambda t: math.cos(w * t), [dt] * 40000, lambda k: 0.0)
    steady = [abs(e) for t, e in zip(times, errs) if t > 10.0]
    assert max(steady) == pytest.approx(w / math.sqrt(w * w + A * A), rel=0.01)


def test_zero_step_and_reset() -> None:
    obs = DisturbanceObserver(A)
    obs.update(1.0, 0.0)
    obs.applied(0.0)
    obs.update(2.0, 0.0)  # a repeated timestamp changes nothing
    assert obs.d_hat == 0.0
    obs.update(3.0, 0.1)
    assert obs.d_hat != 0.0
    obs.reset()
    assert obs.d_hat == 0.0
    obs.update(5.0, 0.1)  # first sample after reset only primes the velocity
    assert obs.d_hat == 0.0


def test_gain_must_be_positive() -> None:
    with pytest.raises(ValueError, match="observer gain"):
        DisturbanceObserver(0.0)
