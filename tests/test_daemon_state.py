"""State assembly from MAVLink (NED/FRD) into the law's frame (ENU/FLU), against known poses."""

from __future__ import annotations

import math

import pytest

from offboard import frames
from offboard.daemon.autopilot import mode_name, set_mode_params
from offboard.daemon.state import StateAssembler
from offboard.frames import body_rates_to_euler_rates
from offboard.mavlink.codec import MavCodec

TX = MavCodec(1, 1)
M = TX.mav


def _att(t_ms, roll, pitch, yaw, p=0.0, q=0.0, r=0.0):
    return M.attitude_encode(t_ms, roll, pitch, yaw, p, q, r)


def _pos(t_ms, x, y, z, vx=0.0, vy=0.0, vz=0.0):
    return M.local_position_ned_encode(t_ms, x, y, z, vx, vy, vz)


def test_known_pose_ned_to_enu() -> None:
    a = StateAssembler("px4")
    assert a.state() is None
    a.update(_att(1000, 0.1, 0.2, 0.0, 0.1, 0.2, 0.3), 5.0)
    a.update(_pos(1000, 1.0, 2.0, -3.0, 0.5, 0.0, -1.0), 5.0)
    st = a.state()
    assert st is not None
    # 1 m north, 2 m east, 3 m up → ENU (2, 1, 3); moving north 0.5 m/s and up 1 m/s.
    assert st.pos_enu_m == (2.0, 1.0, 3.0)
    assert st.vel_enu_m_s == (0.0, 0.5, 1.0)
    # Facing north (NED yaw 0) is ENU yaw +90°; FLU pitch is the opposite sign of FRD pitch.
    assert st.euler_rad == pytest.approx((0.1, -0.2, math.pi / 2))
    expected = body_rates_to_euler_rates(0.1, -0.2, 0.1, -0.2, -0.3)
    assert st.euler_rate_rad_s == pytest.approx(expected)
    assert a.state_time_s == 1.0 and a.vehicle_time_s == 1.0


def test_attitude_quaternion_agrees_with_attitude() -> None:
    a, b = StateAssembler(), StateAssembler()
    roll, pitch, yaw = 0.3, -0.2, 2.5
    q = frames.quat_from_euler(roll, pitch, yaw)
    a.update(_att(10, roll, pitch, yaw), 0.0)
    b.update(M.attitude_quaternion_encode(10, *q, 0.0, 0.0, 0.0), 0.0)
    for s in (a, b):
        s.update(_pos(10, 0, 0, 0), 0.0)
    assert a.state().euler_rad == pytest.approx(b.state().euler_rad, abs=1e-6)


def test_odometry_body_velocity_is_rotated() -> None:
    a = StateAssembler()
    q = frames.quat_from_euler(0.0, 0.0, math.pi / 2)  # facing east
    odo = M.odometry_encode(2_000_000, 1, 12, 1.0, 2.0, -3.0, list(q), 1.0, 0.0, 0.0, 0, 0, 0,
                            [math.nan] * 21, [math.nan] * 21, 0, 0, 0)
    a.update(odo, 0.0)
    a.update(_att(2000, 0.0, 0.0, math.pi / 2), 0.0)
    st = a.state()
    # 1 m/s forward while facing east is 1 m/s east: ENU (1, 0, 0).
    assert st.vel_enu_m_s == pytest.approx((1.0, 0.0, 0.0), abs=1e-9)
    assert st.pos_enu_m == pytest.approx((2.0, 1.0, 3.0))


def test_non_finite_is_dropped_and_counted() -> None:
    a = StateAssembler()
    a.update(_att(10, 0.0, 0.0, 0.0), 0.0)
    a.update(_pos(10, 0, 0, -1), 0.0)
    a.update(_att(20, math.nan, 0.0, 0.0), 0.0)
    a.update(_pos(20, 0, math.inf, -1), 0.0)
    assert a.stats.non_finite["ATTITUDE"] == 1 and a.stats.non_finite["LOCAL_POSITION_NED"] == 1
    assert a.state_time_s == 0.01 and all(math.isfinite(v) for v in a.state().pos_enu_m)


def test_reordered_sample_is_ignored_and_reboot_detected() -> None:
    a = StateAssembler(reboot_jump_s=1.0)
    a.update(_pos(5000, 1, 1, -1), 0.0)
    a.update(_pos(4990, 9, 9, -9), 0.0)  # duplicate/reordered: older than what we have
    a.update(_att(5000, 0, 0, 0), 0.0)
    assert a.state().pos_enu_m == (1.0, 1.0, 1.0) and a.stats.stale_order == 1
    a.update(_pos(100, 0, 0, 0), 0.0)  # time_boot_ms back to ~0: the vehicle rebooted
    assert a.reboots == 1 and a.state() is None


@pytest.mark.parametrize("custom_mode,name", [(50593792, "AUTO.LOITER"), (393216, "OFFBOARD"),
                                              (196608, "POSCTL"), (100925440, "AUTO.LAND")])
def test_px4_observed_heartbeat_modes(custom_mode: int, name: str) -> None:
    # Values from the spec's table of a real PX4 SITL (Hold, OFFBOARD, POSCTL, AUTO.LAND).
    assert mode_name("px4", custom_mode) == name
    a = StateAssembler("px4")
    a.update(M.heartbeat_encode(2, 12, 0x9D, custom_mode, 4), 1.0)
    assert a.mode == name and a.armed


def test_mode_requests() -> None:
    assert set_mode_params("px4", "OFFBOARD") == (1.0, 6.0, 0.0)
    assert set_mode_params("px4", "AUTO.LOITER") == (1.0, 4.0, 3.0)
    assert set_mode_params("ardupilot", "GUIDED") == (1.0, 4.0, 0.0)
    assert mode_name("ardupilot", 4) == "GUIDED" and mode_name("ardupilot", 99) == "UNKNOWN(99)"
    with pytest.raises(ValueError, match="unknown PX4 mode"):
        set_mode_params("px4", "GUIDED")
