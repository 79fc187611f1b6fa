"""Velocity made consistent with position: a complementary filter between an autopilot's estimated
position and velocity, applied to what the law is fed.

**Why.** An autopilot's estimated velocity is not the derivative of its estimated position. On PX4
SIH the EKF's east velocity is 0.31-0.39 m/s off the truth, wandering over 3-6 s, while the
derivative of its estimated position is only 0.09 m/s off; ArduCopter SITL reports a steady
(−0.016, +0.015) m/s while its position stays put (``../shared/sitl``; :mod:`sitl_mock.estimator`
models both). A law with velocity feedback treats that as motion: it pushes against a phantom
velocity, and where the inconsistency is steady it settles off the reference by about the bias
over its position gain (the robust law held ArduCopter (−13, +15) mm off target). The law is
judged, and should be, on the estimated *position*; so the velocity it is fed should agree with
that position at low frequency and keep the velocity estimate's quick response.

**The filter** (per axis, any frame): a kinematic observer with a velocity-bias state,

    x̂' = (v − b̂) + 2ω (p − x̂),      b̂' = −ω² (p − x̂),      v_c = v − b̂ + 2ω (p − x̂)

which is the second-order complementary filter

    v_c = s²/(s + ω)² · v  +  (2ωs + ω²)/(s + ω)² · ṗ

(derivation: e = p − x̂ obeys e (s + ω)² = s (ṗ − v)). Below ω the velocity comes from the
position's derivative, above it from the velocity estimate; a slow velocity error at frequency
ω_b leaks through as (ω_b/ω)², a constant one not at all, and a consistent pair (p, v) gives
v_c = v (the filter is transparent on truth). High-frequency position noise reaches v_c with a
gain of at most 2ω: nothing is differentiated without bound. Discrete form per new sample, at
its own interval h (uneven sampling is fine): x̂ is carried with the trapezoid of v − b̂ over h,
then corrected by the innovation with gains 2ωh and ω²h (h is capped at 0.2/ω, so a late sample
cannot make the correction unstable; a gap longer than ``max_gap_s`` restarts the filter at the
sample).

Measured on the recorded PX4 SIH telemetry against SIH truth (40 s hover): east velocity error
std 0.31 → 0.20 m/s at ω = 2 rad/s; its sample-to-sample jitter (what the observer differentiates)
is unchanged — that part is the observer bandwidth's to handle, not this filter's.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]


class VelocityConsistencyFilter:
    """Three independent axes; :meth:`update` once per new sample (repeats are ignored)."""

    __slots__ = ("_bias", "_gap_s", "_h_max", "_inn", "_omega", "_t", "_v", "_xhat")

    def __init__(self, omega_rad_s: float, max_gap_s: float = 0.5) -> None:
        if not (math.isfinite(omega_rad_s) and omega_rad_s > 0.0):
            raise ValueError(f"omega_rad_s must be finite and > 0, got {omega_rad_s!r}")
        self._omega = omega_rad_s
        self._h_max = 0.2 / omega_rad_s
        self._gap_s = max_gap_s
        self._t: float | None = None
        self._xhat: list[float] = [0.0, 0.0, 0.0]
        self._bias: list[float] = [0.0, 0.0, 0.0]
        self._v: Vec3 = (0.0, 0.0, 0.0)
        self._inn: list[float] = [0.0, 0.0, 0.0]  # p − x̂ after the correction

    def reset(self) -> None:
        self._t = None

    @property
    def bias(self) -> Vec3:
        """Current velocity-bias estimate b̂ (units of the velocity)."""
        return (self._bias[0], self._bias[1], self._bias[2])

    def update(self, t_s: float, pos: Vec3, vel: Vec3) -> Vec3:
        """The consistent velocity for the sample (t_s, pos, vel); the same sample again (same or an
        earlier time) returns the previous result unchanged."""
        t0 = self._t
        if t0 is not None and t_s <= t0:
            return self._corrected(vel)
        if t0 is None or t_s - t0 > self._gap_s:
            self._t = t_s
            self._xhat = [pos[0], pos[1], pos[2]]
            self._bias = [0.0, 0.0, 0.0]
            self._inn = [0.0, 0.0, 0.0]
            self._v = vel
            return vel
        h = min(t_s - t0, self._h_max)
        w = self._omega
        k1, k2 = 2.0 * w * h, w * w * h
        xh, b, v0, e = self._xhat, self._bias, self._v, self._inn
        for i in range(3):
            x = xh[i] + 0.5 * ((v0[i] - b[i]) + (vel[i] - b[i])) * (t_s - t0)
            inn = pos[i] - x
            xh[i] = x + k1 * inn
            b[i] -= k2 * inn
            e[i] = pos[i] - xh[i]
        self._t = t_s
        self._v = vel
        return self._corrected(vel)

    def _corrected(self, vel: Vec3) -> Vec3:
        b, e, k = self._bias, self._inn, 2.0 * self._omega
        return (vel[0] - b[0] + k * e[0], vel[1] - b[1] + k * e[1], vel[2] - b[2] + k * e[2])
