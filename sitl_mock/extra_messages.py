"""MAVLink messages PX4 sends on its API link that pymavlink's ardupilotmega dialect lacks.

A real PX4 SITL (main between v1.16 and v1.17) sends on the 14580/14540 link, besides the dialect's
messages, valid frames with ids 8, 380, 410, 411 and 436 (../shared/sitl/px4-sih-*.mcap,
``/mavlink/in``). They are MAVLink ``common.xml`` messages (mavlink/mavlink
``message_definitions/v1.0/common.xml``; ``<wip/>`` for 8, 380, 410, 411):

* 8 LINK_NODE_STATUS, 380 TIME_ESTIMATE_TO_TARGET, 410 EVENT, 411 CURRENT_EVENT_SEQUENCE — in no
  pymavlink dialect (2.4.50): their classes are built here from the XML field lists;
* 436 CURRENT_MODE — pymavlink's ``development`` dialect has it: that class is used.

A built class has the attributes of a pymavlink generated class (``id``, ``crc_extra``,
``unpacker``, ``ordered_fieldnames`` …), so :class:`offboard.mavlink.codec.MavCodec` encodes it like
any other message (signing included). Wire order and CRC_EXTRA follow ``mavgen``
(``pymavlink/generator/mavparse.py``): fields sorted by type size, largest first (stable);
CRC_EXTRA = low byte ^ high byte of the X.25 CRC of ``"NAME "`` then ``"type name "`` (+ the array
length byte) per field in wire order. The frames a real PX4 sent carry exactly these checksums
(checked in tests/test_mock_px4_messages.py against the recordings).
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20.development import MAVLink_current_mode_message
from pymavlink.generator.mavcrc import x25crc

_FORMATS = {"uint64_t": "Q", "int64_t": "q", "double": "d", "uint32_t": "I", "int32_t": "i", "float": "f",
            "uint16_t": "H", "int16_t": "h", "uint8_t": "B", "int8_t": "b", "char": "s"}
_SIZES = {"uint64_t": 8, "int64_t": 8, "double": 8, "uint32_t": 4, "int32_t": 4, "float": 4,
          "uint16_t": 2, "int16_t": 2, "uint8_t": 1, "int8_t": 1, "char": 1}


def crc_extra_of(name: str, wire_fields: list[tuple[str, str, int]]) -> int:
    """mavgen's CRC_EXTRA of message *name* with fields (type, name, array length) in wire order."""
    crc = x25crc((name + " ").encode())
    for ftype, fname, length in wire_fields:
        crc.accumulate_str(ftype + " ")
        crc.accumulate_str(fname + " ")
        if length:
            crc.accumulate([length])
    return (crc.crc & 0xFF) ^ (crc.crc >> 8)


def message_class(msg_id: int, name: str, fields: list[tuple[str, str, int]]) -> type:
    """A pymavlink-style message class for *fields* (type, name, array length; declaration order,
    no extension fields)."""
    wire = sorted(fields, key=lambda f: -_SIZES[f[0]])  # stable: equal sizes keep declaration order
    decl_names = [f[1] for f in fields]
    fmt = "<" + "".join(f"{n}{_FORMATS[t]}" if n and t != "char" else (f"{n}s" if t == "char" else _FORMATS[t])
                        for t, _, n in wire)
    unpacker = struct.Struct(fmt)
    crc_extra = crc_extra_of(name, wire)
    wire_names = [f[1] for f in wire]
    arrays = {f[1]: f[2] for f in fields if f[2] and f[0] != "char"}

    def __init__(self: Any, *args: Any) -> None:
        mavlink.MAVLink_message.__init__(self, msg_id, name)
        self._fieldnames = decl_names
        self._instance_field = None
        self._instance_offset = -1
        for fname, value in zip(decl_names, args, strict=True):
            setattr(self, fname, value)

    def pack(self: Any, mav: Any, force_mavlink1: bool = False) -> bytes:
        values: list[Any] = []
        for fname in wire_names:
            value = getattr(self, fname)
            if fname in arrays:
                values += list(value)[:arrays[fname]] + [0] * (arrays[fname] - len(value))
            else:
                values.append(value)
        return self._pack(mav, crc_extra, unpacker.pack(*values), force_mavlink1=force_mavlink1)  # type: ignore[no-any-return]

    attrs = {
        "id": msg_id, "msgname": name, "fieldnames": decl_names, "ordered_fieldnames": wire_names,
        "fieldtypes": [f[0] for f in fields], "fielddisplays_by_name": {}, "fieldenums_by_name": {},
        "fieldunits_by_name": {}, "native_format": bytearray(fmt.encode()),
        "orders": [wire_names.index(n) for n in decl_names],
        "lengths": [f[2] if f[2] and f[0] != "char" else 1 for f in wire],
        "array_lengths": [f[2] for f in wire], "crc_extra": crc_extra, "unpacker": unpacker,
        "instance_field": None, "instance_offset": -1, "__init__": __init__, "pack": pack,
    }
    return type(f"MAVLink_{name.lower()}_message", (mavlink.MAVLink_message,), attrs)


#: common.xml message 8 (wip): the link's node status.
LINK_NODE_STATUS = message_class(8, "LINK_NODE_STATUS", [
    ("uint64_t", "timestamp", 0), ("uint8_t", "tx_buf", 0), ("uint8_t", "rx_buf", 0), ("uint32_t", "tx_rate", 0),
    ("uint32_t", "rx_rate", 0), ("uint16_t", "rx_parse_err", 0), ("uint16_t", "tx_overflows", 0),
    ("uint16_t", "rx_overflows", 0), ("uint32_t", "messages_sent", 0), ("uint32_t", "messages_received", 0),
    ("uint32_t", "messages_lost", 0)])
#: common.xml message 380 (wip): time estimates, s (−1: none).
TIME_ESTIMATE_TO_TARGET = message_class(380, "TIME_ESTIMATE_TO_TARGET", [
    ("int32_t", "safe_return", 0), ("int32_t", "land", 0), ("int32_t", "mission_next_item", 0),
    ("int32_t", "mission_end", 0), ("int32_t", "commanded_action", 0)])
#: common.xml message 410 (wip): one event of PX4's events interface.
EVENT = message_class(410, "EVENT", [
    ("uint8_t", "destination_component", 0), ("uint8_t", "destination_system", 0), ("uint32_t", "id", 0),
    ("uint32_t", "event_time_boot_ms", 0), ("uint16_t", "sequence", 0), ("uint8_t", "log_levels", 0),
    ("uint8_t", "arguments", 40)])
#: common.xml message 411 (wip): the newest event sequence number.
CURRENT_EVENT_SEQUENCE = message_class(411, "CURRENT_EVENT_SEQUENCE", [
    ("uint16_t", "sequence", 0), ("uint8_t", "flags", 0)])
#: common.xml message 436, from pymavlink's development dialect.
CURRENT_MODE = MAVLink_current_mode_message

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
