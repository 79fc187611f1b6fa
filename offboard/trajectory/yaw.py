"""Yaw references along a trajectory: held, turned, following the velocity, or from a file (ENU, rad).

Every profile gives ψ, ψ̇, ψ̈ at a time τ from the path's velocity, acceleration and jerk there. The
values are continuous (unwrapped: a heading that keeps turning passes ±π without a jump; the law wraps
its yaw error itself).

**Velocity** (:class:`VelocityYaw`): the heading of the horizontal velocity, θ = atan2(v_y, v_x), with

    θ̇ = (v_x a_y − v_y a_x) / |v|²,   θ̈ = (v_x j_y − v_y j_x) / |v|² − 2 (v_x a_y − v_y a_x)(v · a) / |v|⁴

(horizontal components). Below a speed it is not defined, so the heading is blended with a held one,
A (an anchor): ψ = A + w (θ − A), with w = σ((|v| − v_lo) / (v_hi − v_lo)) the smootherstep of the
speed (0 below v_lo, 1 above v_hi), whose first two derivatives vanish at both ends, so ψ, ψ̇, ψ̈ stay
continuous:

    ψ̇ = ẇ D + w θ̇,   ψ̈ = ẅ D + 2 ẇ θ̇ + w θ̈,   D = θ − A,
    ẇ = σ' |v|˙ / Δv,   ẅ = σ'' (|v|˙ / Δv)² + σ' |v|¨ / Δv,
    |v|˙ = v · a / |v|,   |v|¨ = (|a|² + v · j) / |v| − (v · a)² / |v|³.

The anchor is the heading the vehicle had when it last slowed below v_hi (at the start: the heading
of its first motion, or a given one), so a trajectory that comes to rest keeps its last heading and
turns back into the velocity smoothly when it moves off again. The band is v_hi = min(0.5 m/s,
v_peak / 5), v_lo = v_hi / 5 (v_peak the path's peak horizontal speed): a slow path blends over the same
share of its speeds as a fast one, so slowing a path down in time (every speed divided by k) divides ψ̇
by k and ψ̈ by k² exactly — the time allocation of waypoints relies on it. The anchors and the unwrapping
are precomputed on a 5 ms grid when the profile is built; evaluation is float math.
"""

from __future__ import annotations

import bisect
import math
from typing import Protocol

import numpy as np

from offboard.trajectory.poly import PiecewisePolynomial
from offboard.trajectory.profile import smootherstep, smootherstep_many

Vec3 = tuple[float, float, float]
#: The highest blend band's top speed (m/s), its share of the peak speed, and v_lo / v_hi.
BLEND_HI_M_S = 0.5
BLEND_HI_OF_PEAK = 0.2
BLEND_LO_OF_HI = 0.2
_GRID_S = 0.005
_MAX_GRID = 400_000


class PathLike(Protocol):
    @property
    def duration_s(self) -> float: ...

    def at(self, tau_s: float) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...],
                                        tuple[float, ...]]: ...

    def many(self, tau_s: np.ndarray) -> np.ndarray: ...


