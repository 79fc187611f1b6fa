"""The sliding-mode backstepping law of paper eqs. 10-18, written once for any channel.

For a channel ẋ_pos = x_vel, ẋ_vel = f + g U + d with reference r, ṙ, r̈:

    e1 = x_pos − r,   α = ṙ − c e1,   e2 = x_vel − α,   s = k e1 + e2,   α̇ = r̈ − c (x_vel − ṙ)
    U  = [ −k (e2 − c e1) − f + α̇ − e1 − h s − δ̂ σ(s) − d̂ ] / g
    δ̂̇  = γ |s|                                   (paper)

σ is ``sign`` (paper), ``sat(s/ε)`` or ``tanh(s/ε)`` (boundary layer of width ε). With V =
e1²/2 + s²/2 + δ̃²/(2γ) + d̃²/2 the paper obtains V̇ ≤ −(c + k) e1² − h s² − a d̃² (eq. 21).

Adaptation options (all off = the paper): dead zone, σ-modification (leakage), projection onto
[0, δ_max], and freezing while the channel's input saturates (ndo-sbc.md §6.2, §6.7). δ̂ is
integrated by forward Euler at the *next* step, with the step length actually elapsed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from offboard.control.config import AdaptationConfig, ChannelGains
from offboard.control.types import wrap_pi


def _sign(s: float, eps: float) -> float:
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


def _sat(s: float, eps: float) -> float:
    x = s / eps
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


def _tanh(s: float, eps: float) -> float:
    return math.tanh(s / eps)


SWITCHING: dict[str, Callable[[float, float], float]] = {"sign": _sign, "sat": _sat, "tanh": _tanh}


class SlidingChannel:
    """One channel's law and adaptive bound δ̂. ``wrap`` makes e1 an angle difference in (−π, π]."""

    __slots__ = ("_adapt", "_dead_zone", "_delta_max", "_freeze_next", "_gamma", "_leakage", "_project",
                 "_s_prev", "c", "delta_hat", "eps", "gains", "h", "k", "sigma", "wrap")

    def __init__(self, gains: ChannelGains, switching: str, adaptation: AdaptationConfig,
                 wrap: bool = False) -> None:
        self.gains = gains
        self.c, self.k, self.h, self.eps = gains.c, gains.k, gains.h, gains.boundary_width
        self.sigma = SWITCHING[switching]
        self._adapt = adaptation
        # The frozen configs' values, read once (adapt() runs per channel per step).
        self._gamma = gains.gamma
        self._dead_zone, self._leakage, self._delta_max = (adaptation.dead_zone, adaptation.leakage,
                                                           adaptation.delta_max)
        self._project = adaptation.delta_max is not None or adaptation.leakage > 0.0
        self.wrap = wrap
        self.delta_hat = adaptation.initial
        self._s_prev = 0.0
        self._freeze_next = True  # nothing to integrate before the first step

    def reset(self) -> None:
        self.delta_hat = self._adapt.initial
        self._s_prev = 0.0
        self._freeze_next = True

    def adapt(self, dt_s: float) -> float:
        """Integrate δ̂ over the *dt_s* elapsed since the last :meth:`law` call; return δ̂."""
        if self._freeze_next or dt_s <= 0.0:
            return self.delta_hat
        mag = abs(self._s_prev)
        drive = 0.0 if mag < self._dead_zone else mag
        delta = self.delta_hat
        rate = self._gamma * (drive - self._leakage * delta)
        value = delta + rate * dt_s
        if self._delta_max is not None:
            value = min(value, self._delta_max)
        if self._project:
            value = max(value, 0.0)  # projection: a bound is never negative
        self.delta_hat = value
        return value

    def stage1(self, x_pos: float, x_vel: float, r: float, r_rate: float) -> tuple[float, float, float, float]:
        """Return (e1, e2, s, α): errors, surface and stage-1 virtual control (no input computed)."""
        e1 = x_pos - r
        if self.wrap:
            e1 = wrap_pi(e1)
        alpha = r_rate - self.c * e1
        e2 = x_vel - alpha
        s = self.k * e1 + e2
        self._s_prev = s
        self._freeze_next = False
        return e1, e2, s, alpha

    def law(self, x_pos: float, x_vel: float, r: float, r_rate: float, r_acc: float,
            f: float, g: float, d_hat: float) -> tuple[float, float, float, float, float]:
        """Return (U, e1, e2, s, α) for this step (g must be non-zero)."""
        # stage1(), written out (a call less in the 1 kHz loop; the same operations).
        c, k = self.c, self.k
        e1 = x_pos - r
        if self.wrap:
            e1 = wrap_pi(e1)
        alpha = r_rate - c * e1
        e2 = x_vel - alpha
        s = k * e1 + e2
        self._s_prev = s
        self._freeze_next = False
        alpha_dot = r_acc - c * (x_vel - r_rate)
        u = (-k * (e2 - c * e1) - f + alpha_dot - e1 - self.h * s
             - self.delta_hat * self.sigma(s, self.eps) - d_hat) / g
        return u, e1, e2, s, alpha

    def hold_adaptation(self) -> None:
        """Freeze δ̂ over the coming step (the channel's input saturated this step)."""
        if self._adapt.freeze_on_saturation:
            self._freeze_next = True
