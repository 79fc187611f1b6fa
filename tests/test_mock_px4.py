"""PX4 personality rules, driven over UDP by a pymavlink-codec ground station, in simulated time.

Every number asserted is PX4's default or the observed SITL behaviour
(/work/shared/spec/autopilot-mavlink.md): custom modes from px4_custom_mode.h, COM_OF_LOSS_T = 1 s,
COM_DISARM_PRFLT = 10 s, COM_DISARM_LAND = 2 s, MIS_TAKEOFF_ALT = 2.5 m, the observed HEARTBEAT table.
The mock runs as fast as it can (speedup 1e9); waits are on its simulated clock.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator, Sequence

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.autopilot import float_bits_of_int, int_of_float_bits
from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
HOLD, OFFBOARD, POSCTL, LAND = 50593792, 393216, 196608, 100925440


#: The numbers below are the paper quadrotor's (2 kg, thrust/weight 3, hover 0.5), not the
#: personality's default SITL airframe (tests/test_mock_sitl_vehicles.py covers those).
VEHICLE = "quad-x"

async def start(sets: Sequence[str] = ()) -> tuple[MockVehicle, Gcs]:
    cfg, p_vehicle, p_client = mock_config("px4", sets, vehicle=VEHICLE)
    gcs = Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle))
    await gcs.__aenter__()
    veh = MockVehicle(cfg)
    await veh.start()
    return veh, gcs


@pytest.fixture
async def px4() -> AsyncIterator[tuple[MockVehicle, Gcs]]:
    veh, gcs = await start()
    yield veh, gcs
    await gcs.__aexit__()
    await veh.stop()


async def heartbeat(gcs: Gcs) -> tuple[int, int, int]:
    hb = await gcs.recv("HEARTBEAT")
    return hb.custom_mode, hb.base_mode, hb.system_status


async def fly_offboard(veh: MockVehicle, gcs: Gcs, thrust: float = 0.6, climb_s: float = 1.5) -> None:
    """Stream setpoints, arm, OFFBOARD, climb for *climb_s*, then hover-ish."""
    await gcs.start_stream(veh.clock, 0.02, (0.0, 0.0, 0.0), thrust)
    await veh.clock.sleep(0.1)
    assert await gcs.arm() == ACCEPTED
    assert await gcs.set_mode(6) == ACCEPTED
    await veh.clock.sleep(climb_s)
    gcs.stream_thrust = 0.5


async def test_heartbeat_fields_follow_the_observed_table() -> None:
    veh, gcs = await start(["px4.params.COM_OBL_RC_ACT=5"])
    try:
        hb = await gcs.recv("HEARTBEAT")
        assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (2, 12, 1, 1)
        assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2 magic
        assert await heartbeat(gcs) == (HOLD, 0x1D, 3)  # boots in Hold, disarmed
        await fly_offboard(veh, gcs)
        assert await heartbeat(gcs) == (OFFBOARD, 0x81, 4)
        await gcs.stop_stream()
        await veh.clock.sleep(1.2)
        assert await heartbeat(gcs) == (HOLD, 0x9D, 5)  # Hold failsafe: CRITICAL
        assert await gcs.set_mode(4, 3) == ACCEPTED  # a user mode change ends the failsafe
        assert await heartbeat(gcs) == (HOLD, 0x9D, 4)  # Hold armed
        ack = await gcs.command(mavlink.MAV_CMD_NAV_LAND, *[math.nan] * 7)
        assert ack.result == ACCEPTED
        assert await heartbeat(gcs) == (LAND, 0x9D, 4)
    finally:
        await gcs.__aexit__()
        await veh.stop()


async def test_posctl_failsafe_heartbeat_and_sink_rate(px4) -> None:
    veh, gcs = px4
    await fly_offboard(veh, gcs, climb_s=2.5)
    await gcs.stop_stream()
    await veh.clock.sleep(1.2)
    assert await heartbeat(gcs) == (POSCTL, 0xD1, 5)
    await veh.clock.sleep(8.0)  # let the climb stop and the no-RC descent settle
    z0 = veh.truth.pos_ned_m[2]
    await veh.clock.sleep(2.0)
    assert (veh.truth.pos_ned_m[2] - z0) / 2.0 == pytest.approx(0.5, abs=0.05)  # observed ~0.5 m/s down


async def test_armed_offboard_needs_a_live_stream(px4) -> None:
    veh, gcs = px4
    assert await gcs.arm() == ACCEPTED  # armed in Hold on the ground
    assert await gcs.set_mode(6) == TEMP_REJECTED  # no setpoint stream yet
    assert veh.mode == "AUTO.LOITER"
    await gcs.start_stream(veh.clock, 0.05, (0.0, 0.0, 0.0), 0.3)
    await veh.clock.sleep(0.2)
    assert await gcs.set_mode(6) == ACCEPTED
    assert veh.mode == "OFFBOARD"
    # A stream that stopped longer ago than COM_OF_LOSS_T is not live any more.
    await gcs.stop_stream()
    assert await gcs.set_mode(4, 3) == ACCEPTED
    await veh.clock.sleep(1.1)
    assert await gcs.set_mode(6) == TEMP_REJECTED


async def test_disarmed_offboard_is_accepted_but_arming_needs_a_stream(px4) -> None:
    veh, gcs = px4
    assert await gcs.set_mode(6) == ACCEPTED  # disarmed, no stream: accepted (observed)
    assert await heartbeat(gcs) == (OFFBOARD, 0x01, 3)
    with gcs.conn.subscribe({"STATUSTEXT"}) as texts:
        assert await gcs.arm() == TEMP_REJECTED
        text = await texts.get(2.0)
    assert "offboard" in text.text.lower() and text.severity == mavlink.MAV_SEVERITY_CRITICAL
    await gcs.start_stream(veh.clock, 0.05, (0.0, 0.0, 0.0), 0.3)
    await veh.clock.sleep(0.2)
    assert await gcs.arm() == ACCEPTED
    assert veh.armed and veh.mode == "OFFBOARD"


@pytest.mark.parametrize("action,mode", [(0, "POSCTL"), (5, "AUTO.LOITER"), (4, "AUTO.LAND")])
async def test_offboard_loss_failsafe_timing_and_action(action: int, mode: str) -> None:
    veh, gcs = await start([f"px4.params.COM_OBL_RC_ACT={action}"])
    try:
        await fly_offboard(veh, gcs, climb_s=2.0)
        gcs.stream_thrust = 0.5
        await veh.clock.sleep(1.0)
        with gcs.conn.subscribe({"HEARTBEAT"}, maxsize=64) as hbs:
            await gcs.stop_stream()
            await veh.clock.sleep(0.05)
            last_sp_s = veh.personality.setpoint_t_us * 1e-6
            while True:  # first heartbeat that no longer says OFFBOARD, timed in simulated time
                hb = await hbs.get(5.0)
                if hb.custom_mode != OFFBOARD:
                    seen_s = veh.sim_time_s
                    break
        fs = veh.events_of("failsafe")[0]
        # COM_OF_LOSS_T = 1 s after the last setpoint, to one physics step.
        assert fs.t_s - last_sp_s == pytest.approx(1.0, abs=0.0011)
        # ... and visible on the link within one heartbeat period (1 s) after that.
        assert 1.0 <= seen_s - last_sp_s <= 2.0 + 0.05
        assert veh.mode == mode and hb.custom_mode == {"POSCTL": POSCTL, "AUTO.LOITER": HOLD,
                                                       "AUTO.LAND": LAND}[mode]
        assert hb.system_status == mavlink.MAV_STATE_CRITICAL
        if action == 5:  # Hold really holds: it brakes the climb, then stays put (drift < 0.1 m in 4 s)
            await veh.clock.sleep(6.0)
            p1 = veh.truth.pos_ned_m
            await veh.clock.sleep(4.0)
            assert math.dist(veh.truth.pos_ned_m, p1) < 0.1 and math.hypot(*veh.truth.vel_ned_m_s) < 0.05
            assert veh.armed and veh.mode == "AUTO.LOITER"
        if action == 4:  # Land lands (MPC_LAND_SPEED 0.7 m/s) and disarms (COM_DISARM_LAND 2 s)
            z = -veh.truth.pos_ned_m[2]
            await veh.clock.sleep(z / 0.7 + 6.0)
            assert not veh.armed and veh.truth.landed
            assert veh.events_of("arming")[-1].detail == "disarmed (landing)"
            assert veh.mode == "OFFBOARD"  # the failsafe ended with the disarm: back to the user's mode
    finally:
        await gcs.__aexit__()
        await veh.stop()


async def test_auto_disarm_preflight_after_com_disarm_prflt(px4) -> None:
    veh, gcs = px4
    assert await gcs.arm() == ACCEPTED
    t_arm = veh.events_of("arming")[-1].t_s
    await veh.clock.sleep(10.5)
    ev = veh.events_of("arming")[-1]
    assert ev.detail == "disarmed (auto preflight disarming)"
    assert ev.t_s - t_arm == pytest.approx(10.0, abs=0.0011)
    assert any(e.detail == "Disarmed by auto preflight disarming" for e in veh.events_of("statustext"))


async def test_takeoff_then_hold_then_land_disarms_after_com_disarm_land(px4) -> None:
    veh, gcs = px4
    assert await gcs.arm() == ACCEPTED
    ack = await gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert (ack.result, ack.target_system, ack.target_component) == (ACCEPTED, 245, 190)  # ACK to the sender
    assert veh.mode == "AUTO.TAKEOFF"
    await veh.clock.sleep(5.0)
    assert veh.mode == "AUTO.LOITER"  # takeoff done → Hold
    assert -veh.truth.pos_ned_m[2] == pytest.approx(2.5, abs=0.3)  # MIS_TAKEOFF_ALT
    assert await gcs.disarm() == TEMP_REJECTED  # not landed
    assert (await gcs.command(mavlink.MAV_CMD_NAV_LAND, *[math.nan] * 7)).result == ACCEPTED
    await veh.clock.sleep(10.0)
    texts = [e for e in veh.events if e.kind == "statustext"]
    names = [e.detail for e in texts]
    for expected in ("Armed by external command", "Takeoff detected", "Landing at current position",
                     "Landing detected", "Disarmed by landing"):
        assert expected in names
    landed = next(e.t_s for e in texts if e.detail == "Landing detected")
    disarmed = next(e.t_s for e in texts if e.detail == "Disarmed by landing")
    assert disarmed - landed == pytest.approx(2.0, abs=0.0011)
    assert not veh.armed


async def test_forced_disarm_in_air(px4) -> None:
    veh, gcs = px4
    await fly_offboard(veh, gcs)
    assert await gcs.disarm() == TEMP_REJECTED
    assert await gcs.disarm(force=True) == ACCEPTED
    assert not veh.armed


async def test_rates_are_applied_only_in_offboard(px4) -> None:
    veh, gcs = px4
    assert await gcs.arm() == ACCEPTED
    await gcs.start_stream(veh.clock, 0.02, (0.0, 0.0, 0.0), 0.9)  # would climb hard if applied
    await veh.clock.sleep(2.0)
    assert veh.mode == "AUTO.LOITER" and veh.truth.on_ground  # Hold on the ground: stays there
    assert await gcs.set_mode(6) == ACCEPTED
    await veh.clock.sleep(0.5)
    assert veh.truth.pos_ned_m[2] < -0.5


async def test_yaw_rate_setpoint_turns_at_that_rate(px4) -> None:
    veh, gcs = px4
    await fly_offboard(veh, gcs)
    gcs.stream_rates = (0.0, 0.0, 0.5)
    await veh.clock.sleep(1.0)
    assert veh.truth.omega_frd_rad_s[2] == pytest.approx(0.5, abs=0.02)


async def test_position_target_in_offboard(px4) -> None:
    veh, gcs = px4
    await fly_offboard(veh, gcs, climb_s=1.0)
    await gcs.stop_stream()
    target = (2.0, 1.0, -3.0)
    for _ in range(300):  # 20 Hz for 15 s
        gcs.position_target(target, yaw=0.0)
        await veh.clock.sleep(0.05)
    assert veh.mode == "OFFBOARD"
    assert math.dist(veh.truth.pos_ned_m, target) < 0.3
    for _ in range(100):  # velocity-only control: 1 m/s north
        gcs.position_target(None, (1.0, 0.0, 0.0))
        await veh.clock.sleep(0.05)
    assert veh.truth.vel_ned_m_s[0] == pytest.approx(1.0, abs=0.15)


async def test_set_message_interval(px4) -> None:
    veh, gcs = px4
    cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE

    async def rate(window_s: float = 2.0) -> float:
        with gcs.conn.subscribe({"ATTITUDE"}, maxsize=10_000) as sub:
            t0 = veh.sim_time_s + 0.1
            await veh.clock.sleep(window_s + 0.2)
            stamps = []
            while (m := sub.get_nowait()) is not None:
                stamps.append(m.time_boot_ms / 1000)
        n = sum(1 for s in stamps if t0 <= s < t0 + window_s)
        return n / window_s

    assert await rate() == pytest.approx(100.0, abs=1.0)  # PX4 onboard default
    nan = math.nan
    assert (await gcs.command(cmd, att, 50_000, nan, nan, nan, nan, nan)).result == ACCEPTED  # NaN: MAVSDK
    assert await rate() == pytest.approx(20.0, abs=0.5)
    assert (await gcs.command(cmd, att, -1)).result == ACCEPTED
    assert await rate() == 0.0
    assert (await gcs.command(cmd, att, 0)).result == ACCEPTED  # back to the default
    assert await rate() == pytest.approx(100.0, abs=1.0)
    assert (await gcs.command(cmd, mavlink.MAVLINK_MSG_ID_HEARTBEAT, 100_000)).result == FAILED
    assert (await gcs.command(cmd, 24, 100_000)).result == FAILED  # GPS_RAW_INT: no such stream
    assert (await gcs.command(cmd, att, 100_000, 1.0)).result == FAILED  # param3 must be 0
    assert (await gcs.command(cmd, att, 100_000, 0, 0, 0, 0, 2.0)).result == FAILED  # param7 too
    with gcs.conn.subscribe({"MESSAGE_INTERVAL"}) as sub:
        ack = await gcs.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
        interval = await sub.get(2.0)
    assert ack.result == ACCEPTED and interval.interval_us == 10_000


async def test_telemetry_timestamps_are_exact_multiples_in_sim_time(px4) -> None:
    veh, gcs = px4
    with gcs.conn.subscribe({"LOCAL_POSITION_NED", "HIGHRES_IMU"}, maxsize=10_000) as sub:
        await veh.clock.sleep(1.0)
        msgs = []
        while (m := sub.get_nowait()) is not None:
            msgs.append(m)
    lpn = [m.time_boot_ms for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    imu = [m.time_usec for m in msgs if m.get_type() == "HIGHRES_IMU"]
    # 30 Hz = 33333 µs: at the first 1 ms step at or after k·33333 µs.
    assert all(math.ceil(k * 33333 / 1000) == t for k, t in ((round(t * 1000 / 33333), t) for t in lpn))
    assert all(t % 20_000 == 0 for t in imu) and len(imu) >= 40  # 50 Hz in µs


async def test_request_message_and_capabilities(px4) -> None:
    veh, gcs = px4
    nan = math.nan
    with gcs.conn.subscribe({"AUTOPILOT_VERSION"}) as sub:  # MAVSDK's request: unused params NaN
        assert (await gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148, *[nan] * 6)).result == ACCEPTED
        ver = await sub.get(2.0)
    caps = ver.capabilities
    for bit in (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE):
        assert caps & bit
    assert ver.flight_sw_version >> 16 == 0x0110  # 1.16
    with gcs.conn.subscribe({"HOME_POSITION"}) as sub:
        assert (await gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242)).result == ACCEPTED
        home = await sub.get(2.0)
    assert home.latitude == round(veh.config.home.lat_deg * 1e7)
    assert (await gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 24)).result == DENIED  # not a stream here
    assert (await gcs.command(4242)).result == UNSUPPORTED  # unknown command
    with gcs.conn.subscribe({"AUTOPILOT_VERSION"}) as sub:  # legacy request, broadcast target allowed
        assert (await gcs.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, target=(0, 0))).result == 0
        await sub.get(2.0)


async def test_set_mode_message_and_timesync(px4) -> None:
    veh, gcs = px4
    with gcs.conn.subscribe({"COMMAND_ACK"}) as sub:
        gcs.send(gcs.mav.set_mode_encode(1, 1, 6 << 16))  # SET_MODE → Commander's DO_SET_MODE
        ack = await sub.get(2.0)
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_DO_SET_MODE, ACCEPTED) and veh.mode == "OFFBOARD"
    with gcs.conn.subscribe({"TIMESYNC"}, lambda m: m.tc1 != 0) as sub:
        gcs.send(gcs.mav.timesync_encode(0, 123456789))
        ts = await sub.get(2.0)
    assert ts.ts1 == 123456789 and ts.tc1 % 1_000_000 == 0 and abs(ts.tc1 / 1e9 - veh.sim_time_s) < 0.1


async def test_params_round_trip_int32_bytewise(px4) -> None:
    veh, gcs = px4
    v = await gcs.param_get("COM_OBL_RC_ACT")
    assert v.param_type == mavlink.MAV_PARAM_TYPE_INT32 and int_of_float_bits(v.param_value) == 0
    v = await gcs.param_set("COM_OBL_RC_ACT", float_bits_of_int(5), mavlink.MAV_PARAM_TYPE_INT32)
    assert int_of_float_bits(v.param_value) == 5 and veh.personality.param("COM_OBL_RC_ACT") == 5
    v = await gcs.param_set("COM_OF_LOSS_T", 2.5, mavlink.MAV_PARAM_TYPE_REAL32)
    assert v.param_value == 2.5 and v.param_type == mavlink.MAV_PARAM_TYPE_REAL32
    # A type mismatch or an unknown name gets no reply at all (mavlink_parameters.cpp).
    gcs.send(gcs.mav.param_set_encode(1, 1, b"COM_OBL_RC_ACT", 4.0, mavlink.MAV_PARAM_TYPE_REAL32))
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1))
    with pytest.raises(TimeoutError):
        await gcs.recv("PARAM_VALUE", 0.3)
    assert veh.personality.param("COM_OBL_RC_ACT") == 5
    with gcs.conn.subscribe({"PARAM_VALUE"}, maxsize=100) as sub:
        gcs.send(gcs.mav.param_request_list_encode(1, 1))
        first = await sub.get(2.0)
        rest = [await sub.get(2.0) for _ in range(len(veh.personality.params))]
    assert first.param_id == "_HASH_CHECK" and first.param_type == mavlink.MAV_PARAM_TYPE_UINT32
    assert [m.param_index for m in rest] == list(range(len(rest))) and rest[0].param_count == len(rest)
    assert {m.param_id for m in rest} >= {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "COM_DISARM_PRFLT"}


async def test_com_of_loss_t_parameter_is_honoured(px4) -> None:
    veh, gcs = px4
    await gcs.param_set("COM_OF_LOSS_T", 0.3, mavlink.MAV_PARAM_TYPE_REAL32)
    await fly_offboard(veh, gcs)
    await gcs.stop_stream()
    await veh.clock.sleep(0.5)
    fs = veh.events_of("failsafe")[0]
    assert fs.t_s - veh.personality.setpoint_t_us * 1e-6 == pytest.approx(0.3, abs=0.0011)


async def test_telemetry_content(px4) -> None:
    veh, gcs = px4
    imu = await gcs.recv("HIGHRES_IMU")
    assert imu.zacc == pytest.approx(-9.81, abs=1e-6) and abs(imu.xacc) < 1e-9  # at rest: −g on z (FRD)
    ess = await gcs.recv("EXTENDED_SYS_STATE")
    assert ess.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    gpi = await gcs.recv("GLOBAL_POSITION_INT")
    assert (gpi.lat, gpi.lon, gpi.alt, gpi.relative_alt) == (473977420, 85455940, 488000, 0)
    st = await gcs.recv("SYS_STATUS")
    health_bits = 1 | 2 | 4 | 32 | mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert st.onboard_control_sensors_health & health_bits == health_bits
    assert st.voltage_battery == 16000
    bat = await gcs.recv("BATTERY_STATUS", 5.0)
    assert bat.voltages[:5] == [4000, 4000, 4000, 4000, 65535]
    await fly_offboard(veh, gcs)
    ess = await gcs.recv("EXTENDED_SYS_STATE")
    assert ess.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    odo = await gcs.recv("ODOMETRY")
    assert (odo.frame_id, odo.child_frame_id) == (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD)
    assert odo.z < -1.0 and abs(odo.vx) < 0.5  # climbing straight up; velocity in body FRD
