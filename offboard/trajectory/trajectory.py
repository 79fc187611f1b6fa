"""``Trajectory``: a reference r(τ), ṙ, r̈ and yaw ψ, ψ̇, ψ̈ over a duration, planned within :class:`Limits`.

Built by :meth:`Trajectory.goto`, :meth:`~Trajectory.circle`, :meth:`~Trajectory.waypoints` and
:meth:`~Trajectory.from_csv` (docs/trajectories.md); :meth:`Trajectory.sample` gives the
:class:`~offboard.control.types.Reference` at τ (ENU/FLU, the law's frame): before 0 the start,
after the end the end point at rest. Every trajectory starts and ends at rest and is checked on dense
samples against its limits when it is built (a :class:`TrajectoryError` names what breaks which limit
and when).

Positions and headings are given in NED (``position_ned_m``, ``yaw_ned_rad``: PX4's local frame, heading
from north, clockwise) or ENU (``position_enu_m``, ``yaw_enu_rad``: from east, counter-clockwise) —
the names of the mission file keys; conversions go through :mod:`offboard.frames`.

Yaw, on every kind that moves: ``yaw="hold"`` (the default: the start's heading), ``yaw="velocity"``
(the heading of the horizontal velocity, held where the vehicle is nearly at rest,
:class:`~offboard.trajectory.yaw.VelocityYaw`; on a circle the tangent), or a fixed heading
(``yaw_ned_rad`` / ``yaw_enu_rad``). A trajectory that must start at a given point and heading (a goto or
waypoints path from the current reference; a circle or file given ``start``) first turns on the spot or
flies a goto *lead-in* to where its own path starts, so the whole is continuous (:meth:`with_lead_in`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from offboard import frames
from offboard.control.types import ZERO3, Reference, Vec3
from offboard.trajectory import minsnap
from offboard.trajectory.circle import CirclePath, TangentYaw
from offboard.trajectory.csvfile import CsvPath, check_csv, read_csv
from offboard.trajectory.limits import Limits, Peaks, TrajectoryError, Violation, sample_arrays
from offboard.trajectory.poly import Derivs, PiecewisePolynomial
from offboard.trajectory.profile import RAMP_ACC_FACTOR, RAMP_JERK_FACTOR, s_curve
from offboard.trajectory.yaw import ConstantYaw, PathLike, SplineYaw, TurnYaw, VelocityYaw, YawProfile

YawMode = Literal["hold", "velocity"]
Direction = Literal["clockwise", "counter-clockwise"]
#: Closer than this (m, rad) a trajectory already starts where it should: no lead-in.
SAME_POSITION_M = 1e-3
SAME_YAW_RAD = 1e-3
#: Sampling step of the limit checks (at most), s.
CHECK_DT_S = 0.01
#: The longest trajectory built, s (a path that would take longer is an error, not an hour of planning).
MAX_DURATION_S = 1800.0


class StillPath:
    """At one point, at rest, for no time (the path of a turn on the spot)."""

    __slots__ = ("point",)
    duration_s = 0.0

    def __init__(self, point: Vec3) -> None:
        self.point = point

    def at(self, tau_s: float) -> Derivs:
        return self.point, ZERO3, ZERO3, ZERO3

    def many(self, tau_s: np.ndarray) -> np.ndarray:
        out = np.zeros((4, 3, len(tau_s)))
        out[0] = np.asarray(self.point, dtype=float)[:, None]
        return out


@dataclass(frozen=True)
class _Part:
    """One piece of a trajectory from *t0_s*: a path (held at its end, at rest, once it is over) and a yaw."""

    t0_s: float
    duration_s: float
    path: PathLike
    yaw: YawProfile
    yaw_offset_rad: float = 0.0

    def at(self, u: float) -> Reference:
        v: tuple[float, ...]
        a: tuple[float, ...]
        j: tuple[float, ...]
        if u >= self.path.duration_s:
            p = self.path.at(self.path.duration_s)[0]
            v = a = j = ZERO3
        else:
            p, v, a, j = self.path.at(max(u, 0.0))
        psi, dpsi, ddpsi = self.yaw.at(u, v, a, j)
        return Reference(pos_enu_m=p, yaw_rad=psi + self.yaw_offset_rad, vel_enu_m_s=v,  # type: ignore[arg-type]
                         acc_enu_m_s2=a, yaw_rate_rad_s=dpsi, yaw_acc_rad_s2=ddpsi)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Samples:
    """A trajectory sampled at times ``tau_s`` (n): ENU positions, velocities, accelerations (3 × n), yaw (n)."""

    tau_s: np.ndarray
    pos_enu_m: np.ndarray
    vel_enu_m_s: np.ndarray
    acc_enu_m_s2: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_rad_s: np.ndarray
    yaw_acc_rad_s2: np.ndarray


def _point(ned: Sequence[float] | None, enu: Sequence[float] | None, what: str) -> Vec3:
    if (ned is None) == (enu is None):
        raise TrajectoryError(f"{what}: give exactly one of {what}_ned_m or {what}_enu_m")
    v = tuple(float(x) for x in (enu if enu is not None else frames.ned_to_enu(tuple(ned))))  # type: ignore[arg-type]
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise TrajectoryError(f"{what}: expected 3 finite coordinates, got {ned if enu is None else enu!r}")
    return v  # type: ignore[return-value]


def yaw_choice(yaw: str | None, yaw_ned_rad: float | None, yaw_enu_rad: float | None,
             allowed: tuple[str, ...] = ("hold", "velocity")) -> str | float:
    """The yaw asked for: "hold", "velocity" (or "file"), or a fixed ENU heading (rad)."""
    given = [x for x in (yaw, yaw_ned_rad, yaw_enu_rad) if x is not None]
    if len(given) > 1:
        raise TrajectoryError("give at most one of yaw, yaw_ned_rad, yaw_enu_rad")
    if yaw_ned_rad is not None:
        return frames.heading_ned_to_enu(float(yaw_ned_rad))
    if yaw_enu_rad is not None:
        return float(yaw_enu_rad)
    if yaw is None:
        return "hold"
    if yaw not in allowed:
        raise TrajectoryError(f"yaw: {yaw!r} is not one of {list(allowed)} (or give yaw_ned_rad / yaw_enu_rad)")
    return yaw


def _toward(start_rad: float, target_rad: float) -> float:
    """*target_rad* on the branch nearest *start_rad* (the short way round)."""
    return start_rad + frames.wrap_pi(target_rad - start_rad)


def turn_duration_s(delta_rad: float, limits: Limits) -> float:
    """The shortest minimum-jerk turn by *delta_rad* within the yaw rate and acceleration limits, s:
    max(1.875 |Δψ| / ψ̇_max, √((10/√3) |Δψ| / ψ̈_max))."""
    d = abs(delta_rad)
    return max(RAMP_ACC_FACTOR * d / limits.max_yaw_rate_rad_s,
               math.sqrt(RAMP_JERK_FACTOR * d / limits.max_yaw_acc_rad_s2))


def _user_limit(name: str, value: float | None, limit: float, limit_name: str) -> float:
    if value is None:
        return limit
    if not (math.isfinite(value) and value > 0.0):
        raise TrajectoryError(f"{name}: must be > 0, got {value!r}")
    if value > limit * (1.0 + 1e-9):
        raise TrajectoryError(f"{name}: {value:g} exceeds the limit {limit:g} ({limit_name})")
    return value


@dataclass(frozen=True)
class _Leg:
    """Speed and acceleration limits of motion along a unit direction (horizontal and vertical apart)."""

    speed_xy_m_s: float
    speed_up_m_s: float
    speed_down_m_s: float
    acc_xy_m_s2: float
    limits: Limits

    @classmethod
    def of(cls, limits: Limits, speed_m_s: float | None, acc_m_s2: float | None, speed_up_m_s: float | None,
           speed_down_m_s: float | None) -> _Leg:
        return cls(_user_limit("speed_m_s", speed_m_s, limits.max_speed_xy_m_s, "limits.max_speed_xy_m_s"),
                   _user_limit("speed_up_m_s", speed_up_m_s, limits.max_speed_up_m_s, "limits.max_speed_up_m_s"),
                   _user_limit("speed_down_m_s", speed_down_m_s, limits.max_speed_down_m_s,
                               "limits.max_speed_down_m_s"),
                   _user_limit("acc_m_s2", acc_m_s2, limits.acc_xy_m_s2,
                               "limits.max_acc_xy_m_s2 and g tan(max_tilt)"), limits)

    def along(self, u: Vec3) -> tuple[float, float]:
        """(speed, acceleration) along unit vector *u* such that every component stays within its limit, the
        thrust within the tilt limit included (|a_xy| ≤ (g + a_z) tan θ for accelerating either way)."""
        hxy, uz = math.hypot(u[0], u[1]), u[2]
        lim = self.limits
        speeds, accs = [], []
        if hxy > 1e-12:
            speeds.append(self.speed_xy_m_s / hxy)
            accs.append(self.acc_xy_m_s2 / hxy)
        if abs(uz) > 1e-12:
            speeds.append((self.speed_up_m_s if uz > 0 else self.speed_down_m_s) / abs(uz))
            accs.append(min(lim.max_acc_up_m_s2, lim.max_acc_down_m_s2) / abs(uz))
        tan = math.tan(lim.max_tilt_rad)
        accs.append(lim.gravity_m_s2 * tan / (hxy + abs(uz) * tan))
        return min(speeds), min(accs)

    def utilization(self, d: np.ndarray) -> np.ndarray:
        """Per sample (``many`` output), max of speed / limit and √(acceleration / limit) (≤ 1: within)."""
        v, a = d[1], d[2]
        lim = self.limits
        vxy, axy = np.hypot(v[0], v[1]), np.hypot(a[0], a[1])
        room = np.maximum((lim.gravity_m_s2 + a[2]) * math.tan(lim.max_tilt_rad), 1e-9)
        return np.max(np.stack([
            vxy / self.speed_xy_m_s, np.maximum(v[2], 0.0) / self.speed_up_m_s,
            np.maximum(-v[2], 0.0) / self.speed_down_m_s, np.sqrt(axy / self.acc_xy_m_s2),
            np.sqrt(np.maximum(a[2], 0.0) / lim.max_acc_up_m_s2),
            np.sqrt(np.maximum(-a[2], 0.0) / lim.max_acc_down_m_s2), np.sqrt(axy / room)]), axis=0)


def _line(start: Vec3, target: Vec3, leg: _Leg) -> PiecewisePolynomial | StillPath:
    """The straight rest-to-rest leg start → target on the S-curve of its direction's limits."""
    delta = np.subtract(target, start)
    length = float(np.linalg.norm(delta))
    if length < 1e-9:
        return StillPath(start)
    u = delta / length
    speed, acc = leg.along((float(u[0]), float(u[1]), float(u[2])))
    prof = s_curve(length, speed, acc).profile
    assert prof is not None
    c = prof.coeffs[:, 0, :]  # (pieces, 7)
    coeffs = u[None, :, None] * c[:, None, :]
    coeffs[:, :, 0] += np.asarray(start, dtype=float)[None, :]
    return PiecewisePolynomial(prof.breaks_s, coeffs)


