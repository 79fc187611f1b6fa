"""Paper eq. 2: virtual inputs (ux, uy) ↔ desired roll/pitch, and the tilt limit.

(ux, uy) are the horizontal components of the unit thrust direction R e3 (ENU/FLU, ZYX Euler):

    ux = cφ sθ cψ + sφ sψ,   uy = cφ sθ sψ − sφ cψ
    φd = arcsin(ux sψ − uy cψ),   θd = arcsin((ux cψ + uy sψ) / cos φd)

Since ux² + uy² = sin²(tilt), limiting ‖(ux, uy)‖ to sin(tilt_max) bounds the tilt exactly.
The arcsin arguments are clamped to [−1, 1] and cos φd kept away from 0, so no input gives NaN.
"""

from __future__ import annotations

import math

_MIN_COS = 1e-9


def virtual_inputs(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float]:
    """(ux, uy) realized by an attitude (paper eq. 2, forward)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    sp = math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return cr * sp * cy + sr * sy, cr * sp * sy - sr * cy


def _clamp1(x: float) -> float:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


def desired_angles(ux: float, uy: float, yaw_rad: float) -> tuple[float, float]:
    """(φd, θd) realizing (ux, uy) at yaw ψ (paper eq. 2, inverse), domain-guarded."""
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    roll = math.asin(_clamp1(ux * sy - uy * cy))
    cos_roll = max(math.cos(roll), _MIN_COS)
    pitch = math.asin(_clamp1((ux * cy + uy * sy) / cos_roll))
    return roll, pitch


def limit_tilt(ux: float, uy: float, max_tilt_rad: float) -> tuple[float, float, bool]:
    """Scale (ux, uy) so that the tilt stays ≤ max_tilt_rad; returns (ux, uy, limited)."""
    norm = math.hypot(ux, uy)
    cap = math.sin(max_tilt_rad)
    if norm <= cap:
        return ux, uy, False
    scale = cap / norm
    return ux * scale, uy * scale, True
