"""The channel law: Lyapunov decrease, switching functions and adaptation options."""

from __future__ import annotations

import itertools
import math

import pytest

from offboard.control.config import AdaptationConfig, ChannelGains
from offboard.control.filters import CriticallyDampedFilter
from offboard.control.sliding import SWITCHING, SlidingChannel

PAPER_GAINS = ChannelGains(c=1.0, k=1.0, h=2.0, gamma=15.0, a=10.0, boundary_width=0.05)
PAPER_ADAPT = AdaptationConfig(dead_zone=0.0, leakage=0.0, delta_max=None, freeze_on_saturation=False,
                               initial=0.0)


def test_lyapunov_function_decreases_on_the_closed_loop_without_disturbance() -> None:
    # Given ẍ = f + g U (exact model, d = 0 so d̃ = 0 and δ = 0), the paper's law gives
    # V = e1²/2 + s²/2 + δ̃²/(2γ) with δ̃ = δ − δ̂ = −δ̂ has V̇ = −(c + k) e1² − h s² ≤ 0 (the δ̂|s|
    # terms of the law and of δ̂̇ = γ|s| cancel). Check along a 10 kHz trajectory.
    ch = SlidingChannel(PAPER_GAINS, "sign", PAPER_ADAPT)
    f, g, dt = -9.81, 0.5, 1e-4
    x, v, r = 0.0, 0.0, 2.0
    values = []
    for _ in range(80000):
        ch.adapt(dt)
        u, e1, _, s, _ = ch.law(x, v, r, 0.0, 0.0, f, g, 0.0)
        values.append(0.5 * e1 * e1 + 0.5 * s * s + ch.delta_hat ** 2 / (2 * PAPER_GAINS.gamma))
        acc = f + g * u
        x += v * dt + 0.5 * acc * dt * dt  # exact for the held input
        v += acc * dt
    v0 = values[0]
    assert v0 == pytest.approx(0.5 * 4 + 0.5 * 16)  # e1 = −2, α = 2, e2 = −2, s = k e1 + e2 = −4
    # Monotone up to the O(dt²) chattering of sign() near s = 0, and converging.
    worst_rise = max(b - a for a, b in itertools.pairwise(values))
    assert worst_rise < 1e-6 * v0
    assert abs(x - r) < 1e-3


def test_switching_functions() -> None:
    assert SWITCHING["sign"](0.2, 0.1) == 1.0 and SWITCHING["sign"](-1e-9, 0.1) == -1.0
    assert SWITCHING["sign"](0.0, 0.1) == 0.0
    assert SWITCHING["sat"](0.05, 0.1) == pytest.approx(0.5) and SWITCHING["sat"](-3.0, 0.1) == -1.0
    assert SWITCHING["tanh"](0.1, 0.1) == pytest.approx(math.tanh(1.0))


def _drive(ch: SlidingChannel, s_value: float, steps: int, dt: float = 0.01) -> float:
    for _ in range(steps):
        ch.adapt(dt)
        ch.stage1(s_value, 0.0, 0.0, 0.0)  # e1 = s_value, e2 = c e1 → s = (k + c) s_value
    ch.adapt(dt)
    return ch.delta_hat


def test_paper_adaptation_integrates_gamma_abs_s() -> None:
    ch = SlidingChannel(PAPER_GAINS, "sign", PAPER_ADAPT)
    # s = (k + c)·0.1 = 0.2 for 100 steps of 0.01 s: δ̂ = γ·0.2·1.0 = 3.0
    assert _drive(ch, 0.1, 100) == pytest.approx(15.0 * 0.2 * 1.0)


def test_dead_zone_projection_leakage_and_freeze() -> None:
    dz = SlidingChannel(PAPER_GAINS, "tanh", AdaptationConfig(0.5, 0.0, None, False, 0.0))
    assert _drive(dz, 0.1, 100) == 0.0  # |s| = 0.2 < 0.5
    cap = SlidingChannel(PAPER_GAINS, "tanh", AdaptationConfig(0.0, 0.0, 1.0, False, 0.0))
    assert _drive(cap, 0.1, 100) == 1.0
    leak = SlidingChannel(PAPER_GAINS, "tanh", AdaptationConfig(0.0, 2.0, None, False, 0.0))
    # δ̂̇ = γ(|s| − σ δ̂) settles at |s|/σ = 0.1.
    assert _drive(leak, 0.1, 2000, dt=0.001) == pytest.approx(0.1, rel=1e-6)
    frozen = SlidingChannel(PAPER_GAINS, "tanh", AdaptationConfig(0.0, 0.0, None, True, 0.0))
    for _ in range(10):
        frozen.adapt(0.01)
        frozen.stage1(0.1, 0.0, 0.0, 0.0)
        frozen.hold_adaptation()
    frozen.adapt(0.01)
    assert frozen.delta_hat == 0.0


def test_yaw_error_is_wrapped() -> None:
    ch = SlidingChannel(PAPER_GAINS, "tanh", PAPER_ADAPT, wrap=True)
    e1, *_ = ch.stage1(math.pi - 0.01, 0.0, -math.pi + 0.01, 0.0)
    assert e1 == pytest.approx(-0.02)
    e1, *_ = ch.stage1(0.0, 0.0, math.pi, 0.0)
    assert e1 == pytest.approx(math.pi)  # (−π, π]: −π maps to +π


def test_filter_matches_closed_form_step_response() -> None:
    # Critically damped step response: y = 1 − (1 + ω t) e^(−ω t), ẏ = ω² t e^(−ω t).
    w = 2.0
    flt = CriticallyDampedFilter(w)
    t = 0.0
    for dt in [0.01, 0.03, 0.002] * 50:
        y, yd, ydd = flt.step(1.0, dt)
        t += dt
        assert y == pytest.approx(1 - (1 + w * t) * math.exp(-w * t), abs=1e-12)
        assert yd == pytest.approx(w * w * t * math.exp(-w * t), abs=1e-12)
        assert ydd == pytest.approx(w * w * (1 - w * t) * math.exp(-w * t), abs=1e-12)


def test_filter_follows_a_ramp_with_feed_forward_without_lag() -> None:
    flt = CriticallyDampedFilter(1.5, value=0.0, rate=0.5)
    for k in range(1, 200):
        y, yd, _ = flt.step(0.5 * k * 0.01, 0.01, r_rate=0.5)
        assert y == pytest.approx(0.5 * k * 0.01, abs=1e-12) and yd == pytest.approx(0.5)
