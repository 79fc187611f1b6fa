"""ArduPilot (ArduCopter) personality over its TCP link, in simulated time.

Numbers: WPNAV_SPEED_UP 250 cm/s → climb rate (t − 0.5)·2·2.5 m/s (0.6 → +0.5 m/s, observed);
GUID_TIMEOUT 3 s; DISARM_DELAY 10 s; ekf_ready_s 5 s (config/mock/ardupilot.yaml).
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator, Sequence

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle

ACCEPTED, FAILED, UNSUPPORTED = 0, 4, 3
GUIDED, LOITER, STABILIZE = 4, 5, 0


#: The numbers below are the paper quadrotor's (2 kg, thrust/weight 3, hover 0.5), not the
#: personality's default SITL airframe (tests/test_mock_sitl_vehicles.py covers those).
VEHICLE = "quad-x"
#: ... whose hover thrust the autopilot is told (config/mock/ardupilot.yaml has the SITL quad's 0.39).
HOVER = "ardupilot.params.MOT_THST_HOVER=0.5"

async def start(sets: Sequence[str] = ()) -> tuple[MockVehicle, Gcs]:
    cfg, port, _ = mock_config("ardupilot", [HOVER, *sets], udp=False, tcp=True, vehicle=VEHICLE)
    veh = MockVehicle(cfg)
    await veh.start()
    gcs = Gcs(f"tcp:127.0.0.1:{port}")
    await gcs.__aenter__()
    return veh, gcs


@pytest.fixture
async def apm() -> AsyncIterator[tuple[MockVehicle, Gcs]]:
    veh, gcs = await start()
    yield veh, gcs
    await gcs.__aexit__()
    await veh.stop()


async def guided_armed(veh: MockVehicle, gcs: Gcs) -> None:
    await veh.clock.sleep_until(5.1)  # EKF ready
    assert await gcs.set_mode(GUIDED) == ACCEPTED
    assert await gcs.arm() == ACCEPTED


async def climb_rate_after(veh: MockVehicle, gcs: Gcs, thrust: float, settle_s: float = 3.0) -> float:
    gcs.stream_thrust = thrust
    await veh.clock.sleep(settle_s)
    z0 = veh.truth.pos_ned_m[2]
    await veh.clock.sleep(1.0)
    return z0 - veh.truth.pos_ned_m[2]  # m/s up


async def test_only_heartbeat_and_timesync_until_streams_are_requested(apm) -> None:
    veh, gcs = apm
    with gcs.conn.subscribe(maxsize=10_000) as sub:
        await veh.clock.sleep_until(12.0)
        kinds = set()
        while (m := sub.get_nowait()) is not None:
            kinds.add(m.get_type())
    assert kinds <= {"HEARTBEAT", "TIMESYNC", "STATUSTEXT"} and "HEARTBEAT" in kinds and "TIMESYNC" in kinds
    hb = await gcs.recv("HEARTBEAT")
    assert (hb.autopilot, hb.type, hb.custom_mode, hb.base_mode, hb.system_status) == (3, 2, STABILIZE, 0x51, 3)
    # REQUEST_DATA_STREAM (no ACK) for POSITION at 10 Hz, SET_MESSAGE_INTERVAL for ATTITUDE at 50 Hz.
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 1))
    ack = await gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 20_000)
    assert ack.result == ACCEPTED
    with gcs.conn.subscribe({"LOCAL_POSITION_NED", "ATTITUDE"}, maxsize=10_000) as sub:
        t0 = veh.sim_time_s
        await veh.clock.sleep(2.0)
        got = []
        while (m := sub.get_nowait()) is not None:
            got.append(m)
    def count(kind: str) -> int:  # in the 1 s window [t0 + 0.5, t0 + 1.5) of simulated time
        return sum(1 for m in got if m.get_type() == kind and t0 + 0.5 <= m.time_boot_ms / 1e3 < t0 + 1.5)

    assert count("LOCAL_POSITION_NED") == pytest.approx(10, abs=1) and count("ATTITUDE") == pytest.approx(50, abs=1)
    assert (await gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 331, 20_000)).result == FAILED  # ODOMETRY


async def test_position_only_after_ekf_and_arming_refused_until_then(apm) -> None:
    veh, gcs = apm
    positions = gcs.conn.subscribe({"LOCAL_POSITION_NED"}, maxsize=10_000)
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_ALL, 5, 1))
    await veh.clock.sleep_until(1.0)
    assert await gcs.set_mode(LOITER) == FAILED  # needs a position
    assert await gcs.set_mode(GUIDED) == ACCEPTED  # accepted while disarmed, even without (observed)
    with gcs.conn.subscribe({"STATUSTEXT"}) as texts:
        assert await gcs.arm() == FAILED
        text = await texts.get(2.0)
    assert text.text.startswith(("Arm: ", "PreArm: ")) and text.severity == mavlink.MAV_SEVERITY_CRITICAL
    await veh.clock.sleep_until(6.5)
    stamps = []
    while (m := positions.get_nowait()) is not None:
        stamps.append(m.time_boot_ms)
    positions.close()
    assert stamps and min(stamps) == 5000  # none before ekf_ready_s = 5 s; 5 Hz from then on
    assert await gcs.arm() == ACCEPTED
    hb = await gcs.recv("HEARTBEAT")
    # Armed on the ground, GUIDED's position controller running (observed 0xd9 until attitude targets come).
    assert (hb.custom_mode, hb.base_mode, hb.system_status) == (GUIDED, 0xD9, 3)


async def test_attitude_target_ignored_outside_guided(apm) -> None:
    veh, gcs = apm
    await veh.clock.sleep_until(5.1)
    assert await gcs.arm() == ACCEPTED  # STABILIZE
    await gcs.start_stream(veh.clock, 0.02, (0.0, 0.0, 0.0), 0.9)
    await veh.clock.sleep(1.0)
    assert veh.truth.on_ground and veh.counters.ignored_setpoints["not in GUIDED"] >= 40
    assert "MAV_RESULT_ACCEPTED" in veh.counters.commands_by_result  # no ACK for setpoints, only the arm


async def test_climb_rate_semantics_without_guid_options_bit3(apm) -> None:
    veh, gcs = apm
    await guided_armed(veh, gcs)
    await gcs.start_stream(veh.clock, 0.05, (0.0, 0.0, 0.0), 0.6)
    assert await climb_rate_after(veh, gcs, 0.6) == pytest.approx(0.5, abs=0.05)  # (0.6 − 0.5)·2·2.5
    assert await climb_rate_after(veh, gcs, 0.7) == pytest.approx(1.0, abs=0.05)
    assert await climb_rate_after(veh, gcs, 0.5) == pytest.approx(0.0, abs=0.05)  # 0.5 holds altitude
    assert await climb_rate_after(veh, gcs, 0.4) == pytest.approx(-0.3, abs=0.05)  # (0.4 − 0.5)·2·1.5
    assert veh.mode == "GUIDED"


async def test_thrust_semantics_with_guid_options_8() -> None:
    veh, gcs = await start(["ardupilot.params.GUID_OPTIONS=8"])
    try:
        await guided_armed(veh, gcs)
        await gcs.start_stream(veh.clock, 0.05, (0.0, 0.0, 0.0), 0.6)
        await veh.clock.sleep(3.5)  # ARMING_DELAY_SEC 2 s + MOT_SPOOL_TIME 0.5 s on the ground, then 1 s of climb
        # Thrust 0.6 on the quad-x curve: T = 58.86·(2/3·0.36 + 1/3·0.6) = 25.90 N vs 19.62 N weight,
        # less body-z drag 0.5 N/(m/s): no altitude loop in the autopilot, thrust goes straight through.
        vz = veh.truth.vel_ned_m_s[2]
        assert -veh.physics.accel_ned_m_s2[2] == pytest.approx((25.90 - 19.62 + 0.5 * vz) / 2.0, abs=0.1)
        assert vz < -2.0
    finally:
        await gcs.__aexit__()
        await veh.stop()


async def test_guid_timeout_keeps_last_setpoint_then_levels_and_holds() -> None:
    veh, gcs = await start(["ardupilot.params.GUID_OPTIONS=8"])
    try:
        await guided_armed(veh, gcs)
        await gcs.start_stream(veh.clock, 0.05, (0.0, 0.0, 0.0), 0.6)
        await veh.clock.sleep(3.5)  # 2.5 s on the ground (arming delay, spool-up), then 1 s of climb
        gcs.stream_thrust = 0.45  # below hover: sinking after the climb
        await veh.clock.sleep(0.5)
        await gcs.stop_stream()
        await veh.clock.sleep(0.01)
        last = veh.personality.setpoint_t_us * 1e-6
        v_a = veh.truth.vel_ned_m_s[2]
        await veh.clock.sleep(2.5)
        assert veh.truth.vel_ned_m_s[2] > v_a + 0.5  # the last thrust (0.45) is still applied
        await veh.clock.sleep(6.0)
        ev = veh.events_of("guided")[0]
        assert ev.t_s - last == pytest.approx(3.0, abs=0.0011)  # GUID_TIMEOUT
        assert veh.mode == "GUIDED" and not veh.events_of("failsafe")
        assert abs(veh.truth.vel_ned_m_s[2]) < 0.1  # holds altitude, climb-rate mode, level
        assert abs(veh.truth.q_ned_frd[1]) < 0.01 and abs(veh.truth.q_ned_frd[2]) < 0.01
    finally:
        await gcs.__aexit__()
        await veh.stop()


async def test_partial_rate_mask_resets_guided_to_hold(apm) -> None:
    veh, gcs = apm
    await guided_armed(veh, gcs)
    await gcs.start_stream(veh.clock, 0.05, (0.0, 0.0, 0.0), 0.7)
    await veh.clock.sleep(3.0)
    await gcs.stop_stream()
    gcs.attitude_rates((0.5, 0.0, 0.0), 0.5, type_mask=128 | 2)  # pitch rate ignored only
    await veh.clock.sleep(4.0)
    assert veh.personality.guided_sub == "pos" and "partial rate mask: GUIDED reset" in veh.counters.ignored_setpoints
    assert abs(veh.truth.vel_ned_m_s[2]) < 0.1


async def test_disarm_delay_and_takeoff(apm) -> None:
    veh, gcs = apm
    await guided_armed(veh, gcs)
    t_arm = veh.events_of("arming")[-1].t_s
    await veh.clock.sleep(10.5)
    ev = veh.events_of("arming")[-1]
    assert ev.detail == "disarmed (auto disarm)" and ev.t_s - t_arm == pytest.approx(10.0, abs=0.0011)
    assert (await gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)).result == FAILED  # disarmed
    assert await gcs.arm() == ACCEPTED
    assert (await gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)).result == ACCEPTED
    await veh.clock.sleep(2.5)
    assert veh.truth.on_ground  # spool-up: the climb starts ~3 s after the ACK (observed)
    await veh.clock.sleep(5.0)
    assert -veh.truth.pos_ned_m[2] == pytest.approx(3.0, abs=0.2)
    hb = await gcs.recv("HEARTBEAT")
    assert hb.base_mode == 0xD9  # position control active in the air
    assert (await gcs.command(mavlink.MAV_CMD_NAV_LAND)).result == ACCEPTED
    await veh.clock.sleep(10.0)
    assert not veh.armed and veh.mode == "LAND"


def _pva(gcs: Gcs, pos_ned: tuple[float, float, float], vel_ned: tuple[float, float, float],
         acc_ned: tuple[float, float, float], yaw: float = 0.0) -> None:
    """MAVSDK's position-velocity-acceleration setpoint: type_mask YAW_RATE_IGNORE (2048), MAV_FRAME_LOCAL_NED."""
    gcs.send(gcs.mav.set_position_target_local_ned_encode(0, *gcs.target, mavlink.MAV_FRAME_LOCAL_NED, 2048,
                                                          *pos_ned, *vel_ned, *acc_ned, yaw, 0.0))


