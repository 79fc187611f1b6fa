"""The mock autopilot's own position / attitude control (sitl_mock.position_control), against
analytic values: PX4's PositionControl / AttitudeControl equations evaluated by hand."""

from __future__ import annotations

import math

import pytest

from offboard.frames import euler_from_quat, quat_from_euler
from sitl_mock.config import load_mock_config
from sitl_mock.guidance import Guidance, level_quat
from sitl_mock.multirotor import Multirotor
from sitl_mock.position_control import (
    ONE_G,
    AttitudeControl,
    PositionControl,
    bodyz_to_attitude,
    constrain_xy,
    limit_tilt,
)

PX4 = load_mock_config("px4", vehicle="quad-x").position_control
DT = 0.004  # 250 Hz


def test_hover_at_the_setpoint_asks_for_the_hover_thrust_straight_up() -> None:
    pc = PositionControl(PX4, hover_thrust=0.42)
    vsp = pc.velocity_setpoint((1.0, 2.0, -3.0), (0.0, 0.0, 0.0), (1.0, 2.0, -3.0), (0.0, 0.0, 0.0), DT)
    assert vsp == (0.0, 0.0, 0.0)
    assert pc.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), vsp, DT) == pytest.approx((0.0, 0.0, -0.42), abs=1e-12)


def test_vertical_velocity_error_scales_thrust_by_hover_over_g() -> None:
    # Given 1 m/s too slow upwards (NED: v_sp,z = -1, v_z = 0), first step (integrator 0):
    # a_z = -4 m/s^2 (MPC_Z_VEL_P_ACC 4) -> thrust = h (1 + 4/g).
    pc = PositionControl(PX4, hover_thrust=0.5)
    thr = pc.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), DT)
    assert thr[2] == pytest.approx(-0.5 * (1.0 + 4.0 / ONE_G), rel=1e-12)


def test_horizontal_acceleration_tilts_the_thrust_and_the_tilt_is_capped() -> None:
    pc = PositionControl(PX4, hover_thrust=0.5)
    # 0.5 m/s north velocity error -> a_x = 0.9 m/s^2 -> tilt atan(0.9/g), thrust h / cos(tilt).
    thr = pc.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.5, 0.0, 0.0), DT)
    tilt = math.atan2(0.9, ONE_G)
    assert math.atan2(thr[0], -thr[2]) == pytest.approx(tilt, rel=1e-9)
    assert math.sqrt(sum(c * c for c in thr)) == pytest.approx(0.5 / math.cos(tilt), rel=1e-9)
    # A huge demand stays at MPC_TILTMAX_AIR = 45 deg.
    pc.reset()
    thr = pc.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 50.0, 0.0), DT)
    assert math.degrees(math.atan2(math.hypot(thr[0], thr[1]), -thr[2])) == pytest.approx(45.0, abs=1e-6)


def test_acceleration_feed_forward_adds_to_the_velocity_pid() -> None:
    # PX4 _velocityControl: acc_sp = a_ff + PID. On the setpoint with zero velocity error (PID 0), a 1 m/s^2 east,
    # 2 m/s^2 up feed-forward alone: the vertical thrust h (1 + 2/g) and, MPC_ACC_DECOUPLE, the tilt from the
    # horizontal part against g, atan(1/g) toward east: thrust_east = h (1 + 2/g) / g.
    pc = PositionControl(PX4, hover_thrust=0.5)
    thr = pc.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), DT, (0.0, 1.0, -2.0))
    assert thr[0] == pytest.approx(0.0, abs=1e-15)
    assert thr[2] == pytest.approx(-0.5 * (1.0 + 2.0 / ONE_G), rel=1e-12)
    assert thr[1] / -thr[2] == pytest.approx(1.0 / ONE_G, rel=1e-12)
    # The same velocity error with and without it: the difference is the feed-forward's share only.
    base = PositionControl(PX4, hover_thrust=0.5).update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.5, 0.0, 0.0), DT)
    both = PositionControl(PX4, hover_thrust=0.5).update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.5, 0.0, 0.0), DT,
                                                         (1.0, 0.0, 0.0))
    assert both[0] / -both[2] == pytest.approx((0.9 + 1.0) / ONE_G, rel=1e-12)  # a_x = 1.8 * 0.5 + 1
    assert base[0] / -base[2] == pytest.approx(0.9 / ONE_G, rel=1e-12)


