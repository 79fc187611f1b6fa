"""The live reference stream's sans-IO core (offboard/daemon/reference_stream.py): what a
SET_POSITION_TARGET_LOCAL_NED is flown as, what is refused, and how a stream that stops is held."""

from __future__ import annotations

import math

import pytest

from offboard.control.types import VehicleState
from offboard.daemon.reference_stream import (
    ACC_IGNORE,
    FORCE_SET,
    MAV_FRAME_LOCAL_NED,
    VEL_IGNORE,
    YAW_IGNORE,
    YAW_RATE_IGNORE,
    Refusal,
    StreamSource,
    decode_target,
)
from offboard.mavlink.dialect import mavlink
from offboard.trajectory.limits import Limits

# PX4-like limits (config/daemon/defaults.yaml's daemon.limits) and a 40 m box.
LIMITS = Limits(max_speed_xy_m_s=5.0, max_speed_up_m_s=3.0, max_speed_down_m_s=1.5, max_acc_xy_m_s2=3.0,
                max_acc_up_m_s2=4.0, max_acc_down_m_s2=3.0, max_yaw_rate_rad_s=0.785, max_yaw_acc_rad_s2=1.047,
                max_tilt_rad=0.5236, geofence_min_enu_m=(-20.0, -20.0, -1.0), geofence_max_enu_m=(20.0, 20.0, 30.0))
HERE = VehicleState(pos_enu_m=(1.0, 2.0, 3.0), vel_enu_m_s=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, 0.3),
                    euler_rate_rad_s=(0.0, 0.0, 0.0))
POS_ONLY = VEL_IGNORE | ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE


def target(x: float = 0.0, y: float = 0.0, z: float = -3.0, *, mask: int = POS_ONLY, vel=(0.0, 0.0, 0.0),
           acc=(0.0, 0.0, 0.0), yaw: float = 0.0, yaw_rate: float = 0.0, frame: int = MAV_FRAME_LOCAL_NED,
           system: int = 0, component: int = 0):
    return mavlink.MAVLink_set_position_target_local_ned_message(
        1234, system, component, frame, mask, x, y, z, *vel, *acc, yaw, yaw_rate)


def test_ned_target_becomes_the_enu_reference_with_feed_forward() -> None:
    # Given 5 m north, 2 m east, 3 m up, moving 1 m/s north and accelerating 0.5 m/s² east, heading east
    msg = target(5.0, 2.0, -3.0, mask=YAW_RATE_IGNORE, vel=(1.0, 0.0, 0.0), acc=(0.0, 0.5, 0.0),
                 yaw=math.pi / 2)
    src = StreamSource(LIMITS)
    assert src.offer(msg, 10.0) is None
    # When asked at the instant it arrived
    ref = src.reference(10.0, HERE)
    # Then ENU: x east, y north, z up; heading east is ENU yaw 0
    assert ref.pos_enu_m == pytest.approx((2.0, 5.0, 3.0))
    assert ref.vel_enu_m_s == pytest.approx((0.0, 1.0, 0.0))
    assert ref.acc_enu_m_s2 == pytest.approx((0.5, 0.0, 0.0))
    assert ref.yaw_rad == pytest.approx(0.0, abs=1e-12)


def test_between_messages_the_target_moves_on_for_extrapolate_s_only() -> None:
    src = StreamSource(LIMITS, timeout_s=0.5, extrapolate_s=0.1)
    src.offer(target(0.0, 0.0, -3.0, mask=ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, vel=(2.0, 0.0, 0.0)), 1.0)
    assert src.reference(1.05, HERE).pos_enu_m == pytest.approx((0.0, 0.1, 3.0))  # 2 m/s north × 50 ms
    assert src.reference(1.3, HERE).pos_enu_m == pytest.approx((0.0, 0.2, 3.0))  # capped at 100 ms
    assert src.live


def test_a_stream_that_stops_holds_the_last_received_position_at_rest() -> None:
    src = StreamSource(LIMITS, timeout_s=0.5, extrapolate_s=0.1)
    src.offer(target(4.0, -1.0, -2.0, mask=ACC_IGNORE | YAW_RATE_IGNORE, vel=(1.0, 1.0, 0.0), yaw=0.0), 1.0)
    assert src.reference(1.4, HERE).vel_enu_m_s == pytest.approx((1.0, 1.0, 0.0)) and src.live
    held = src.reference(1.6, HERE)
    assert not src.live
    assert held.pos_enu_m == (-1.0, 4.0, 2.0) and held.vel_enu_m_s == (0.0, 0.0, 0.0)
    assert held.acc_enu_m_s2 == (0.0, 0.0, 0.0)
    assert held.yaw_rad == pytest.approx(math.pi / 2)  # heading north = ENU yaw π/2
    assert src.reference(100.0, HERE) == held and not src.done
    # a new target starts a new stretch
    src.offer(target(0.0, 0.0, -2.0), 100.0)
    assert src.reference(100.0, HERE).pos_enu_m == (0.0, 0.0, 2.0) and src.live


