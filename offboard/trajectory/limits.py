"""What a trajectory may ask of the vehicle, and the check of a planned one against it.

:class:`MotionLimits` is the ``daemon.limits`` block of ``config/daemon/defaults.yaml`` (speeds,
accelerations, yaw rate and acceleration, named after the PX4 parameters they mirror);
:class:`Limits` adds the tilt limit (``controller.limits.max_tilt_rad``) and the geofence box
(``daemon.geofence``, ENU) — everything the planners and checks of :mod:`offboard.trajectory` use.

Horizontal means the x, y plane (|(vx, vy)|, |(ax, ay)|), vertical the z axis (ENU, up positive).
The tilt bound on the horizontal acceleration: a thrust tilted by θ from vertical that also holds the
vertical acceleration a_z gives at most |a_xy| = (g + a_z) tan θ — g tan(max_tilt) in level flight,
less while accelerating down.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from offboard.conf import bounds

Vec3 = tuple[float, float, float]
#: Standard gravity, m/s² (a vehicle's own value comes with Limits.from_settings).
G0_M_S2 = 9.80665
#: Relative slack of every limit check (float rounding of a plan made exactly at its limit).
CHECK_TOLERANCE = 1e-6


class TrajectoryError(ValueError):
    """A trajectory that cannot be built or would break a limit; the message names what and where."""


@dataclass(frozen=True)
class MotionLimits:
    """The ``daemon.limits`` block: what references may ask for (PX4 names the same limits)."""

    #: Horizontal speed, m/s (PX4 MPC_XY_CRUISE).
    max_speed_xy_m_s: float = field(metadata=bounds(gt=0))
    #: Climb and descent speed, m/s (MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN).
    max_speed_up_m_s: float = field(metadata=bounds(gt=0))
    max_speed_down_m_s: float = field(metadata=bounds(gt=0))
    #: Horizontal acceleration, m/s² (MPC_ACC_HOR); the tilt limit may bound it further.
    max_acc_xy_m_s2: float = field(metadata=bounds(gt=0))
    #: Vertical acceleration up and down, m/s² (MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX).
    max_acc_up_m_s2: float = field(metadata=bounds(gt=0))
    max_acc_down_m_s2: float = field(metadata=bounds(gt=0))
    #: Yaw rate and acceleration of a reference heading, rad/s, rad/s² (MPC_YAWRAUTO_MAX, MPC_YAWRAUTO_ACC).
    max_yaw_rate_rad_s: float = field(metadata=bounds(gt=0))
    max_yaw_acc_rad_s2: float = field(metadata=bounds(gt=0))


@dataclass(frozen=True)
class Limits(MotionLimits):
    """:class:`MotionLimits` plus the tilt limit and the geofence (ENU box, m; None: no fence)."""

    #: The thrust's largest tilt from vertical, rad (the controller's controller.limits.max_tilt_rad).
    max_tilt_rad: float = field(metadata=bounds(gt=0, lt=math.pi / 2))
    geofence_min_enu_m: Vec3 | None = None
    geofence_max_enu_m: Vec3 | None = None
    gravity_m_s2: float = field(default=G0_M_S2, metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        values = [getattr(self, f) for f in ("max_speed_xy_m_s", "max_speed_up_m_s", "max_speed_down_m_s",
                                             "max_acc_xy_m_s2", "max_acc_up_m_s2", "max_acc_down_m_s2",
                                             "max_yaw_rate_rad_s", "max_yaw_acc_rad_s2", "gravity_m_s2")]
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"limits must be finite and > 0: {self}")
        if not 0.0 < self.max_tilt_rad < math.pi / 2:
            raise ValueError(f"max_tilt_rad must be in (0, pi/2), got {self.max_tilt_rad}")
        if (self.geofence_min_enu_m is None) != (self.geofence_max_enu_m is None):
            raise ValueError("give both geofence_min_enu_m and geofence_max_enu_m, or neither")
        if self.geofence_min_enu_m is not None and self.geofence_max_enu_m is not None and any(
                lo >= hi for lo, hi in zip(self.geofence_min_enu_m, self.geofence_max_enu_m)):
            raise ValueError("every geofence_min_enu_m must be below geofence_max_enu_m")

    @property
    def tilt_acc_m_s2(self) -> float:
        """g tan(max_tilt): the horizontal acceleration a level thrust at the tilt limit gives, m/s²."""
        return self.gravity_m_s2 * math.tan(self.max_tilt_rad)

    @property
    def acc_xy_m_s2(self) -> float:
        """The horizontal acceleration a plan may use in level flight: min(max_acc_xy, g tan max_tilt)."""
        return min(self.max_acc_xy_m_s2, self.tilt_acc_m_s2)

    def inside(self, p: Vec3) -> bool:
        lo, hi = self.geofence_min_enu_m, self.geofence_max_enu_m
        return lo is None or hi is None or all(a <= x <= b for a, x, b in zip(lo, p, hi))

    @classmethod
    def from_settings(cls, settings: Any) -> Limits:
        """From daemon settings (:class:`offboard.daemon.config.DaemonSettings`): ``daemon.limits`` (the
        defaults' for settings recorded before the block existed), ``daemon.geofence``,
        ``controller.limits.max_tilt_rad``, the vehicle's gravity."""
        d = settings.daemon
        motion = d.limits if d.limits is not None else _default_limits()
        return cls(**{f: getattr(motion, f) for f in MotionLimits.__dataclass_fields__},
                   max_tilt_rad=settings.controller.limits.max_tilt_rad,
                   geofence_min_enu_m=tuple(d.geofence.min_enu_m), geofence_max_enu_m=tuple(d.geofence.max_enu_m),
                   gravity_m_s2=settings.controller.model.gravity_m_s2)

    @classmethod
    def defaults(cls) -> Limits:
        """The daemon's defaults (``config/daemon/defaults.yaml``), loaded once."""
        return _default_limits()


@functools.cache
def _default_limits() -> Limits:
    from offboard.daemon.config import load_daemon_settings  # the configuration, loaded only when needed

    return Limits.from_settings(load_daemon_settings())


@dataclass(frozen=True)
class Peaks:
    """The extremes of a sampled trajectory (ENU; speeds m/s, accelerations m/s², yaw rad/s, rad/s²)."""

    speed_m_s: float
    acc_m_s2: float
    speed_xy_m_s: float
    speed_up_m_s: float
    speed_down_m_s: float
    acc_xy_m_s2: float
    acc_up_m_s2: float
    acc_down_m_s2: float
    #: max |a_xy| / ((g + a_z) tan max_tilt): above 1 the thrust would have to tilt past the limit.
    tilt_ratio: float
    yaw_rate_rad_s: float
    yaw_acc_rad_s2: float
    min_enu_m: Vec3
    max_enu_m: Vec3


@dataclass(frozen=True)
class Violation:
    """The first sample that breaks a limit: what (a :class:`Peaks` field or ``geofence``), the value, the
    limit, the sample's time and, for the geofence, the ENU axis (0, 1, 2)."""

    quantity: str
    value: float
    limit: float
    tau_s: float
    axis: int | None = None

    def describe(self) -> str:
        if self.quantity == "geofence":
            return (f"leaves the geofence on ENU {'xyz'[self.axis or 0]} ({self.value:.3f} m, fence "
                    f"{'min' if self.value < self.limit else 'max'} {self.limit:g} m) at τ = {self.tau_s:.3f} s")
        return (f"{QUANTITY_TEXT[self.quantity]} {self.value:.4g} exceeds the limit {self.limit:.4g}"
                f"{LIMIT_NAMES.get(self.quantity, '')} at τ = {self.tau_s:.3f} s")


QUANTITY_TEXT = {
    "speed_xy_m_s": "horizontal speed (m/s)", "speed_up_m_s": "climb speed (m/s)",
    "speed_down_m_s": "descent speed (m/s)", "acc_xy_m_s2": "horizontal acceleration (m/s²)",
    "acc_up_m_s2": "upward acceleration (m/s²)", "acc_down_m_s2": "downward acceleration (m/s²)",
    "tilt_ratio": "horizontal acceleration over (g + a_z) tan(max_tilt)",
    "yaw_rate_rad_s": "yaw rate (rad/s)", "yaw_acc_rad_s2": "yaw acceleration (rad/s²)",
}
LIMIT_NAMES = {
    "speed_xy_m_s": " (limits.max_speed_xy_m_s)", "speed_up_m_s": " (limits.max_speed_up_m_s)",
    "speed_down_m_s": " (limits.max_speed_down_m_s)", "acc_xy_m_s2": " (limits.max_acc_xy_m_s2)",
    "acc_up_m_s2": " (limits.max_acc_up_m_s2)", "acc_down_m_s2": " (limits.max_acc_down_m_s2)",
    "tilt_ratio": " (the tilt limit)", "yaw_rate_rad_s": " (limits.max_yaw_rate_rad_s)",
    "yaw_acc_rad_s2": " (limits.max_yaw_acc_rad_s2)",
}


def sample_arrays(tau: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, yaw_rate: np.ndarray,
                  yaw_acc: np.ndarray, limits: Limits) -> tuple[Peaks, Violation | None]:
    """Peaks of samples (*pos*, *vel*, *acc*: shape (3, n), ENU) at times *tau*, and the first sample that
    breaks *limits* (None: none does)."""
    vxy = np.hypot(vel[0], vel[1])
    axy = np.hypot(acc[0], acc[1])
    room = (limits.gravity_m_s2 + acc[2]) * math.tan(limits.max_tilt_rad)
    tilt = np.where(room > 0.0, axy / np.maximum(room, 1e-12), np.where(axy > 0.0, np.inf, 0.0))
    series = {
        "speed_xy_m_s": (vxy, limits.max_speed_xy_m_s), "speed_up_m_s": (vel[2], limits.max_speed_up_m_s),
        "speed_down_m_s": (-vel[2], limits.max_speed_down_m_s), "acc_xy_m_s2": (axy, limits.max_acc_xy_m_s2),
        "acc_up_m_s2": (acc[2], limits.max_acc_up_m_s2), "acc_down_m_s2": (-acc[2], limits.max_acc_down_m_s2),
        "tilt_ratio": (tilt, 1.0), "yaw_rate_rad_s": (np.abs(yaw_rate), limits.max_yaw_rate_rad_s),
        "yaw_acc_rad_s2": (np.abs(yaw_acc), limits.max_yaw_acc_rad_s2),
    }
    first: Violation | None = None
    for name, (x, lim) in series.items():
        bad = np.nonzero(x > lim * (1.0 + CHECK_TOLERANCE) + 1e-9)[0]
        if len(bad) and (first is None or tau[bad[0]] < first.tau_s):
            first = Violation(name, float(x[bad[0]]), lim, float(tau[bad[0]]))
    if limits.geofence_min_enu_m is not None and limits.geofence_max_enu_m is not None:
        for axis in range(3):
            lo, hi = limits.geofence_min_enu_m[axis], limits.geofence_max_enu_m[axis]
            bad = np.nonzero((pos[axis] < lo - 1e-9) | (pos[axis] > hi + 1e-9))[0]
            if len(bad) and (first is None or tau[bad[0]] < first.tau_s):
                x = float(pos[axis][bad[0]])
                first = Violation("geofence", x, lo if x < lo else hi, float(tau[bad[0]]), axis)
    peaks = Peaks(
        speed_m_s=float(np.max(np.linalg.norm(vel, axis=0))), acc_m_s2=float(np.max(np.linalg.norm(acc, axis=0))),
        speed_xy_m_s=float(np.max(vxy)), speed_up_m_s=float(max(np.max(vel[2]), 0.0)),
        speed_down_m_s=float(max(np.max(-vel[2]), 0.0)), acc_xy_m_s2=float(np.max(axy)),
        acc_up_m_s2=float(max(np.max(acc[2]), 0.0)), acc_down_m_s2=float(max(np.max(-acc[2]), 0.0)),
        tilt_ratio=float(np.max(tilt)), yaw_rate_rad_s=float(np.max(np.abs(yaw_rate))),
        yaw_acc_rad_s2=float(np.max(np.abs(yaw_acc))),
        min_enu_m=(float(np.min(pos[0])), float(np.min(pos[1])), float(np.min(pos[2]))),
        max_enu_m=(float(np.max(pos[0])), float(np.max(pos[1])), float(np.max(pos[2]))))
    return peaks, first
