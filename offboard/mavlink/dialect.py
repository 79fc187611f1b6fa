"""The MAVLink dialect this project decodes and encodes with: pymavlink's ``all`` plus four messages.

``all`` is pymavlink's union of the dialects it generates — ``common`` and ``development`` (what
PX4 speaks), ``ardupilotmega`` (ArduPilot), and the rest — built by pymavlink without id clashes,
so one dialect serves both autopilots and the daemon can decode a vehicle's traffic before it
knows which autopilot it is. The messages we send are the same bytes in every one of those
dialects (same fields, same CRC_EXTRA).

pymavlink's generated dialects leave out the messages MAVLink marks work-in-progress, and a real
PX4 sends four of them every second: LINK_NODE_STATUS (8), TIME_ESTIMATE_TO_TARGET (380), EVENT
(410), CURRENT_EVENT_SEQUENCE (411) (``../shared/sitl``: counted as bad frames ``UNKNOWN_8`` … before
this). Their definitions (types and names as in MAVLink's ``common.xml``) are in
``wip_messages.xml`` beside this module; pymavlink's own generator parser
(:mod:`pymavlink.generator.mavparse`) computes their wire order and CRC_EXTRA, and the classes are
built as ``mavgen_python`` builds them and added to the dialect's message map (``setdefault``: a
pymavlink that defines them wins), so pymavlink's parser and the codec's fast path both know them.
Ids still unknown after that are counted by the codec as "unknown message id", apart from CRC and
framing errors (:mod:`offboard.mavlink.codec`).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import all as mavlink
from pymavlink.generator import mavparse

WIP_XML = Path(__file__).with_name("wip_messages.xml")

#: struct format letter per MAVLink base type (mavgen_python's ``mavfmt``).
_FMT = {"float": "f", "double": "d", "char": "c", "int8_t": "b", "uint8_t": "B", "uint8_t_mavlink_version": "B",
        "int16_t": "h", "uint16_t": "H", "int32_t": "i", "uint32_t": "I", "int64_t": "q", "uint64_t": "Q"}


def _fmt(field: Any) -> str:
    if field.array_length:
        return f"{field.array_length}{'s' if field.type == 'char' else _FMT[field.type]}"
    return _FMT[field.type]


def _build(m: Any) -> type:
    """A message class for parsed message *m*, with the attributes ``mavgen_python`` generates
    (the ones pymavlink's ``decode`` and this project's codec read)."""
    fmt = "<" + "".join(_fmt(f) for f in m.ordered_fields)
    orders = [m.ordered_fieldnames.index(n) for n in m.fieldnames]
    lengths = [0] * len(m.fieldnames)
    for i in range(len(m.fieldnames)):
        lengths[orders[i]] = m.fieldlengths[i]
    array_lengths = [f.array_length for f in m.ordered_fields]
    fieldnames = list(m.fieldnames)
    wire = [(f.name, f.type == "char", f.array_length) for f in m.ordered_fields]
    name_upper = m.name.upper()

    def __init__(self: Any, *args: Any) -> None:
        if len(args) != len(fieldnames):
            raise TypeError(f"{name_upper} takes {len(fieldnames)} fields, got {len(args)}")
        mavlink.MAVLink_message.__init__(self, cls.id, cls.msgname)
        self._fieldnames = fieldnames
        self._instance_field = None
        self._instance_offset = -1
        for (name, ftype), value in zip(zip(fieldnames, m.fieldtypes, strict=True), args, strict=True):
            if ftype == "char":
                setattr(self, f"_{name}_raw", value)
                value = value.split(b"\x00", 1)[0].decode("ascii", errors="replace")
            setattr(self, name, value)

    def pack(self: Any, mav: Any, force_mavlink1: bool = False) -> bytes:
        values: list[Any] = []
        for name, is_char, n in wire:
            if is_char:
                values.append(getattr(self, f"_{name}_raw"))
            elif n:
                values.extend(getattr(self, name)[:n])
            else:
                values.append(getattr(self, name))
        return self._pack(mav, self.crc_extra, self.unpacker.pack(*values),  # type: ignore[no-any-return]
                          force_mavlink1=force_mavlink1)

    cls = type(f"MAVLink_{m.name.lower()}_message", (mavlink.MAVLink_message,), {
        "__doc__": m.description.strip(), "id": m.id, "msgname": name_upper, "fieldnames": fieldnames,
        "ordered_fieldnames": list(m.ordered_fieldnames), "fieldtypes": list(m.fieldtypes),
        "fielddisplays_by_name": {}, "fieldenums_by_name": {},
        "fieldunits_by_name": {f.name: f.units for f in m.fields if f.units},
        "native_format": bytearray(fmt.encode()), "orders": orders, "lengths": lengths,
        "array_lengths": array_lengths, "crc_extra": m.crc_extra, "unpacker": struct.Struct(fmt),
        "instance_field": None, "instance_offset": -1, "__init__": __init__, "pack": pack,
    })
    return cls


def wip_messages(path: Path = WIP_XML) -> dict[int, type]:
    """The message classes defined in *path* (a MAVLink XML file), by id."""
    xml = mavparse.MAVXML(str(path), mavparse.PROTOCOL_2_0)
    return {m.id: _build(m) for m in xml.message}


#: The classes this module added (id → class); the dialect's map has them from import on.
ADDED: dict[int, type] = {}
for _id, _cls in wip_messages().items():
    if _id not in mavlink.mavlink_map:
        mavlink.mavlink_map[_id] = _cls
        ADDED[_id] = _cls

__all__ = ["ADDED", "mavlink", "wip_messages"]
