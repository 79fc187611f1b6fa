"""MAVLink messages PX4 sends on its API link that pymavlink's ardupilotmega dialect lacks.

A real PX4 SITL (main between v1.16 and v1.17) sends on the 14580/14540 link, besides the dialect's
messages, valid frames with ids 8, 380, 410, 411 and 436 (../shared/sitl/px4-sih-*.mcap,
``/mavlink/in``). They are MAVLink ``common.xml`` messages (``<wip/>`` for 8, 380, 410, 411):

* 8 LINK_NODE_STATUS, 380 TIME_ESTIMATE_TO_TARGET, 410 EVENT, 411 CURRENT_EVENT_SEQUENCE — in no
  pymavlink dialect (2.4.50);
* 436 CURRENT_MODE — in pymavlink's ``development`` dialect.

The classes are the project dialect's (:mod:`offboard.mavlink.dialect`: built from
``offboard/mavlink/wip_messages.xml`` by pymavlink's generator parser, or pymavlink's own), so the
codec encodes and decodes them like any other message (signing included). The frames a real PX4 sent
carry exactly their checksums (tests/test_mock_px4_messages.py, tests/test_dialect.py).
"""

from __future__ import annotations

from typing import Any

from offboard.mavlink.dialect import mavlink

#: common.xml message 8 (wip): the link's node status.
LINK_NODE_STATUS = mavlink.mavlink_map[8]
#: common.xml message 380 (wip): time estimates, s (−1: none).
TIME_ESTIMATE_TO_TARGET = mavlink.mavlink_map[380]
#: common.xml message 410 (wip): one event of PX4's events interface.
EVENT = mavlink.mavlink_map[410]
#: common.xml message 411 (wip): the newest event sequence number.
CURRENT_EVENT_SEQUENCE = mavlink.mavlink_map[411]
#: common.xml message 436 (pymavlink's development dialect, in ``all``).
CURRENT_MODE = mavlink.mavlink_map[436]

#: Message id → class, for decoding recordings and tests.
BY_ID: dict[int, type] = {c.id: c for c in (LINK_NODE_STATUS, TIME_ESTIMATE_TO_TARGET, EVENT,  # type: ignore[attr-defined]
                                            CURRENT_EVENT_SEQUENCE, CURRENT_MODE)}
ID_BY_NAME: dict[str, int] = {c.msgname: i for i, c in BY_ID.items()}  # type: ignore[attr-defined]


def decode_payload(msg_id: int, payload: bytes) -> dict[str, Any]:
    """The fields of a frame's payload (MAVLink 2 trailing zeros restored) of one of these ids."""
    cls = BY_ID[msg_id]
    size = cls.unpacker.size  # type: ignore[attr-defined]
    values = list(cls.unpacker.unpack(payload[:size] + bytes(max(0, size - len(payload)))))  # type: ignore[attr-defined]
    out: dict[str, Any] = {}
    i = 0
    for fname, length, ftype in zip(cls.ordered_fieldnames, cls.array_lengths,  # type: ignore[attr-defined]
                                    [cls.fieldtypes[cls.fieldnames.index(n)]  # type: ignore[attr-defined]
                                     for n in cls.ordered_fieldnames], strict=True):  # type: ignore[attr-defined]
        if length and ftype != "char":
            out[fname] = values[i:i + length]
            i += length
        else:
            out[fname] = values[i]
            i += 1
    return out
