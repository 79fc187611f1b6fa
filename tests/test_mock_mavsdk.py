"""A real MAVLink client that nobody here wrote — MAVSDK 4.1 (the ``mavsdk`` wheel) — flies the mock.

Wall-clock bound: MAVSDK's timeouts (0.5 s × 4 per command, 3 s heartbeat) are wall time, so the
mock runs at a modest speedup (4×): MAVSDK's 20 Hz setpoint resend is then 5 Hz simulated, well
inside COM_OF_LOSS_T = 1 s.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from sitl_mock.testing import mock_config
from sitl_mock.vehicle import MockVehicle

mavsdk = pytest.importorskip("mavsdk")

SPEEDUP = 4.0


async def _until(veh: MockVehicle, cond, sim_timeout_s: float) -> None:
    """Wait (polling in simulated time) until *cond()* holds; fail after *sim_timeout_s*."""
    end = veh.sim_time_s + sim_timeout_s
    while not cond():
        assert veh.sim_time_s < end, f"timed out at t = {veh.sim_time_s:.2f} s, mode {veh.mode}"
        await veh.clock.sleep(0.05)


async def test_mavsdk_arms_flies_rates_holds_lands_and_disarms() -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import AttitudeRate, OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    wall0 = time.monotonic()
    cfg, _, p_client = mock_config(speedup=SPEEDUP)
    async with MockVehicle(cfg) as veh:
        mcfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(mcfg) as m:
            await m.add_any_connection(f"udpin://127.0.0.1:{p_client}")
            system = await m.first_autopilot(timeout_s=10.0)
            assert system is not None
            act, off, tel = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)

            await act.arm()
            assert veh.armed and veh.mode == "AUTO.LOITER"
            # Thrust 0.6 > hover 0.5, zero body rates: a straight climb in attitude-rate offboard.
            await off.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.6))
            await off.start()
            assert veh.mode == "OFFBOARD"
            await _until(veh, lambda: veh.truth.pos_ned_m[2] < -2.0, 10.0)
            # A yaw-rate setpoint: 30 deg/s about body z (FRD, deg/s in MAVSDK's AttitudeRate).
            await off.set_attitude_rate(AttitudeRate(0.0, 0.0, 30.0, 0.5))
            await _until(veh, lambda: abs(veh.truth.omega_frd_rad_s[2] - math.radians(30.0)) < 0.05, 3.0)

            await asyncio.sleep(0.6)  # let the cached telemetry catch up (wall clock: MAVSDK's side)
            att = await tel.attitude_euler()
            pos = await tel.position()
            truth = veh.truth
            assert abs(att.roll_deg) < 5.0 and abs(att.pitch_deg) < 5.0
            assert pos.relative_altitude_m > 2.0
            assert abs(pos.relative_altitude_m + truth.pos_ned_m[2]) < 2.0  # positive up vs NED z
            assert abs(pos.latitude_deg - cfg.home.lat_deg) < 1e-4

            await off.stop()  # MAVSDK: stop the stream, DO_SET_MODE AUTO.LOITER (Hold)
            assert veh.mode == "AUTO.LOITER" and veh.armed
            z_hold = veh.truth.pos_ned_m[2]
            await veh.clock.sleep(2.0)
            assert veh.mode == "AUTO.LOITER"  # no offboard failsafe once out of OFFBOARD
            assert abs(veh.truth.vel_ned_m_s[2]) < 1.0 and veh.truth.pos_ned_m[2] < z_hold + 1.5

            await act.land()  # NAV_LAND, all params NaN
            assert veh.mode == "AUTO.LAND"
            await _until(veh, lambda: not veh.armed, 40.0)
            await asyncio.sleep(0.5)
            assert not await tel.armed()
    kinds = [(e.kind, e.detail) for e in veh.events if e.kind in ("mode", "arming")]
    assert ("mode", "OFFBOARD") in kinds and ("mode", "AUTO.LAND") in kinds
    # PX4's UserModeIntention: after the disarm, back to the last mode chosen that allows arming (Hold).
    assert kinds[-2:] == [("arming", "disarmed (landing)"), ("mode", "AUTO.LOITER")]
    assert veh.counters.commands_by_result.get("MAV_RESULT_ACCEPTED", 0) >= 4
    assert time.monotonic() - wall0 < 30.0