def test_before_the_first_target_the_start_point_is_held_with_the_vehicles_yaw() -> None:
    src = StreamSource(LIMITS)
    ref = src.reference(0.0, HERE)
    assert ref.pos_enu_m == HERE.pos_enu_m and ref.yaw_rad == 0.3 and ref.vel_enu_m_s == (0.0, 0.0, 0.0)
    src.offer(target(0.0, 0.0, -3.0), 0.5)  # no yaw given: the start yaw is kept
    assert src.reference(0.5, HERE).yaw_rad == 0.3


def test_a_yaw_rate_alone_turns_the_held_yaw() -> None:
    src = StreamSource(LIMITS)
    src.reference(0.0, HERE)
    src.offer(target(mask=VEL_IGNORE | ACC_IGNORE | YAW_IGNORE, yaw_rate=0.2), 1.0)  # 0.2 rad/s clockwise (NED)
    ref = src.reference(1.25, HERE)
    assert ref.yaw_rad == pytest.approx(0.3 - 0.2 * 0.25) and ref.yaw_rate_rad_s == pytest.approx(-0.2)


@pytest.mark.parametrize(("msg", "why"), [
    (target(frame=8), Refusal.FRAME),                                   # MAV_FRAME_BODY_NED
    (target(mask=0b001 | VEL_IGNORE | ACC_IGNORE), Refusal.TYPE_MASK),  # x ignored: no full position
    (target(mask=0b111 | ACC_IGNORE), Refusal.TYPE_MASK),               # velocity only
    (target(mask=(0b011 << 3) | ACC_IGNORE), Refusal.TYPE_MASK),        # a partial velocity group
    (target(mask=VEL_IGNORE | FORCE_SET), Refusal.TYPE_MASK),           # a force
    (target(math.nan), Refusal.NON_FINITE),
    (target(mask=ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, vel=(math.inf, 0.0, 0.0)), Refusal.NON_FINITE),
    (target(0.0, 0.0, 2.0), Refusal.GEOFENCE),                          # 2 m underground
    (target(25.0), Refusal.GEOFENCE),
    (target(mask=ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, vel=(4.0, 4.0, 0.0)), Refusal.LIMITS),  # 5.66 m/s
    (target(mask=ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, vel=(0.0, 0.0, 1.6)), Refusal.LIMITS),  # down 1.6
    (target(mask=ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, vel=(0.0, 0.0, -3.1)), Refusal.LIMITS),  # up 3.1
    (target(mask=VEL_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, acc=(0.0, 0.0, -4.5)), Refusal.LIMITS),  # up 4.5
    (target(mask=VEL_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE, acc=(2.5, 2.5, 0.0)), Refusal.LIMITS),  # 3.54 > 3
    (target(system=7), Refusal.NOT_FOR_US),
    (target(component=1), Refusal.NOT_FOR_US),
])
def test_refused_targets_are_counted_and_never_flown(msg, why) -> None:
    assert decode_target(msg, LIMITS, our_system=1, our_component=191) is why
    src = StreamSource(LIMITS, our_system=1, our_component=191)
    before = src.reference(0.0, HERE)
    assert src.offer(msg, 0.1) is why
    assert src.refused[why] == 1 and src.accepted == 0
    assert src.reference(0.2, HERE) == before  # still holding the start


def test_targets_at_the_limits_are_flown() -> None:
    # 5 m/s horizontally, 3 up, 3 m/s² horizontally (g tan 30° = 5.66 does not bind), 4 up
    for vel, acc in (((3.0, 4.0, -3.0), (0.0, 0.0, 0.0)), ((0.0, 0.0, 1.5), (1.8, 2.4, -4.0))):
        msg = target(mask=YAW_IGNORE | YAW_RATE_IGNORE, vel=vel, acc=acc)
        assert not isinstance(decode_target(msg, LIMITS), Refusal), (vel, acc)


def test_nan_in_an_ignored_field_is_no_reason_to_refuse() -> None:
    msg = target(1.0, 1.0, -2.0, mask=POS_ONLY, vel=(math.nan,) * 3, acc=(math.nan,) * 3, yaw=math.nan,
                 yaw_rate=math.nan)
    assert not isinstance(decode_target(msg, LIMITS), Refusal)


def test_finished_stream_keeps_its_hold_and_takes_no_more_targets() -> None:
    src = StreamSource(LIMITS)
    src.offer(target(1.0, 1.0, -2.0), 0.0)
    src.reference(0.0, HERE)
    src.finish()
    assert src.done
    src.offer(target(9.0, 9.0, -9.0), 0.1)
    assert src.reference(0.1, HERE).pos_enu_m == (1.0, 1.0, 2.0)


def test_the_cli_refuses_a_mission_and_a_stream_together_and_a_bad_reference_url(capsys) -> None:
    from offboard.cli import main

    assert main(["run", "--mission", "hover-3m", "--reference", "udpin:127.0.0.1:14600", "--no-record"]) == 2
    assert main(["run", "--reference", "127.0.0.1:14600", "--no-record"]) == 2  # no scheme: refused, as --connect
    assert capsys.readouterr().err
