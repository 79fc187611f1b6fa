"""The MAVSDK-style telemetry iterators against the mock vehicle (free-running, fast)."""

from __future__ import annotations

import asyncio

import pytest

from offboard.daemon.telemetry import Telemetry
from offboard.mavlink.connection import MavConnection
from sitl_mock.testing import mock_config
from sitl_mock.vehicle import MockVehicle


async def test_telemetry_iterators() -> None:
    cfg, _, p_client = mock_config("px4", sets=["initial.position_ned_m=[1.0, 2.0, 0.0]",
                                                        "initial.yaw_deg=90.0"], speedup=20.0)
    async with MavConnection(f"udpin:127.0.0.1:{p_client}", 1, 191) as conn, MockVehicle(cfg):
        tel = Telemetry(conn, target_system=1)
        async for mode in tel.flight_mode():
            assert mode == "AUTO.LOITER"  # PX4 boots in Hold
            break
        async for armed in tel.armed():
            assert armed is False
            break
        async for pos in tel.position_velocity_ned():
            assert (pos.north_m, pos.east_m) == pytest.approx((1.0, 2.0), abs=1e-6)
            break
        async for att in tel.attitude_euler():
            assert att.yaw_deg == pytest.approx(90.0, abs=1e-3)
            break
        async for ts in tel.states():
            # NED (1, 2, 0) is ENU (2, 1, 0); NED heading 90° (east) is ENU yaw 0.
            assert ts.state.pos_enu_m[:2] == pytest.approx((2.0, 1.0), abs=1e-6)
            assert ts.state.euler_rad[2] == pytest.approx(0.0, abs=1e-5)
            break
        await asyncio.sleep(0.05)  # asyncio finalizes abandoned async generators (aclose) on its loop
        assert not conn._subs  # every iterator closed its subscription
