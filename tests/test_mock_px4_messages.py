"""PX4's messages outside pymavlink's ardupilotmega dialect (ids 8, 380, 410, 411, 436) and the mode
after a landing disarm, as the real SITL showed them (../shared/sitl/px4-sih-*.mcap)."""

from __future__ import annotations

import base64
import collections
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.mavlink.codec import split_frames, x25crc
from offboard.mavlink.dialect import mavlink as dialect
from offboard.mavlink.transport import Chunk
from offboard.recording.reader import McapRecording
from sitl_mock import extra_messages as xm
from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle

SITL = Path(__file__).resolve().parents[1] / ".." / "shared" / "sitl"
ACCEPTED = 0
OFFBOARD = 393216
EXTRA = (8, 380, 410, 411, 436)


def test_the_classes_are_the_project_dialects() -> None:
    """One definition of these messages: the codec's dialect (its builder is checked against pymavlink's
    generated classes in tests/test_dialect.py); pymavlink's own CURRENT_MODE has CRC_EXTRA 193."""
    assert all(dialect.mavlink_map[i] is xm.BY_ID[i] for i in EXTRA)
    assert xm.CURRENT_MODE.crc_extra == 193
    assert xm.EVENT.unpacker.size == 53 and xm.LINK_NODE_STATUS.unpacker.size == 36  # common.xml field sizes


@pytest.mark.skipif(not SITL.is_dir(), reason="../shared/sitl (real SITL recordings) not present")
def test_every_frame_a_real_px4_sent_with_these_ids_carries_our_checksum() -> None:
    checked: collections.Counter[int] = collections.Counter()
    for path in sorted(SITL.glob("px4-sih-*.mcap"))[:2]:
        for m in McapRecording(path).messages(["/mavlink/in"]):
            for f in split_frames(base64.b64decode(m.data["data"])) or []:
                mid = f[7] | f[8] << 8 | f[9] << 16 if f[0] == 0xFD else -1
                if mid in EXTRA:
                    n = f[1]
                    assert x25crc(f[1:10 + n], xm.BY_ID[mid].crc_extra) == f[10 + n] | f[11 + n] << 8, mid
                    checked[mid] += 1
    assert set(checked) == set(EXTRA) and min(checked.values()) >= 10


async def test_the_px4_personality_streams_them_and_returns_to_offboard_after_a_landing_disarm() -> None:
    cfg, p_vehicle, p_client = mock_config("px4", vehicle="quad-x")
    frames: list[tuple[float, int, bytes]] = []
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs:
        async with MockVehicle(cfg) as veh:
            dispatch = gcs.conn.dispatch

            def tap(chunk: Chunk) -> None:
                for f in split_frames(chunk.data) or []:
                    if f[0] == 0xFD and (mid := f[7] | f[8] << 8 | f[9] << 16) in EXTRA:
                        frames.append((veh.sim_time_s, mid, f[10:10 + f[1]]))
                dispatch(chunk)

            gcs.conn.rx_interceptor = tap
            await veh.clock.sleep_until(1.0)
            gcs.send(gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            await veh.clock.sleep_until(12.0)
            counts = collections.Counter(mid for t, mid, _ in frames if 0.0 < t <= 12.0)
            # 1 Hz, 0.5 Hz, every 3 s, 0.5 Hz (config/mock/px4.yaml, as observed); EVENT: the
            # arming-check report (5 events, disarmed) when this client first spoke.
            assert counts[8] == pytest.approx(12, abs=1) and counts[380] == pytest.approx(6, abs=1)
            assert counts[411] == pytest.approx(4, abs=1) and counts[436] == pytest.approx(6, abs=1)
            assert counts[410] == 5
            mode = [xm.decode_payload(436, p) for t, mid, p in frames if mid == 436][-1]
            assert mode == {"custom_mode": 50593792, "intended_custom_mode": 50593792, "standard_mode": 0}
            node = [xm.decode_payload(8, p) for t, mid, p in frames if mid == 8][-1]
            assert 10_000 <= node["timestamp"] <= 12_000 and node["tx_rate"] > 1000 and node["messages_sent"] > 500

            # OFFBOARD flight, then NAV_LAND: "Disarmed by landing" returns the intention to OFFBOARD.
            await gcs.start_stream(veh.clock, 0.02, (0.0, 0.0, 0.0), 0.6)
            await veh.clock.sleep(0.2)
            assert await gcs.set_mode(6) == ACCEPTED and await gcs.arm() == ACCEPTED
            await veh.clock.sleep(2.0)
            assert (await gcs.command(mavlink.MAV_CMD_NAV_LAND, *[math.nan] * 7)).result == ACCEPTED
            await gcs.stop_stream()
            await veh.clock.sleep(1.0)
            assert veh.mode == "AUTO.LAND"
            seq_before = max(xm.decode_payload(410, p)["sequence"] for t, mid, p in frames if mid == 410)
            while veh.armed:
                await veh.clock.sleep(0.5)
                assert veh.sim_time_s < 60.0
            hb = await gcs.recv("HEARTBEAT")
            assert (hb.custom_mode, hb.base_mode, hb.system_status) == (OFFBOARD, 0x01, 0)  # observed
            assert veh.mode == "OFFBOARD" and ("statustext", "Disarmed by landing") in \
                [(e.kind, e.detail) for e in veh.events]
            ids = [xm.decode_payload(410, p)["id"] for t, mid, p in frames if mid == 410]
            for event_id in (26266355, 21054825, 20099806, 26622124):  # OFFBOARD, armed, LAND, landed
                assert event_id in ids
            await veh.clock.sleep(3.5)
            seq = [xm.decode_payload(411, p)["sequence"] for t, mid, p in frames if mid == 411][-1]
            assert seq > seq_before and seq == max(xm.decode_payload(410, p)["sequence"]
                                                   for t, mid, p in frames if mid == 410)
            assert await gcs.set_mode(4, 3) == ACCEPTED  # a mode change: STANDBY again
            hb = await gcs.recv("HEARTBEAT", predicate=lambda m: m.custom_mode == 50593792)
            assert hb.system_status == 3