class YawProfile(Protocol):
    def at(self, tau_s: float, v: tuple[float, ...], a: tuple[float, ...],
           j: tuple[float, ...]) -> tuple[float, float, float]:
        """(ψ, ψ̇, ψ̈) at *tau_s*, given the path's velocity, acceleration, jerk there (ENU)."""
        ...

    def many(self, tau_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Shape (3, n): ψ, ψ̇, ψ̈ at each time, given the path's samples *d* there (``many``: (4, 3, n))."""
        ...


class ConstantYaw:
    __slots__ = ("yaw_rad",)

    def __init__(self, yaw_rad: float) -> None:
        self.yaw_rad = yaw_rad

    def at(self, tau_s: float, v: tuple[float, ...], a: tuple[float, ...],
           j: tuple[float, ...]) -> tuple[float, float, float]:
        return self.yaw_rad, 0.0, 0.0

    def many(self, tau_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        out = np.zeros((3, len(tau_s)))
        out[0] = self.yaw_rad
        return out


class TurnYaw:
    """From ψ₀ to ψ₁ (as given: the caller picks the way round) in *duration_s*, minimum-jerk in time:
    ψ = ψ₀ + (ψ₁ − ψ₀) σ(τ / T); peak rate 1.875 |Δψ| / T, peak acceleration (10/√3) |Δψ| / T²."""

    __slots__ = ("duration_s", "end_rad", "start_rad")

    def __init__(self, start_rad: float, end_rad: float, duration_s: float) -> None:
        self.start_rad, self.end_rad, self.duration_s = start_rad, end_rad, duration_s

    def at(self, tau_s: float, v: tuple[float, ...], a: tuple[float, ...],
           j: tuple[float, ...]) -> tuple[float, float, float]:
        if self.duration_s <= 0.0 or tau_s >= self.duration_s:
            return self.end_rad, 0.0, 0.0
        d = self.end_rad - self.start_rad
        s, s1, s2, _ = smootherstep(tau_s / self.duration_s)
        t = self.duration_s
        return self.start_rad + d * s, d * s1 / t, d * s2 / (t * t)

    def many(self, tau_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        if self.duration_s <= 0.0:
            return ConstantYaw(self.end_rad).many(tau_s, d)
        t = self.duration_s
        s, s1, s2 = smootherstep_many(np.asarray(tau_s) / t)
        delta = self.end_rad - self.start_rad
        return np.array([self.start_rad + delta * s, delta * s1 / t, delta * s2 / (t * t)])


class SplineYaw:
    """A yaw given as a 1-axis piecewise polynomial of τ (a trajectory file's ``yaw_rad`` column)."""

    __slots__ = ("poly",)

    def __init__(self, poly: PiecewisePolynomial) -> None:
        self.poly = poly

    def at(self, tau_s: float, v: tuple[float, ...], a: tuple[float, ...],
           j: tuple[float, ...]) -> tuple[float, float, float]:
        (p,), (d,), (dd,), _ = self.poly.at(tau_s)
        if tau_s >= self.poly.duration_s or tau_s <= 0.0:
            return p, 0.0, 0.0
        return p, d, dd

    def many(self, tau_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        tau = np.asarray(tau_s)
        y = self.poly.many(tau)[:3, 0, :]
        y[1:, (tau >= self.poly.duration_s) | (tau <= 0.0)] = 0.0
        return y


class VelocityYaw:
    """The heading of the horizontal velocity, held where the vehicle is (nearly) at rest (module docstring).
    *start_rad*: the held heading before the first motion (None: the heading of the first motion itself, or
    *fallback_rad* if it never moves faster than v_lo)."""

    __slots__ = ("_anchors", "_dt", "_ref", "_switch", "_v_hi", "_v_lo")

    def __init__(self, path: PathLike, start_rad: float | None = None, fallback_rad: float = 0.0,
                 blend_m_s: tuple[float, float] | None = None) -> None:
        duration = path.duration_s
        n = min(max(math.ceil(duration / _GRID_S), 1), _MAX_GRID)
        grid = np.linspace(0.0, duration, n + 1)
        self._dt = duration / n if duration > 0.0 else 1.0
        vel = path.many(grid)[1]
        speed = np.hypot(vel[0], vel[1])
        if blend_m_s is None:
            hi = min(BLEND_HI_M_S, BLEND_HI_OF_PEAK * float(np.max(speed)))
            blend_m_s = (BLEND_LO_OF_HI * hi, hi) if hi > 0.0 else (0.1, 0.5)
        v_lo, v_hi = blend_m_s
        if not 0.0 < v_lo < v_hi:
            raise ValueError(f"blend speeds must satisfy 0 < v_lo < v_hi, got {blend_m_s}")
        self._v_lo, self._v_hi = v_lo, v_hi
        theta = np.arctan2(vel[1], vel[0])
        moving = speed > v_lo
        ref = np.full(n + 1, np.nan)
        anchor = start_rad
        switch: list[float] = []
        anchors: list[float] = []
        k = 0
        while k <= n:
            if not moving[k]:
                k += 1
                continue
            k1 = k
            while k1 + 1 <= n and moving[k1 + 1]:
                k1 += 1
            u = np.unwrap(theta[k:k1 + 1])
            if anchor is None:
                anchor = float(u[0])
            u += math.tau * round((anchor - float(u[0])) / math.tau)
            ref[k:k1 + 1] = u
            sp = speed[k:k1 + 1]
            if float(np.max(sp)) > v_hi * (1.0 + 1e-9):
                fast = np.nonzero(sp >= v_hi)[0]
                # Switch the anchor where w = 1 (the fastest sample), to the heading at the last
                # fast sample: where it then slows down, it holds that heading.
                switch.append(float(grid[k + int(np.argmax(sp))]))
                anchor = float(u[fast[-1]])
                anchors.append(anchor)
            k = k1 + 1
        known = np.nonzero(~np.isnan(ref))[0]
        if start_rad is not None:
            a0 = start_rad
        else:
            a0 = float(ref[known[0]]) if len(known) else fallback_rad
        self._anchors = [a0, *anchors]
        self._switch = switch
        # Where it is not moving, the unwrapping reference is the nearest moving sample's (it only picks
        # the branch of atan2; there w is 0 or small).
        if len(known):
            nearest = known[np.clip(np.searchsorted(known, np.arange(n + 1)), 0, len(known) - 1)]
            before = known[np.clip(np.searchsorted(known, np.arange(n + 1)) - 1, 0, len(known) - 1)]
            pick = np.where(np.abs(before - np.arange(n + 1)) < np.abs(nearest - np.arange(n + 1)), before, nearest)
            ref = ref[pick]
        else:
            ref[:] = a0
        self._ref = [float(x) for x in ref]

    @property
    def start_rad(self) -> float:
        return self._anchors[0]

    def at(self, tau_s: float, v: tuple[float, ...], a: tuple[float, ...],
           j: tuple[float, ...]) -> tuple[float, float, float]:
        anchor = self._anchors[bisect.bisect_right(self._switch, tau_s)]
        vx, vy = v[0], v[1]
        sp = math.hypot(vx, vy)
        v_lo, v_hi = self._v_lo, self._v_hi
        if sp <= v_lo:
            return anchor, 0.0, 0.0
        ax, ay, jx, jy = a[0], a[1], j[0], j[1]
        theta = math.atan2(vy, vx)
        ref = self._ref[min(max(round(tau_s / self._dt), 0), len(self._ref) - 1)]
        theta += math.tau * round((ref - theta) / math.tau)
        s2 = sp * sp
        cross = vx * ay - vy * ax
        dot = vx * ax + vy * ay
        th_d = cross / s2
        th_dd = (vx * jy - vy * jx) / s2 - 2.0 * cross * dot / (s2 * s2)
        if sp >= v_hi:
            return theta, th_d, th_dd
        inv = 1.0 / (v_hi - v_lo)
        w, w1, w2, _ = smootherstep((sp - v_lo) * inv)
        sp_d = dot / sp
        sp_dd = (ax * ax + ay * ay + vx * jx + vy * jy) / sp - dot * dot / (s2 * sp)
        wd = w1 * inv * sp_d
        wdd = w2 * inv * inv * sp_d * sp_d + w1 * inv * sp_dd
        d = theta - anchor
        return anchor + w * d, wd * d + w * th_d, wdd * d + 2.0 * wd * th_d + w * th_dd

    def many(self, tau_s: np.ndarray, d: np.ndarray) -> np.ndarray:
        """:meth:`at` on arrays (the same formulas; the checks sample a trajectory this way)."""
        tau = np.asarray(tau_s, dtype=float)
        anchor = np.asarray(self._anchors)[np.searchsorted(np.asarray(self._switch), tau, side="right")]
        (vx, vy), (ax, ay), (jx, jy) = d[1, :2], d[2, :2], d[3, :2]
        sp = np.hypot(vx, vy)
        moving = sp > self._v_lo
        sp_safe = np.where(moving, sp, 1.0)
        theta = np.arctan2(vy, vx)
        ref = np.asarray(self._ref)[np.clip(np.rint(tau / self._dt).astype(int), 0, len(self._ref) - 1)]
        theta = theta + math.tau * np.round((ref - theta) / math.tau)
        s2 = sp_safe * sp_safe
        cross = vx * ay - vy * ax
        dot = vx * ax + vy * ay
        th_d = cross / s2
        th_dd = (vx * jy - vy * jx) / s2 - 2.0 * cross * dot / (s2 * s2)
        inv = 1.0 / (self._v_hi - self._v_lo)
        w, w1, w2 = smootherstep_many((sp - self._v_lo) * inv)
        sp_d = dot / sp_safe
        sp_dd = (ax * ax + ay * ay + vx * jx + vy * jy) / sp_safe - dot * dot / (s2 * sp_safe)
        wd = w1 * inv * sp_d
        wdd = w2 * inv * inv * sp_d * sp_d + w1 * inv * sp_dd
        dd = theta - anchor
        out = np.array([anchor + w * dd, wd * dd + w * th_d, wdd * dd + 2.0 * wd * th_d + w * th_dd])
        out[0] = np.where(moving, out[0], anchor)
        out[1:, ~moving] = 0.0
        return out
