"""From a reference to SET_POSITION_TARGET_LOCAL_NED (84), with the last line of defence: the autopilot's
own position control (``controller.variant: autopilot``) flies it.

What is sent is what MAVSDK's ``Offboard.set_position_velocity_acceleration_ned`` sends
(``offboard_impl.cpp``, ``send_position_velocity_acceleration_ned``): MAV_FRAME_LOCAL_NED, type_mask
``YAW_RATE_IGNORE`` (2048: position, velocity, acceleration and yaw used), the yaw rate 0. Both autopilots
take it whole: PX4 (``mavlink_receiver.cpp``, ``handle_message_set_position_target_local_ned``) publishes
position, velocity and acceleration as one trajectory setpoint (the acceleration a feed-forward of its
velocity PID) while in OFFBOARD; ArduCopter (``GCS_MAVLink_Copter.cpp``) calls
``ModeGuided::set_destination_posvelaccel`` in GUIDED (``posvelaccel_control_run``). MAV_FRAME_LOCAL_NED is
the frame of LOCAL_POSITION_NED (the same origin as the telemetry the reference is made from), so the
reference's ENU position, velocity and acceleration and its ENU heading go out through
:mod:`offboard.frames`: ``enu_to_ned``, ``heading_enu_to_ned`` (wrapped to (−π, π]).

The idle target (before offboard control, whenever there is nothing else to send): a zero velocity with
the position, acceleration and yaw ignored (MAVSDK's ``set_velocity_ned`` form) — it keeps PX4's
offboard stream alive and asks for nothing: on the ground PX4 does not take off on it.

Nothing non-finite, outside the geofence or past what a reference may ask for (``daemon.limits``: the
speeds and accelerations of :class:`~offboard.trajectory.limits.Limits`, the same check a live reference
stream's targets get) ever leaves: :func:`position_target` raises
:class:`~offboard.daemon.setpoint.UnsafeSetpoint` and the daemon stops instead of sending.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard import frames
from offboard.control.types import ZERO3, Reference, Vec3
from offboard.daemon.reference_stream import ACC_IGNORE, POS_IGNORE, YAW_IGNORE, YAW_RATE_IGNORE, over_limits
from offboard.daemon.setpoint import UnsafeSetpoint
from offboard.trajectory.limits import Limits

MAV_FRAME_LOCAL_NED = 1
#: MAVSDK's position-velocity-acceleration setpoint: everything used but the yaw rate.
PVA_TYPE_MASK = YAW_RATE_IGNORE
#: A zero velocity only (position, acceleration, yaw and yaw rate ignored).
IDLE_TYPE_MASK = POS_IGNORE | ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """One SET_POSITION_TARGET_LOCAL_NED as sent (NED, MAV_FRAME_LOCAL_NED; ignored fields are 0)."""

    type_mask: int
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3
    yaw_ned_rad: float
    yaw_rate_ned_rad_s: float = 0.0
    coordinate_frame: int = MAV_FRAME_LOCAL_NED


IDLE = PositionTarget(IDLE_TYPE_MASK, ZERO3, ZERO3, ZERO3, 0.0)


def position_target(ref: Reference, limits: Limits) -> PositionTarget:
    """The target sent for *ref* (ENU); :class:`UnsafeSetpoint` if it must not be sent."""
    values = (*ref.pos_enu_m, *ref.vel_enu_m_s, *ref.acc_enu_m_s2, ref.yaw_rad)
    if not all(math.isfinite(v) for v in values):
        raise UnsafeSetpoint(f"non-finite position target {values!r}")
    if not limits.inside(ref.pos_enu_m):
        raise UnsafeSetpoint(f"position target {tuple(round(v, 2) for v in ref.pos_enu_m)} (ENU) outside the "
                             "geofence")
    if over_limits(ref.vel_enu_m_s, ref.acc_enu_m_s2, limits):
        raise UnsafeSetpoint(f"position target velocity {ref.vel_enu_m_s!r} / acceleration {ref.acc_enu_m_s2!r} "
                             "(ENU) past daemon.limits")
    return PositionTarget(PVA_TYPE_MASK, frames.enu_to_ned(ref.pos_enu_m), frames.enu_to_ned(ref.vel_enu_m_s),
                          frames.enu_to_ned(ref.acc_enu_m_s2), frames.wrap_pi(frames.heading_enu_to_ned(ref.yaw_rad)))


def encode(mav: object, sp: PositionTarget, target_system: int, target_component: int, time_boot_ms: int) -> object:
    """The pymavlink SET_POSITION_TARGET_LOCAL_NED message for *sp*."""
    return mav.set_position_target_local_ned_encode(  # type: ignore[attr-defined]
        time_boot_ms & 0xFFFFFFFF, target_system, target_component, sp.coordinate_frame, sp.type_mask,
        *sp.pos_ned_m, *sp.vel_ned_m_s, *sp.acc_ned_m_s2, sp.yaw_ned_rad, sp.yaw_rate_ned_rad_s)


__all__ = ["IDLE", "IDLE_TYPE_MASK", "MAV_FRAME_LOCAL_NED", "PVA_TYPE_MASK", "PositionTarget", "encode",
           "position_target"]
