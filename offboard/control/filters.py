"""Critically damped second-order filter, used as reference prefilter and as command filter.

The filter state x_f follows a reference r (with optional feed-forward ṙ, r̈) through the error
dynamics ë = −ω² e − 2ω ė, e = x_f − r (ζ = 1: no overshoot, so a limit on r — e.g. the tilt limit
on φd, θd — also bounds x_f). With r̈, ṙ held over a step, the error is propagated exactly:

    e(t)  = (e0 + (ė0 + ω e0) t) e^{−ω t}
    ė(t)  = (ė0 − ω (ė0 + ω e0) t) e^{−ω t}

so the filter is exact at any (also uneven) step, for a reference that is a step, a ramp or a
parabola over the step (its start is extrapolated back from the newest sample r, ṙ, r̈).
Outputs: x_f = r + e, ẋ_f = ṙ + ė, ẍ_f = r̈ + ë.
As a command filter (no derivatives of r known) ṙ = r̈ = 0: the classic ω²/(s + ω)² filter.
"""

from __future__ import annotations

import math


class CriticallyDampedFilter:
    """Scalar filter; ``step`` returns (value, rate, acceleration)."""

    __slots__ = ("_rate", "_value", "omega_n_rad_s")

    def __init__(self, omega_n_rad_s: float, value: float = 0.0, rate: float = 0.0) -> None:
        self.omega_n_rad_s = omega_n_rad_s
        self._value = value
        self._rate = rate

    def reset(self, value: float, rate: float = 0.0) -> None:
        self._value = value
        self._rate = rate

    @property
    def value(self) -> float:
        return self._value

    def step(self, r: float, dt_s: float, r_rate: float = 0.0, r_acc: float = 0.0,
             offset: float | None = None) -> tuple[float, float, float]:
        """Advance by *dt_s* toward the sample (r, ṙ, r̈) taken now.

        *offset*, if given, replaces x_f − r (used to go the short way round for yaw).
        """
        w = self.omega_n_rad_s
        # The reference over the step is r + ṙ τ + r̈ τ²/2 (τ ≤ 0 back to the previous sample), so
        # its value and rate at the start of the step are extrapolated back from the newest sample.
        r_start = r - r_rate * dt_s + 0.5 * r_acc * dt_s * dt_s
        e0 = (self._value - r_start) if offset is None else offset + (r - r_start)
        de0 = self._rate - (r_rate - r_acc * dt_s)
        if dt_s > 0.0:
            decay = math.exp(-w * dt_s)
            b = de0 + w * e0
            e = (e0 + b * dt_s) * decay
            de = (de0 - w * b * dt_s) * decay
        else:
            e, de = e0, de0
        dde = -w * w * e - 2.0 * w * de
        self._value = r + e
        self._rate = r_rate + de
        return self._value, self._rate, r_acc + dde
