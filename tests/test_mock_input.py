"""Bad input never crashes the mock: it is ignored or refused with the right COMMAND_ACK, and counted,
while the vehicle keeps flying (here: hovering in Hold after a takeoff)."""

from __future__ import annotations

import math
import socket
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.mavlink.codec import MavCodec
from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle


async def test_bad_input_is_counted_and_the_vehicle_keeps_flying() -> None:
    cfg, p_vehicle, p_client = mock_config("px4")
    async with MockVehicle(cfg) as veh, Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs:
        assert await gcs.arm() == 0
        assert (await gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)).result == 0
        await veh.clock.sleep(6.0)
        assert veh.mode == "AUTO.LOITER"
        hold = veh.truth.pos_ned_m

        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        codec = MavCodec(245, 190)
        good = codec.encode(codec.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        unknown = bytearray(good)
        unknown[7:10] = (42_000).to_bytes(3, "little")  # a message id no dialect knows
        for data in (b"\x00\x01garbage\xff" * 20, bytes(bad_crc), bytes(unknown), good[:9], b"\xfd" * 300):
            raw.sendto(data, ("127.0.0.1", p_vehicle))
        raw.close()

        # Non-finite and out-of-range setpoints (ignored and counted; Hold keeps flying).
        for rates, thrust in (((math.nan, 0, 0), 0.5), ((0, 0, 0), math.inf), ((0, 0, 0), 1.5),
                              ((0, 0, 0), -0.1), ((math.inf, 0, 0), 0.5)):
            gcs.attitude_rates(rates, thrust)
        gcs.attitude_rates((0, 0, 0), 0.5, target=(7, 1))  # another system's setpoint
        gcs.attitude_rates((0, 0, 0), 0.5, type_mask=0, q=(0, 0, 0, 0))  # zero quaternion
        gcs.position_target((math.nan, 0, -3))
        gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))  # a real message the mock does not handle

        # Commands for another sysid get no ACK; broadcast sysid 0 neither (PX4 evaluate_target_ok).
        for target in ((2, 1), (0, 0), (1, 7)):
            gcs.send(gcs.mav.command_long_encode(*target, 400, 0, 0, 0, 0, 0, 0, 0, 0))
        # Nonsense parameters are refused with the PX4 result, not a crash.
        assert (await gcs.command(400, math.nan)).result == 3  # ARM_DISARM p1 NaN: UNSUPPORTED
        assert (await gcs.command(400, 7.0)).result == 3
        assert (await gcs.command(176, 1, 4, 99)).result == 1  # unknown AUTO sub mode
        assert (await gcs.command(511, math.inf, 1e5)).result == 4
        assert (await gcs.command(512, math.nan)).result == 2
        assert (await gcs.command(31000)).result == 3

        await veh.clock.sleep(3.0)
        c = veh.counters
        # pymavlink cannot check the CRC of an id it does not know: the unknown id counts as a bad CRC.
        assert c.bad_frames >= 4 and c.bad_frame_reasons.get("bad CRC", 0) >= 2
        assert c.ignored_setpoints == {"non-finite rates": 2, "non-finite thrust": 1, "thrust out of range": 2,
                                       "not for us": 1, "invalid quaternion": 1, "non-finite position target": 1}
        assert c.commands_not_for_us == 3 and c.handler_errors == 0
        assert c.commands_by_result["MAV_RESULT_UNSUPPORTED"] == 3
        assert veh.failed is None and veh.armed and veh.mode == "AUTO.LOITER"
        assert math.dist(veh.truth.pos_ned_m, hold) < 0.2  # still holding where it was


async def test_inject_and_mavlink1_frames_are_handled() -> None:
    cfg, p_vehicle, p_client = mock_config("px4")
    async with MockVehicle(cfg) as veh, Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs:
        # A MAVLink 1 COMMAND_LONG (v1 header) is decoded and answered in MAVLink 2.
        m1 = mavlink.MAVLink(None, 245, 190)
        frame = m1.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(m1, force_mavlink1=True)
        with gcs.conn.subscribe({"COMMAND_ACK"}) as sub:
            veh.inject(bytes(frame))
            ack = await sub.get(2.0)
        assert ack.result == 0 and ack.get_msgbuf()[0] == 0xFD and veh.armed
        veh.inject(struct.pack("<B", 0xFE) + b"\x09" + b"\x00" * 20)  # broken v1 frame
        assert veh.counters.bad_frames >= 1 and veh.failed is None
