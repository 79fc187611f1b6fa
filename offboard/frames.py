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
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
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
