"""pymavlink's generated ``ardupilotmega`` dialect (a superset of ``common``) as a sans-IO codec.

MAVLink 2 is used for everything sent (the v2 dialect module always packs v2 frames); MAVLink 1
and 2 frames are both decoded. Frames that fail (bad CRC, bad length, unknown id) are counted per
reason and dropped — never raised to the caller.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAVLinkMessage = mavlink.MAVLink_message


@dataclass
class CodecStats:
    frames_ok: int = 0
    frames_bad: int = 0
    bad_reasons: collections.Counter[str] = field(default_factory=collections.Counter)


class MavCodec:
    """Encoder/decoder for one link. ``mav`` exposes pymavlink's ``*_encode`` message factories."""

    def __init__(self, system_id: int, component_id: int) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.stats = CodecStats()

    @property
    def system_id(self) -> int:
        return int(self.mav.srcSystem)

    @property
    def component_id(self) -> int:
        return int(self.mav.srcComponent)

    def encode(self, msg: MAVLinkMessage) -> bytes:
        """Pack *msg* as a MAVLink 2 frame with this link's sequence number (and signature)."""
        frame = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256  # pack() itself does not advance the sequence
        self.mav.total_packets_sent += 1
        return frame

    def decode(self, data: bytes, datagram: bool = False) -> list[MAVLinkMessage]:
        """Decode every frame in *data*. For a UDP *datagram*, a partial frame at its end is dropped."""
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception as exc:
            msgs = []
            self._bad(f"parser error: {type(exc).__name__}")
            self._reset()
        out = []
        for m in msgs:
            if isinstance(m, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown):
                self._bad(m.get_type() if isinstance(m, mavlink.MAVLink_unknown) else _reason(m))
            else:
                out.append(m)
        self.stats.frames_ok += len(out)
        if datagram and self.mav.buf_len() > 0:
            self._bad("truncated datagram")
            self._reset()
        return out

    def _bad(self, reason: str) -> None:
        self.stats.frames_bad += 1
        self.stats.bad_reasons[reason] += 1

    def _reset(self) -> None:
        m = self.mav
        m.buf = bytearray()
        m.buf_index = 0
        m.expected_length = mavlink.HEADER_LEN_V1 + 2
        m.have_prefix_error = False


def _reason(bad: Any) -> str:
    text = str(getattr(bad, "reason", "bad data"))
    if "CRC" in text.upper():
        return "bad CRC"
    if "prefix" in text.lower() or "magic" in text.lower():
        return "bad prefix"
    return text.split(":")[0][:40] or "bad data"