def test_limit_tilt_and_constrain_xy() -> None:
    z = limit_tilt((math.sin(1.0), 0.0, math.cos(1.0)), math.radians(30.0))
    assert z == pytest.approx((0.5, 0.0, math.sqrt(3) / 2), abs=1e-12)
    assert limit_tilt((0.0, math.sin(0.1), math.cos(0.1)), 1.0) == pytest.approx((0.0, math.sin(0.1), math.cos(0.1)))
    # The position part keeps priority: (3, 0) + (0, 4) limited to 3 -> (3, 0).
    assert constrain_xy((3.0, 0.0), (0.0, 4.0), 3.0) == pytest.approx((3.0, 0.0))
    # Room left: (1, 0) + s (0, 1) with |.| = 2 -> s = sqrt(3).
    assert constrain_xy((1.0, 0.0), (0.0, 4.0), 2.0) == pytest.approx((1.0, math.sqrt(3.0)))
    assert constrain_xy((1.0, 0.0), (0.0, 1.0), 5.0) == (1.0, 1.0)


def test_bodyz_to_attitude_known_poses() -> None:
    assert bodyz_to_attitude((0.0, 0.0, 1.0), 0.7) == pytest.approx(level_quat(0.7), abs=1e-12)
    # Thrust tilted toward north (body z pointing south-down) = nose down = negative pitch (FRD).
    q = bodyz_to_attitude((-math.sin(0.2), 0.0, math.cos(0.2)), 0.0)
    assert euler_from_quat(q) == pytest.approx((0.0, -0.2, 0.0), abs=1e-12)


def test_attitude_control_is_p_on_the_error_with_yaw_weighted() -> None:
    att = AttitudeControl((4.0, 4.0, 2.8), 0.4, (3.84, 3.84, 3.49))
    level = (1.0, 0.0, 0.0, 0.0)
    r = att.update(level, quat_from_euler(0.01, 0.0, 0.0))
    assert r[0] == pytest.approx(4.0 * 0.01, rel=1e-4) and abs(r[1]) < 1e-9 and abs(r[2]) < 1e-9
    # A pure yaw error: the yaw weight scales the error and the gain is divided by it -> P_yaw * err.
    r = att.update(level, quat_from_euler(0.0, 0.0, 0.02))
    assert r[2] == pytest.approx(2.8 * 0.02, rel=1e-3)
    assert att.update(level, quat_from_euler(0.0, 0.0, 3.0))[2] == pytest.approx(3.49)  # MC_YAWRATE_MAX
    # Yaw-rate feed-forward about world z, level: straight onto body z.
    assert att.update(level, level, yawspeed_ff_rad_s=0.5) == pytest.approx((0.0, 0.0, 0.5))


def test_hold_recovers_a_position_offset_like_a_damped_loop() -> None:
    cfg = load_mock_config("px4", vehicle="quad-x")
    phys = Multirotor(cfg.plant, dt_s=0.001)
    phys.reset(phys.hover_state((1.0, -0.5, -5.0), 0.0))
    g = Guidance(cfg.position_control, cfg.plant.hover_throttle)
    peak = 0.0
    for k in range(8000):
        thrust, rates = g.track(k * 1000, phys, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), 0.0)
        phys.step(thrust, rates)
        if k > 3000:
            peak = max(peak, abs(phys.pos_ned_m[0]))
    x, y, z = phys.pos_ned_m
    assert math.hypot(x, y) < 0.02 and abs(z + 5.0) < 0.02  # back within 2 cm after 8 s
    assert peak < 0.2  # no large overshoot past the hold point (MPC_XY_P 0.95 with the velocity loop)
