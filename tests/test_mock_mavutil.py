"""pymavlink's ``mavutil`` drives the mock the way a ground-station script would (blocking calls,
so the script runs in a worker thread while the mock runs on the event loop at 8× real time)."""

from __future__ import annotations

import asyncio
import os
import time
from typing import Any

import pytest
from pymavlink import mavutil

from sitl_mock.testing import mock_config
from sitl_mock.vehicle import MockVehicle

HOLD = 4 << 16 | 3 << 24
OFFBOARD = 6 << 16
SAFETY_ARMED = 128


def ground_station_script(port: int, key: bytes | None = None) -> dict[str, Any]:
    """Connect, arm, fly attitude-rate offboard, Hold, land, wait for the disarm; return what was seen.

    With *key*, pymavlink signs everything it sends (link id 5) and, having no
    ``allow_unsigned_callback``, rejects any frame from the vehicle that is not validly signed.
    """
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    seen: dict[str, Any] = {"acks": {}, "min_z": 0.0, "attitude": 0, "signed": 0, "unsigned": 0, "sent": 0}
    if key is not None:
        m.setup_signing(key, sign_outgoing=True, link_id=5)
    try:
        hb = m.wait_heartbeat(timeout=5)
        assert hb is not None, "no heartbeat"
        seen["autopilot"], seen["sysid"] = hb.autopilot, m.target_system

        def pump(seconds: float, thrust: float | None) -> None:
            """Send setpoints at 20 Hz (if *thrust*) and read telemetry for *seconds*."""
            end = time.monotonic() + seconds
            next_sp = 0.0
            while time.monotonic() < end:
                if thrust is not None and time.monotonic() >= next_sp:
                    m.mav.set_attitude_target_send(0, m.target_system, m.target_component, 128, [1, 0, 0, 0],
                                                   0.0, 0.0, 0.0, thrust)
                    seen["sent"] += 1
                    next_sp = time.monotonic() + 0.05
                msg = m.recv_match(blocking=True, timeout=0.01)
                if msg is None:
                    continue
                kind = msg.get_type()
                if kind.startswith("UNKNOWN_"):
                    # Outside this dialect (PX4's ids 8, 380, 410, 411, 436): pymavlink cannot check the
                    # signature of a frame it cannot decode; the frame's signed flag must still be set.
                    seen["signed" if msg.get_msgbuf()[2] & 0x01 else "unsigned"] += 1
                elif kind != "BAD_DATA":
                    seen["signed" if msg.get_signed() else "unsigned"] += 1
                if kind == "LOCAL_POSITION_NED":
                    seen["min_z"] = min(seen["min_z"], msg.z)
                elif kind == "ATTITUDE":
                    seen["attitude"] += 1
                elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                    seen["hb"] = (msg.custom_mode, msg.base_mode)
                elif kind == "COMMAND_ACK":
                    seen["acks"][msg.command] = msg.result

        def command(cmd: int, *params: float, thrust: float | None = None) -> int:
            p = [*params, *[0.0] * (7 - len(params))]
            seen["acks"].pop(cmd, None)
            m.mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
            seen["sent"] += 1
            end = time.monotonic() + 3.0
            while cmd not in seen["acks"] and time.monotonic() < end:
                pump(0.05, thrust)
            return int(seen["acks"].get(cmd, -1))

        pump(0.3, 0.6)
        seen["arm"] = command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, thrust=0.6)
        seen["offboard"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 6, thrust=0.6)
        pump(0.3, 0.6)
        seen["offboard_hb"] = seen.get("hb")
        seen["hold"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3)
        pump(0.5, None)
        seen["hold_hb"] = seen.get("hb")
        seen["land"] = command(mavutil.mavlink.MAV_CMD_NAV_LAND)
        end = time.monotonic() + 20.0
        while time.monotonic() < end and (seen.get("hb", (0, SAFETY_ARMED))[1] & SAFETY_ARMED):
            pump(0.2, None)
        seen["final_hb"] = seen.get("hb")
    finally:
        m.close()
    return seen


async def test_mavutil_ground_station_script() -> None:
    cfg, _, p_client = mock_config(speedup=8.0)
    async with MockVehicle(cfg) as veh:
        seen = await asyncio.to_thread(ground_station_script, p_client)
        assert not veh.armed and veh.truth.landed
    assert (seen["autopilot"], seen["sysid"]) == (mavutil.mavlink.MAV_AUTOPILOT_PX4, 1)
    assert (seen["arm"], seen["offboard"], seen["hold"], seen["land"]) == (0, 0, 0, 0)
    assert seen["offboard_hb"] == (OFFBOARD, 0x81)
    assert seen["hold_hb"] == (HOLD, 0x9D)
    assert seen["min_z"] < -2.0 and seen["attitude"] > 100
    assert not seen["final_hb"][1] & SAFETY_ARMED


async def test_signed_mavutil_ground_station_script(monkeypatch: pytest.MonkeyPatch) -> None:
    """pymavlink as the signed peer of a mock that requires signing: the whole flight works."""
    key = bytes(range(32))
    monkeypatch.setenv("MOCK_TEST_KEY", key.hex())
    cfg, _, p_client = mock_config(speedup=8.0, sets=["signing.key_env=MOCK_TEST_KEY", "signing.require=true"])
    async with MockVehicle(cfg) as veh:
        seen = await asyncio.to_thread(ground_station_script, p_client, key)
        assert not veh.armed and veh.truth.landed
        codecs = [link.conn.codec for link in veh.links]
        assert all(c.signing_required for c in codecs)
        # Every setpoint and command the script sent arrived with a good signature, none was dropped.
        assert sum(c.mav.signing.goodsig_count for c in codecs) == seen["sent"] >= 10
        assert veh.counters.bad_frame_reasons == {}
    assert (seen["arm"], seen["offboard"], seen["hold"], seen["land"]) == (0, 0, 0, 0)
    assert seen["offboard_hb"] == (OFFBOARD, 0x81) and seen["hold_hb"] == (HOLD, 0x9D)
    assert seen["min_z"] < -2.0 and seen["attitude"] > 100
    assert not seen["final_hb"][1] & SAFETY_ARMED
    assert seen["unsigned"] == 0 and seen["signed"] > 300  # every frame the vehicle sent was signed
    assert key.hex() not in repr(seen) and os.environ["MOCK_TEST_KEY"] == key.hex()
