"""Rest-to-rest motion along a path of length L: the S-curve of every straight leg and circle.

The speed ramps with the quintic *smootherstep* (a minimum-jerk velocity change):

    ṡ(u) = V σ(u / T_a),   σ(x) = 10x³ − 15x⁴ + 6x⁵,   s(u) = V T_a (2.5x⁴ − 3x⁵ + x⁶)

so acceleration and jerk start and end at zero (s̈ is C¹, the jerk continuous): the peak acceleration is
max σ' · V / T_a = 1.875 V / T_a (at mid-ramp), the peak jerk max |σ''| · V / T_a² = (10 / √3) V / T_a².
Given the speed limit V and the acceleration limit A, T_a = 1.875 V / A; ramping up and down covers
V T_a. A longer leg cruises at V in between; a shorter one (L < V T_a) never reaches cruise: it ramps
to V' = √(A L / 1.875) and straight back down, still at the acceleration A.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.trajectory.limits import TrajectoryError
from offboard.trajectory.poly import PiecewisePolynomial

#: max σ'(x) = σ'(1/2) = 30/16.
RAMP_ACC_FACTOR = 1.875
#: max |σ''(x)| = σ''((3 − √3)/6) = 10/√3.
RAMP_JERK_FACTOR = 10.0 / math.sqrt(3.0)


def smootherstep(x: float) -> tuple[float, float, float, float]:
    """σ(x) = 10x³ − 15x⁴ + 6x⁵ on [0, 1] (0 before, 1 after) and its first three derivatives in x."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    x2 = x * x
    return (x2 * x * (10.0 + x * (-15.0 + 6.0 * x)), 30.0 * x2 * (1.0 - x) ** 2,
            60.0 * x * (1.0 - x) * (1.0 - 2.0 * x), 60.0 - 360.0 * x + 360.0 * x2)


def smootherstep_many(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`smootherstep`'s σ, σ', σ'' on an array (clamped to [0, 1], where σ' and σ'' vanish)."""
    x = np.clip(x, 0.0, 1.0)
    return (x ** 3 * (10.0 + x * (-15.0 + 6.0 * x)), 30.0 * x * x * (1.0 - x) ** 2,
            60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))


@dataclass(frozen=True)
class SCurve:
    """s(τ) from 0 to ``length_m``, at rest at both ends."""

    length_m: float
    #: The speed cruised at (or reached, on a leg too short to cruise), m/s.
    peak_speed_m_s: float
    ramp_s: float
    cruise_s: float
    profile: PiecewisePolynomial | None  #: None for a zero-length path

    @property
    def duration_s(self) -> float:
        return 2.0 * self.ramp_s + self.cruise_s

    def at(self, tau_s: float) -> tuple[float, float, float, float]:
        """(s, ṡ, s̈, s⃛) at *tau_s* (at rest before 0 and after the end)."""
        if self.profile is None:
            return 0.0, 0.0, 0.0, 0.0
        if tau_s >= self.duration_s:
            return self.length_m, 0.0, 0.0, 0.0
        (s,), (v,), (a,), (j,) = self.profile.at(max(tau_s, 0.0))
        return s, v, a, j

    def many(self, tau_s: np.ndarray) -> np.ndarray:
        """Shape (4, n): s, ṡ, s̈, s⃛ at each time (at rest before 0 and after the end)."""
        tau = np.asarray(tau_s, dtype=float)
        if self.profile is None:
            return np.zeros((4, len(tau)))
        out = self.profile.many(np.clip(tau, 0.0, self.duration_s))[:, 0, :]
        out[1:, (tau >= self.duration_s) | (tau <= 0.0)] = 0.0
        return out


def s_curve(length_m: float, speed_m_s: float, acc_m_s2: float) -> SCurve:
    """The profile over *length_m* with cruise speed *speed_m_s* and peak acceleration *acc_m_s2* (module
    docstring)."""
    if not (length_m >= 0.0 and speed_m_s > 0.0 and acc_m_s2 > 0.0) or not all(
            math.isfinite(x) for x in (length_m, speed_m_s, acc_m_s2)):
        raise ValueError(f"s_curve: need length >= 0, speed > 0, acceleration > 0 (finite), got {length_m}, "
                         f"{speed_m_s}, {acc_m_s2}")
    if length_m == 0.0:
        return SCurve(0.0, 0.0, 0.0, 0.0, None)
    v = speed_m_s
    ta = RAMP_ACC_FACTOR * v / acc_m_s2
    if length_m < v * ta:
        v = math.sqrt(acc_m_s2 * length_m / RAMP_ACC_FACTOR)
        ta = RAMP_ACC_FACTOR * v / acc_m_s2
        cruise = 0.0
    else:
        cruise = (length_m - v * ta) / v
    if not (1e-6 <= ta and 2.0 * ta + cruise <= 1e7):
        raise TrajectoryError(f"s_curve: {length_m:g} m at {speed_m_s:g} m/s and {acc_m_s2:g} m/s² would take "
                         f"{2.0 * ta + cruise:.3g} s with ramps of {ta:.3g} s: no sensible motion")
    # Ramp up: s = V T (2.5 x⁴ − 3 x⁵ + x⁶), x = u / T; ramp down mirrors it: s = s2 + V u − (the same).
    up = [0.0, 0.0, 0.0, 0.0, 2.5 * v / ta ** 3, -3.0 * v / ta ** 4, v / ta ** 5]
    s1 = 0.5 * v * ta
    s2 = s1 + v * cruise
    down = [s2, v, 0.0, 0.0, -up[4], -up[5], -up[6]]
    pieces = [up]
    breaks = [0.0, ta]
    if cruise > 0.0:
        pieces.append([s1, v, 0.0, 0.0, 0.0, 0.0, 0.0])
        breaks.append(ta + cruise)
    pieces.append(down)
    breaks.append(breaks[-1] + ta)
    return SCurve(length_m, v, ta, cruise, PiecewisePolynomial(breaks, np.array(pieces)[:, None, :]))
