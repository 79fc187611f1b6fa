"""Every frame conversion of the project, in one place.

Conventions:

* **NED / FRD** on the MAVLink wire (PX4, ArduPilot): world x north, y east, z down; body x
  forward, y right, z down. Attitude q = (w, x, y, z) rotates FRD vectors into NED.
* **ENU / FLU** inside the control law (the paper's z-up frame, ROS REP-103): world x east, y north,
  z up; body x forward, y left, z up.

Both world changes are proper rotations: ENU = T · NED with T = [[0,1,0],[1,0,0],[0,0,−1]], and
FLU = D · FRD with D = diag(1, −1, −1). Hence R_enu_flu = T R_ned_frd D, and for ZYX Euler angles

    roll_flu = roll_frd,   pitch_flu = −pitch_frd,   yaw_enu = π/2 − yaw_ned  (wrapped)

Body rates: (p, q, r)_FLU = (p, −q, −r)_FRD. Quaternions: q_enu_flu = q_T ⊗ q_ned_frd ⊗ q_D.

Kinematics that hold in any right-handed world/body pair (ZYX Euler angles of the body in the world):
Euler-angle rates ↔ body rates (:func:`euler_rates_to_body_rates`, :func:`body_rates_to_euler_rates`).
This module imports nothing from the rest of the project, so every layer (control core, daemon, mock,
replay) can use it.

Logged units (ArduPilot's DataFlash names them per field in FMTU/UNIT/MULT messages) are turned into
SI by :func:`unit_scale`; geodetic positions into a local NED offset by :func:`geodetic_to_ned`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import numpy as np

Vec3 = tuple[float, float, float]
#: A float, or an array of them (numpy's arithmetic is the same).
_F = TypeVar("_F", float, "np.ndarray")
Quat = tuple[float, float, float, float]  # (w, x, y, z)

_SQRT_HALF = math.sqrt(0.5)
#: |cos(pitch)| is kept at least this far from 0 in the Euler-rate map (singular at pitch ±90°).
_MIN_COS = 1e-9
#: T = Rz(π/2)·Rx(π): NED → ENU.  D = Rx(π): FRD → FLU.
_Q_T: Quat = (0.0, _SQRT_HALF, _SQRT_HALF, 0.0)
_Q_D: Quat = (0.0, 1.0, 0.0, 0.0)


def ned_to_enu(v: Vec3) -> Vec3:
    """A world vector (position, velocity, acceleration, force) NED → ENU."""
    return (v[1], v[0], -v[2])


def enu_to_ned(v: Vec3) -> Vec3:
    return (v[1], v[0], -v[2])


def heading_ned_to_enu(yaw_ned_rad: _F) -> _F:
    """A heading from north, clockwise (NED yaw, MAVSDK's) → from east, counter-clockwise (ENU yaw), rad:
    π/2 − ψ_NED, not wrapped, so a continuous (unwrapped) heading stays continuous; works on arrays too.
    The same map takes ENU back to NED (it is its own inverse)."""
    return math.pi / 2 - yaw_ned_rad


heading_enu_to_ned = heading_ned_to_enu


def frd_to_flu(v: Vec3) -> Vec3:
    """A body vector (rates, forces, torques) FRD → FLU."""
    return (v[0], -v[1], -v[2])


flu_to_frd = frd_to_flu


def euler_ned_frd_to_enu_flu(roll: float, pitch: float, yaw: float) -> Vec3:
    """ZYX Euler angles of FRD-in-NED → ZYX Euler angles of FLU-in-ENU (rad)."""
    return (roll, -pitch, wrap_pi(math.pi / 2 - yaw))


def euler_enu_flu_to_ned_frd(roll: float, pitch: float, yaw: float) -> Vec3:
    return (roll, -pitch, wrap_pi(math.pi / 2 - yaw))


def quat_mul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_normalize(q: Quat) -> Quat:
    n = math.sqrt(sum(c * c for c in q))
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"quaternion cannot be normalized: {q!r}")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_from_euler(roll: float, pitch: float, yaw: float) -> Quat:
    """ZYX Euler (rad) → unit quaternion (w, x, y, z), R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler_from_quat(q: Quat) -> Vec3:
    """Unit quaternion (w, x, y, z) → ZYX Euler (roll, pitch, yaw), rad; pitch clamped at ±π/2."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_ned_frd_to_enu_flu(q: Quat) -> Quat:
    """Attitude quaternion FRD→NED into FLU→ENU (q_T ⊗ q ⊗ q_D)."""
    return quat_mul(quat_mul(_Q_T, q), _Q_D)


def quat_enu_flu_to_ned_frd(q: Quat) -> Quat:
    """Inverse of :func:`quat_ned_frd_to_enu_flu` (T and D are their own inverses as rotations)."""
    t_inv = (_Q_T[0], -_Q_T[1], -_Q_T[2], -_Q_T[3])
    d_inv = (_Q_D[0], -_Q_D[1], -_Q_D[2], -_Q_D[3])
    return quat_mul(quat_mul(t_inv, q), d_inv)


def rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate vector *v* by unit quaternion *q* (body → world for an attitude quaternion)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 q_vec × v ; v' = v + w t + q_vec × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to (−π, π]."""
    wrapped = math.remainder(angle_rad, math.tau)  # in [−π, π]
    return math.pi if wrapped == -math.pi else wrapped


def euler_rates_to_body_rates(roll_rad: float, pitch_rad: float, roll_rate: float, pitch_rate: float,
                              yaw_rate: float) -> Vec3:
    """ZYX Euler-angle rates → body rates (p, q, r) in the same body frame (ndo-sbc.md §7), rad/s."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    return (roll_rate - sp * yaw_rate,
            cr * pitch_rate + sr * cp * yaw_rate,
            -sr * pitch_rate + cr * cp * yaw_rate)


def body_rates_to_euler_rates(roll_rad: float, pitch_rad: float, p: float, q: float, r: float) -> Vec3:
    """Body rates (p, q, r) → ZYX Euler-angle rates, rad/s; singular at pitch ±90° (guarded)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp = math.cos(pitch_rad)
    cp = math.copysign(max(abs(cp), _MIN_COS), cp)
    tp = math.sin(pitch_rad) / cp
    return (p + sr * tp * q + cr * tp * r,
            cr * q - sr * r,
            (sr * q + cr * r) / cp)
# -- logged units ------------------------------------------------------------------------------
#: Base units as ArduPilot's logs name them (``log_Units`` in AP_Logger/LogStructure.h, as pymavlink's
#: DFReader reports them), with the factor to the SI unit of the same quantity.
_BASE_UNITS: dict[str, tuple[float, str]] = {
    "rad": (1.0, "rad"), "deg": (math.pi / 180.0, "rad"), "degheading": (math.pi / 180.0, "rad"),
    "rad/s": (1.0, "rad/s"), "deg/s": (math.pi / 180.0, "rad/s"),
    "rad/s/s": (1.0, "rad/s/s"), "deg/s/s": (math.pi / 180.0, "rad/s/s"),
    "m": (1.0, "m"), "m/s": (1.0, "m/s"), "m/s/s": (1.0, "m/s/s"), "s": (1.0, "s"), "us": (1e-6, "s"),
}
#: The prefixes DFReader puts in front of a unit for a FMTU multiplier (``MULT_TO_PREFIX``).
_PREFIXES = {"d": 1e-1, "c": 1e-2, "m": 1e-3, "µ": 1e-6, "n": 1e-9}


def unit_scale(unit: str, si: str) -> float:
    """Factor turning a value logged in *unit* (e.g. ``deg``, ``cm/s``, ``degheading``) into *si*
    (``rad``, ``m``, ``m/s``, ``rad/s``, ``m/s/s``, ``s``); a ``ValueError`` names a unit that is unknown
    or measures another quantity. A whole name is looked up first (``m/s`` is metres per second,
    not a prefix), then a one-letter prefix (``cm`` = 0.01 m, ``mm/s`` = 0.001 m/s)."""
    u = unit.strip()
    base = _BASE_UNITS.get(u)
    factor = 1.0
    if base is None and len(u) > 1 and u[0] in _PREFIXES:
        base = _BASE_UNITS.get(u[1:])
        factor = _PREFIXES[u[0]]
    if base is None:
        raise ValueError(f"unknown unit {unit!r}")
    if base[1] != si:
        raise ValueError(f"unit {unit!r} is not a unit of {si}")
    return factor * base[0]


# -- geodetic → local --------------------------------------------------------------------------
#: Metres per degree of latitude (and of longitude at the equator): ArduPilot's
#: ``LOCATION_SCALING_FACTOR`` (1e-7 deg → 0.011131884502145034 m, Earth radius 6378100 m).
M_PER_DEG = 6378100.0 * math.pi / 180.0


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float,
                    lat0_deg: float, lon0_deg: float, alt0_m: float) -> Vec3:
    """Position (lat, lon in degrees, altitude in m, up) relative to an origin, as a NED offset in m.

    The flat-earth approximation ArduPilot itself uses (``Location::get_distance_NED``): north =
    Δlat · M_PER_DEG, east = Δlon · M_PER_DEG · cos(mean latitude), down = −Δalt; exact to well under
    a millimetre over the few hundred metres of a flight (the error grows with the distance squared).
    """
    lon_scale = max(math.cos(math.radians(0.5 * (lat_deg + lat0_deg))), 0.01)
    dlon = (lon_deg - lon0_deg + 180.0) % 360.0 - 180.0
    return ((lat_deg - lat0_deg) * M_PER_DEG, dlon * M_PER_DEG * lon_scale, -(alt_m - alt0_m))