async def test_position_targets_fly_only_after_the_autopilots_own_takeoff(apm) -> None:
    # ModeGuided::posvelaccel_control_run: is_disarmed_or_landed() holds the motors at ground idle, so a position
    # target on the ground does not take off; NAV_TAKEOFF does, and once off the ground the same targets fly,
    # their acceleration fed forward; GUID_TIMEOUT (3 s) after the last one its velocity is zeroed.
    veh, gcs = apm
    await guided_armed(veh, gcs)
    for _ in range(100):  # 5 s at 20 Hz, 2 m above the ground
        _pva(gcs, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        await veh.clock.sleep(0.05)
    assert veh.truth.on_ground and veh.armed
    assert not veh.counters.ignored_setpoints  # taken (PosVelAccel), only not flown on the ground
    assert (await gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)).result == ACCEPTED
    while veh.truth.on_ground:
        await veh.clock.sleep(0.05)
    for _ in range(200):  # 10 s: a target 1 m north of the hold, 3 m up
        _pva(gcs, (1.0, 0.0, -3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        await veh.clock.sleep(0.05)
    assert math.dist(veh.truth.pos_ned_m, (1.0, 0.0, -3.0)) < 0.05
    # One velocity target, 0.5 m/s east (velaccel_control_run): flown for GUID_TIMEOUT after it, then zeroed.
    gcs.position_target(None, (0.0, 0.5, 0.0))
    await veh.clock.sleep(2.5)
    assert veh.truth.vel_ned_m_s[1] == pytest.approx(0.5, abs=0.1)  # the PI velocity loop's overshoot
    await veh.clock.sleep(6.0)
    assert abs(veh.truth.vel_ned_m_s[1]) < 0.05


async def test_params_keep_ardupilot_types_and_casts(apm) -> None:
    veh, gcs = apm
    v = await gcs.param_get("GUID_OPTIONS")
    assert (v.param_type, v.param_value) == (mavlink.MAV_PARAM_TYPE_INT32, 0.0)
    v = await gcs.param_set("GUID_OPTIONS", 8.0, mavlink.MAV_PARAM_TYPE_REAL32)  # cast, whatever the type
    assert (v.param_type, v.param_value) == (mavlink.MAV_PARAM_TYPE_INT32, 8.0)
    assert veh.personality.param("GUID_OPTIONS") == 8
    v = await gcs.param_get("DISARM_DELAY")
    assert (v.param_type, v.param_value) == (mavlink.MAV_PARAM_TYPE_INT8, 10.0)
    v = await gcs.param_get("GUID_TIMEOUT")
    assert (v.param_type, v.param_value) == (mavlink.MAV_PARAM_TYPE_REAL32, 3.0)
    with gcs.conn.subscribe({"COMMAND_ACK"}) as sub:
        gcs.send(gcs.mav.set_mode_encode(1, 1, GUIDED))
        ack = await sub.get(2.0)
    assert (ack.command, ack.result) == (mavlink.MAVLINK_MSG_ID_SET_MODE, ACCEPTED)
    assert (await gcs.command(4242)).result == UNSUPPORTED