class Trajectory:
    """A planned reference (module docstring). Build one with the class methods."""

    def __init__(self, parts: list[_Part], kind: str, limits: Limits, source: CsvPath | None = None) -> None:
        if not parts:
            raise ValueError("a trajectory needs at least one part")
        self._parts = parts
        self._starts = [p.t0_s for p in parts[1:]]
        #: goto, circle, waypoints or trajectory (a file).
        self.kind = kind
        self.limits = limits
        self._source = source
        last = parts[-1]
        self.duration_s: float = last.t0_s + last.duration_s
        if not self.duration_s <= MAX_DURATION_S:
            raise TrajectoryError(f"{kind}: it would take {self.duration_s:.6g} s, more than the {MAX_DURATION_S:g} s "
                                  "a trajectory may last (too slow or too long)")
        first = parts[0].at(0.0)
        self.start = Reference(pos_enu_m=first.pos_enu_m, yaw_rad=first.yaw_rad)
        end = last.at(last.duration_s)
        self.end = Reference(pos_enu_m=end.pos_enu_m, yaw_rad=end.yaw_rad)
        self._peaks: Peaks | None = None

    # -- evaluation -------------------------------------------------------------------------------
    def sample(self, tau_s: float) -> Reference:
        """The reference τ = *tau_s* seconds into the trajectory (ENU/FLU); the start before 0, the end at
        rest from the end on."""
        if tau_s >= self.duration_s:
            return self.end
        if tau_s <= 0.0:
            return self.start
        part = self._parts[bisect.bisect_right(self._starts, tau_s)]
        return part.at(tau_s - part.t0_s)

    def samples(self, tau_s: np.ndarray | Sequence[float]) -> Samples:
        """:meth:`sample` at many times at once, as arrays (the same formulas, in numpy: checks, plots)."""
        tau = np.asarray(tau_s, dtype=float)
        n = len(tau)
        pos, vel, acc = np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n))
        yaw = np.zeros((3, n))
        inside = (tau > 0.0) & (tau < self.duration_s)
        which = np.searchsorted(np.asarray(self._starts), tau, side="right")
        for k, part in enumerate(self._parts):
            m = inside & (which == k)
            if not m.any():
                continue
            u = tau[m] - part.t0_s
            d = part.path.many(np.minimum(u, part.path.duration_s))
            d[1:, :, u >= part.path.duration_s] = 0.0
            pos[:, m], vel[:, m], acc[:, m] = d[0], d[1], d[2]
            yaw[:, m] = part.yaw.many(u, d)
            yaw[0, m] += part.yaw_offset_rad
        for mask, ref in ((tau <= 0.0, self.start), (tau >= self.duration_s, self.end)):
            pos[:, mask] = np.asarray(ref.pos_enu_m, dtype=float)[:, None]
            yaw[0, mask] = ref.yaw_rad
        return Samples(tau, pos, vel, acc, yaw[0], yaw[1], yaw[2])

    @property
    def breaks_s(self) -> np.ndarray:
        """Every τ where a part or polynomial piece begins or ends (where the jerk, or with a file's spline,
        the acceleration may change abruptly; everything is continuous elsewhere), sorted."""
        out = []
        for p in self._parts:
            out += [p.t0_s, p.t0_s + p.path.duration_s, p.t0_s + p.duration_s]
            arc = getattr(p.path, "arc", None)
            poly = arc.profile if arc is not None else p.path
            if isinstance(poly, PiecewisePolynomial):
                out += list(p.t0_s + poly.breaks_s)
        return np.unique(np.array(out))

    def check_times(self) -> np.ndarray:
        """The sample times of the limit checks: every part boundary and at most CHECK_DT_S apart."""
        n = max(math.ceil(self.duration_s / CHECK_DT_S), 1)
        ts = [np.linspace(0.0, self.duration_s, n + 1)]
        for p in self._parts:
            ts.append(np.array([p.t0_s, p.t0_s + p.path.duration_s, p.t0_s + p.duration_s]))
        return np.unique(np.clip(np.concatenate(ts), 0.0, self.duration_s))

    def _check(self) -> tuple[Peaks, Violation | None]:
        s = self.samples(self.check_times())
        return sample_arrays(s.tau_s, s.pos_enu_m, s.vel_enu_m_s, s.acc_enu_m_s2, s.yaw_rate_rad_s,
                             s.yaw_acc_rad_s2, self.limits)

    @property
    def peaks(self) -> Peaks:
        """Extremes of the trajectory on its check samples (speeds, accelerations, yaw rate, extent)."""
        if self._peaks is None:
            self._peaks = self._check()[0]
        return self._peaks

    @property
    def peak_speed_m_s(self) -> float:
        return self.peaks.speed_m_s

    @property
    def peak_acc_m_s2(self) -> float:
        return self.peaks.acc_m_s2

    def _checked(self) -> Trajectory:
        peaks, bad = self._check()
        self._peaks = peaks
        if bad is not None:
            where = f" ({self._source.where(bad.tau_s - self._parts[-1].t0_s)} of {self._source.file})" \
                if self._source is not None else ""
            raise TrajectoryError(f"{self.kind}: {bad.describe()}{where}")
        return self

    def __repr__(self) -> str:
        return (f"Trajectory({self.kind}, {self.duration_s:.3f} s, from {self.start.pos_enu_m} to "
                f"{self.end.pos_enu_m} ENU)")

    def within(self, limits: Limits) -> Trajectory:
        """This trajectory checked against *limits* (e.g. a vehicle's, for one planned with the defaults): itself
        if they are its own, else the same reference under *limits* (:class:`TrajectoryError` if it breaks one)."""
        if limits == self.limits:
            return self
        return Trajectory(self._parts, self.kind, limits, self._source)._checked()

    # -- joining ----------------------------------------------------------------------------------
    def with_lead_in(self, start: Reference, speed_m_s: float | None = None) -> Trajectory:
        """This trajectory entered from *start* (position and heading, at rest): a turn on the spot, or a goto
        lead-in that turns to this trajectory's heading on the way, when it does not start there already
        (then it is returned as is). The lead-in flies at *speed_m_s* (default: the limits' horizontal speed)."""
        same_pos = math.dist(start.pos_enu_m, self.start.pos_enu_m) <= SAME_POSITION_M
        if same_pos and abs(frames.wrap_pi(start.yaw_rad - self.start.yaw_rad)) <= SAME_YAW_RAD:
            return self
        leg = _Leg.of(self.limits, min(speed_m_s, self.limits.max_speed_xy_m_s) if speed_m_s else None, None,
                      None, None)
        path = StillPath(start.pos_enu_m) if same_pos else _line(start.pos_enu_m, self.start.pos_enu_m, leg)
        yaw_end = _toward(start.yaw_rad, self.start.yaw_rad)
        d = max(path.duration_s, turn_duration_s(yaw_end - start.yaw_rad, self.limits))
        lead = _Part(0.0, d, path, TurnYaw(start.yaw_rad, yaw_end, d))
        shift = yaw_end - self.start.yaw_rad  # a multiple of 2π: keep the heading continuous
        parts = [lead, *(_Part(p.t0_s + d, p.duration_s, p.path, p.yaw, p.yaw_offset_rad + shift)
                         for p in self._parts)]
        return Trajectory(parts, self.kind, self.limits, self._source)._checked()

    # -- constructors -----------------------------------------------------------------------------
    @classmethod
    def goto(cls, start: Reference, *, speed_m_s: float, position_ned_m: Sequence[float] | None = None,
             position_enu_m: Sequence[float] | None = None, acc_m_s2: float | None = None,
             speed_up_m_s: float | None = None, speed_down_m_s: float | None = None, yaw: YawMode | None = None,
             yaw_ned_rad: float | None = None, yaw_enu_rad: float | None = None,
             limits: Limits | None = None) -> Trajectory:
        """A straight leg from *start* to the point, at rest at both ends: an S-curve that cruises at
        *speed_m_s* (horizontal, m/s) once the leg is long enough, accelerating at most *acc_m_s2*
        (horizontal, default the limit); climb and descent within *speed_up_m_s* / *speed_down_m_s* (default
        the limits) and the vertical acceleration limits. A fixed heading is turned to on the way
        (minimum-jerk over the leg, longer if the yaw limits need it); ``yaw="velocity"`` turns on the spot
        to the leg's direction first."""
        lim = limits or Limits.defaults()
        target = _point(position_ned_m, position_enu_m, "position")
        _inside(lim, target, "goto: the target")
        leg = _Leg.of(lim, speed_m_s, acc_m_s2, speed_up_m_s, speed_down_m_s)
        path = _line(start.pos_enu_m, target, leg)
        heading = yaw_choice(yaw, yaw_ned_rad, yaw_enu_rad)
        y0 = start.yaw_rad
        if heading == "velocity":
            dx, dy = target[0] - start.pos_enu_m[0], target[1] - start.pos_enu_m[1]
            if math.hypot(dx, dy) <= SAME_POSITION_M:
                return cls([_Part(0.0, path.duration_s, path, ConstantYaw(y0))], "goto", lim)._checked()
            h = math.atan2(dy, dx)
            leg_traj = cls([_Part(0.0, path.duration_s, path, ConstantYaw(h))], "goto", lim)
            return leg_traj.with_lead_in(Reference(pos_enu_m=start.pos_enu_m, yaw_rad=y0))
        if heading == "hold":
            return cls([_Part(0.0, path.duration_s, path, ConstantYaw(y0))], "goto", lim)._checked()
        assert isinstance(heading, float)
        y1 = _toward(y0, heading)
        d = max(path.duration_s, turn_duration_s(y1 - y0, lim))
        return cls([_Part(0.0, d, path, TurnYaw(y0, y1, d))], "goto", lim)._checked()

    @classmethod
    def circle(cls, *, radius_m: float, speed_m_s: float, center_ned_m: Sequence[float] | None = None,
               center_enu_m: Sequence[float] | None = None, direction: Direction = "counter-clockwise",
               turns: float | None = None, duration_s: float | None = None, climb_rate_m_s: float = 0.0,
               start_angle_enu_rad: float | None = None, start: Reference | None = None,
               yaw: YawMode | None = None, yaw_ned_rad: float | None = None, yaw_enu_rad: float | None = None,
               acc_m_s2: float | None = None, limits: Limits | None = None) -> Trajectory:
        """*turns* of a circle (or for *duration_s*, spin-up and spin-down included) of *radius_m* about the
        centre at *speed_m_s* (horizontal), *direction* as seen from above, climbing at *climb_rate_m_s*
        (m/s, up positive: a helix) at cruise. It starts at rest at *start_angle_enu_rad* (the angle of the
        start point about the centre, ENU: from east, counter-clockwise; default the point nearest *start*,
        else east of the centre) and spins up and down within the acceleration limit, the centripetal v²/r
        included. Given *start*, it is entered from there with a lead-in (:meth:`with_lead_in`) at
        *speed_m_s*. ``yaw="velocity"``: the tangent."""
        lim = limits or Limits.defaults()
        center = _point(center_ned_m, center_enu_m, "center")
        if not (math.isfinite(radius_m) and radius_m > 0.0):
            raise TrajectoryError(f"circle: radius_m must be > 0, got {radius_m!r}")
        if (turns is None) == (duration_s is None):
            raise TrajectoryError("circle: give exactly one of turns or duration_s")
        if direction not in ("clockwise", "counter-clockwise"):
            raise TrajectoryError(f"circle: direction {direction!r} is not one of ['clockwise', 'counter-clockwise']")
        leg = _Leg.of(lim, speed_m_s, acc_m_s2, None, None)
        v = leg.speed_xy_m_s
        if not math.isfinite(climb_rate_m_s):
            raise TrajectoryError(f"circle: climb_rate_m_s must be finite, got {climb_rate_m_s!r}")
        if climb_rate_m_s > lim.max_speed_up_m_s or -climb_rate_m_s > lim.max_speed_down_m_s:
            which = "limits.max_speed_up_m_s" if climb_rate_m_s > 0 else "limits.max_speed_down_m_s"
            raise TrajectoryError(f"circle: climb_rate_m_s {climb_rate_m_s:g} exceeds the limit ({which})")
        a_c = v * v / radius_m
        if a_c >= leg.acc_xy_m_s2:
            raise TrajectoryError(f"circle: the centripetal acceleration v²/r = {v:g}²/{radius_m:g} = {a_c:.3f} "
                                  f"m/s² is not below the horizontal acceleration limit {leg.acc_xy_m_s2:g} m/s²: fly "
                                  "slower or on a larger radius")
        heading = yaw_choice(yaw, yaw_ned_rad, yaw_enu_rad)
        if heading == "velocity" and v / radius_m > lim.max_yaw_rate_rad_s:
            raise TrajectoryError(f"circle: the tangent heading turns at v/r = {v / radius_m:.3f} rad/s, above the "
                                  f"yaw rate limit {lim.max_yaw_rate_rad_s:g} rad/s (limits.max_yaw_rate_rad_s): fly "
                                  "slower, on a larger radius, or with a fixed yaw")
        kz = climb_rate_m_s / v
        # Tangential acceleration: the rest of the horizontal budget (so √(s̈² + (ṡ²/r)²) stays within it),
        # the vertical limits on κ s̈, and with the tangent heading the yaw acceleration s̈ / r.
        acc_t = math.sqrt(leg.acc_xy_m_s2 ** 2 - a_c * a_c)
        if kz != 0.0:
            acc_t = min(acc_t, min(lim.max_acc_up_m_s2, lim.max_acc_down_m_s2) / abs(kz))
        if heading == "velocity":
            acc_t = min(acc_t, lim.max_yaw_acc_rad_s2 * radius_m)
        if turns is not None:
            if not (math.isfinite(turns) and turns > 0.0):
                raise TrajectoryError(f"circle: turns must be > 0, got {turns!r}")
            length = 2.0 * math.pi * radius_m * turns
        else:
            assert duration_s is not None
            if not (math.isfinite(duration_s) and duration_s > 0.0):
                raise TrajectoryError(f"circle: duration_s must be > 0, got {duration_s!r}")
            ramp = RAMP_ACC_FACTOR * v / acc_t
            length = v * (duration_s - ramp) if duration_s >= 2.0 * ramp else acc_t * duration_s ** 2 / (
                4.0 * RAMP_ACC_FACTOR)
        if start_angle_enu_rad is None:
            if start is not None and math.hypot(start.pos_enu_m[0] - center[0],
                                                start.pos_enu_m[1] - center[1]) > SAME_POSITION_M:
                start_angle_enu_rad = math.atan2(start.pos_enu_m[1] - center[1], start.pos_enu_m[0] - center[0])
            else:
                start_angle_enu_rad = 0.0
        sense = 1 if direction == "counter-clockwise" else -1
        path = CirclePath(center, float(radius_m), float(start_angle_enu_rad), sense, kz, s_curve(length, v, acc_t))
        if lim.geofence_min_enu_m is not None and lim.geofence_max_enu_m is not None:
            _inside(lim, (center[0] - radius_m, center[1] - radius_m, center[2] + min(0.0, kz * length)),
                    "circle: its bounding box")
            _inside(lim, (center[0] + radius_m, center[1] + radius_m, center[2] + max(0.0, kz * length)),
                    "circle: its bounding box")
        yaw_profile: YawProfile
        if heading == "velocity":
            yaw_profile = TangentYaw(path)
        elif heading == "hold":
            if start is None:
                raise TrajectoryError("circle: yaw hold needs start (or give yaw velocity / a fixed heading)")
            yaw_profile = ConstantYaw(start.yaw_rad)
        else:
            assert isinstance(heading, float)
            yaw_profile = ConstantYaw(heading)
        traj = cls([_Part(0.0, path.duration_s, path, yaw_profile)], "circle", lim)._checked()
        return traj.with_lead_in(start, speed_m_s) if start is not None else traj

    @classmethod
    def waypoints(cls, start: Reference, *, speed_m_s: float, points_ned_m: Sequence[Sequence[float]] | None = None,
                  points_enu_m: Sequence[Sequence[float]] | None = None, acc_m_s2: float | None = None,
                  speed_up_m_s: float | None = None, speed_down_m_s: float | None = None,
                  yaw: YawMode | None = None, yaw_ned_rad: float | None = None, yaw_enu_rad: float | None = None,
                  limits: Limits | None = None) -> Trajectory:
        """The minimum-snap path from *start* through every point, at rest at both ends
        (:mod:`offboard.trajectory.minsnap`), its segment times allocated so that speeds and accelerations
        reach their limits (*speed_m_s* horizontal, *acc_m_s2*, the vertical limits, the tilt) and never
        exceed them. A fixed heading is turned to over the whole path; ``yaw="velocity"`` turns on the spot to
        the heading of the first motion, then follows the velocity."""
        lim = limits or Limits.defaults()
        if (points_ned_m is None) == (points_enu_m is None):
            raise TrajectoryError("waypoints: give exactly one of points_ned_m or points_enu_m")
        raw = list(points_ned_m if points_ned_m is not None else points_enu_m)  # type: ignore[arg-type]
        if not raw:
            raise TrajectoryError("waypoints: no points")
        pts = [_point(p, None, f"points[{i}]") if points_ned_m is not None else _point(None, p, f"points[{i}]")
               for i, p in enumerate(raw)]
        for i, p in enumerate(pts):
            _inside(lim, p, f"waypoints: points[{i}]")
        knots = [start.pos_enu_m, *pts]
        for i in range(1, len(knots)):
            if math.dist(knots[i - 1], knots[i]) <= SAME_POSITION_M:
                what = "the start" if i == 1 else f"points[{i - 2}]"
                raise TrajectoryError(f"waypoints: points[{i - 1}] is where {what} is (a path needs distinct "
                                      "consecutive points)")
        leg = _Leg.of(lim, speed_m_s, acc_m_s2, speed_up_m_s, speed_down_m_s)
        times = []
        for i in range(1, len(knots)):
            delta = np.subtract(knots[i], knots[i - 1])
            d = float(np.linalg.norm(delta))
            v, a = leg.along(tuple(float(x) for x in delta / d))  # type: ignore[arg-type]
            ramp = RAMP_ACC_FACTOR * v / a
            times.append(d / v + 0.5 * ramp * ((i == 1) + (i == len(knots) - 1)))
        if not sum(times) <= MAX_DURATION_S:
            raise TrajectoryError(f"waypoints: at {leg.speed_xy_m_s:g} m/s the path would take at least "
                                  f"{sum(times):.6g} s, more than the {MAX_DURATION_S:g} s a trajectory may last")
        alloc = minsnap.allocate(np.array(knots), np.array(times), leg.utilization)
        heading = yaw_choice(yaw, yaw_ned_rad, yaw_enu_rad)
        y0 = start.yaw_rad
        path = alloc.path
        times_s = alloc.times_s
        for _ in range(8):
            if heading == "velocity":
                traj = cls([_Part(0.0, path.duration_s, path, VelocityYaw(path, None, y0))], "waypoints", lim)
            elif heading == "hold":
                traj = cls([_Part(0.0, path.duration_s, path, ConstantYaw(y0))], "waypoints", lim)
            else:
                assert isinstance(heading, float)
                y1 = _toward(y0, heading)
                d = max(path.duration_s, turn_duration_s(y1 - y0, lim))
                traj = cls([_Part(0.0, d, path, TurnYaw(y0, y1, d))], "waypoints", lim)
            peaks = traj.peaks
            # The heading's rate scales like a speed under time scaling, its acceleration like an acceleration.
            k = max(peaks.yaw_rate_rad_s / lim.max_yaw_rate_rad_s, math.sqrt(peaks.yaw_acc_rad_s2 /
                                                                             lim.max_yaw_acc_rad_s2))
            if k <= 1.0:
                break
            times_s = times_s * k * 1.001
            path = minsnap.min_snap(np.array(knots), times_s)
        if heading == "velocity":
            return traj.with_lead_in(Reference(pos_enu_m=start.pos_enu_m, yaw_rad=y0))
        return traj._checked()

    @classmethod
    def from_csv(cls, path: str | Path, *, start: Reference | None = None,
                 yaw: Literal["hold", "velocity", "file"] | None = None, yaw_ned_rad: float | None = None,
                 yaw_enu_rad: float | None = None, lead_in_speed_m_s: float | None = None,
                 limits: Limits | None = None) -> Trajectory:
        """The trajectory of a CSV file (:mod:`offboard.trajectory.csvfile`: columns, frames, interpolation),
        checked against the limits row by row. Yaw: ``"file"`` (its ``yaw_rad`` column; the default when it
        has one, else ``"hold"``), ``"velocity"``, ``"hold"`` (needs *start*) or a fixed heading. Given
        *start*, it is entered from there with a lead-in (:meth:`with_lead_in`) at *lead_in_speed_m_s*
        (default: the file's own peak horizontal speed, at least 0.5 m/s)."""
        lim = limits or Limits.defaults()
        data = read_csv(path)
        check_csv(data, lim)
        return cls.from_csv_data(data, start=start, yaw=yaw, yaw_ned_rad=yaw_ned_rad, yaw_enu_rad=yaw_enu_rad,
                                 lead_in_speed_m_s=lead_in_speed_m_s, limits=lim)

    @classmethod
    def from_csv_data(cls, data: CsvPath, *, start: Reference | None = None,
                      yaw: Literal["hold", "velocity", "file"] | None = None, yaw_ned_rad: float | None = None,
                      yaw_enu_rad: float | None = None, lead_in_speed_m_s: float | None = None,
                      limits: Limits | None = None) -> Trajectory:
        """:meth:`from_csv` on a file already read and checked (:func:`~offboard.trajectory.csvfile.read_csv`,
        :func:`~offboard.trajectory.csvfile.check_csv` with the same limits)."""
        lim = limits or Limits.defaults()
        if yaw is None and yaw_ned_rad is None and yaw_enu_rad is None:
            yaw = "file" if data.yaw is not None else "hold"
        heading = yaw_choice(yaw, yaw_ned_rad, yaw_enu_rad, ("hold", "velocity", "file"))
        profile: YawProfile
        if heading == "file":
            if data.yaw is None:
                raise TrajectoryError(f"{data.file}: yaw file: the file has no yaw_rad column")
            profile = SplineYaw(data.yaw)
        elif heading == "velocity":
            profile = VelocityYaw(data.path, None, start.yaw_rad if start is not None else 0.0)
        elif heading == "hold":
            if start is None:
                raise TrajectoryError(f"{data.file}: yaw hold needs start (or give yaw velocity / file / a heading)")
            profile = ConstantYaw(start.yaw_rad)
        else:
            assert isinstance(heading, float)
            profile = ConstantYaw(heading)
        traj = cls([_Part(0.0, data.duration_s, data.path, profile)], "trajectory", lim, data)._checked()
        if start is None:
            return traj
        speed = lead_in_speed_m_s or max(traj.peaks.speed_xy_m_s, 0.5)
        return traj.with_lead_in(start, speed)


def _inside(limits: Limits, p: Vec3, what: str) -> None:
    if not limits.inside(p):
        raise TrajectoryError(f"{what} {tuple(round(x, 3) for x in p)} (ENU) is outside the geofence "
                              f"{limits.geofence_min_enu_m} .. {limits.geofence_max_enu_m} (ENU)")
