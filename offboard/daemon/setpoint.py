"""From a controller output to SET_ATTITUDE_TARGET (82), with the last line of defence.

type_mask 128 (ATTITUDE_IGNORE): body rates FRD rad/s + normalized thrust 0..1, the rate-control
form both PX4 (`mavlink_receiver.cpp`) and ArduPilot (`GCS_MAVLink_Copter.cpp`, GUID_OPTIONS bit 3)
accept. q is sent as the identity (ignored with bit 128; ArduPilot rejects non-unit quaternions
otherwise). The law's body rates are FLU; FRD = (p, −q, −r).

Nothing non-finite or out of range ever leaves: :func:`rate_setpoint` raises
:class:`UnsafeSetpoint`, and the daemon fails safe instead of sending.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard import frames
from offboard.control.types import ControlOutput, Vec3

ATTITUDE_IGNORE = 128
IDENTITY_Q = (1.0, 0.0, 0.0, 0.0)


class UnsafeSetpoint(ValueError):
    """A setpoint that must not be sent (non-finite, or outside the configured limits)."""


@dataclass(frozen=True, slots=True)
class RateSetpoint:
    thrust_norm: float
    body_rates_frd_rad_s: Vec3


def rate_setpoint(out: ControlOutput, max_rates_rad_s: Vec3, undo_angle_boost_at: Vec3 | None = None) -> RateSetpoint:
    """The setpoint sent for *out*. *undo_angle_boost_at*: the attitude (roll, pitch, yaw) rad at which
    ArduCopter will boost the thrust — sent times :func:`angle_boost_scale` of it; None: as the law gave it."""
    rates = frames.flu_to_frd(out.body_rates_flu_rad_s)
    thrust = out.thrust_norm
    if undo_angle_boost_at is not None:
        thrust *= angle_boost_scale(undo_angle_boost_at)
    values = (thrust, *rates)
    # One isfinite on the sum first (NaN or ±inf anywhere makes it non-finite), then each value.
    if not math.isfinite(values[0] + values[1] + values[2] + values[3]) \
            and not all(math.isfinite(v) for v in values):
        raise UnsafeSetpoint(f"non-finite setpoint {values!r}")
    if not 0.0 <= thrust <= 1.0:
        raise UnsafeSetpoint(f"thrust {thrust} outside [0, 1]")
    for r, limit in zip(rates, max_rates_rad_s):
        if abs(r) > limit * (1 + 1e-9):
            raise UnsafeSetpoint(f"body rate {r:.3f} rad/s beyond the limit {limit:.3f}")
    return RateSetpoint(thrust, rates)


def angle_boost_scale(euler_rad: Vec3) -> float:
    """What to multiply a thrust setpoint by so that ArduCopter, which boosts it by 1/cos tilt in GUIDED
    (``AC_AttitudeControl_Multi::get_throttle_boosted``: cos tilt clamped at 0.1), delivers it: cos φ cos θ of the
    attitude (its attitude target tracks it), held above 0.1 as ArduCopter holds the boost below 10."""
    return max(math.cos(euler_rad[0]) * math.cos(euler_rad[1]), 0.1)


IDLE = RateSetpoint(0.0, (0.0, 0.0, 0.0))


def encode(mav: object, sp: RateSetpoint, target_system: int, target_component: int, time_boot_ms: int) -> object:
    """The pymavlink SET_ATTITUDE_TARGET message for *sp*."""
    p, q, r = sp.body_rates_frd_rad_s
    return mav.set_attitude_target_encode(  # type: ignore[attr-defined]
        time_boot_ms & 0xFFFFFFFF, target_system, target_component, ATTITUDE_IGNORE, IDENTITY_Q, p, q, r,
        sp.thrust_norm)
