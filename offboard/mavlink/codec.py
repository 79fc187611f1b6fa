"""The project's MAVLink dialect (:mod:`offboard.mavlink.dialect`: pymavlink's ``all``, which holds
``common``, ``development`` and ``ardupilotmega``, plus the work-in-progress messages PX4 sends) as a
sans-IO codec.

MAVLink 2 is used for everything sent (the v2 dialect module always packs v2 frames); MAVLink 1
and 2 frames are both decoded. Frames that fail are dropped — never raised to the caller — and
counted: a message id the dialect does not know in ``stats.frames_unknown`` / ``stats.unknown_ids``
(per id: valid traffic we cannot read), everything else (bad CRC, bad length or prefix, truncated,
bad signature) in ``stats.frames_bad`` / ``stats.bad_reasons``.

**Speed.** pymavlink computes the frame CRC in a pure-Python byte loop unless the optional
``fastcrc`` package is installed, and its ``pack()`` builds a header object and several buffers per
message; at the mock's 1000 messages per simulated second that dominated a lockstep frame. So
:meth:`MavCodec.encode` packs unsigned frames itself from the dialect's own tables (struct format,
wire field order, CRC_EXTRA) with the CRC from :func:`x25crc` (C speed through
``binascii.crc_hqx``), byte for byte what ``msg.pack()`` produces (unlike ``pack()`` it leaves the message object
untouched: nothing here reads a sent message's buffer); :meth:`MavCodec.packer` goes one step
further for hot telemetry and packs straight from field values, with no message object at all.
:meth:`MavCodec.decode` cuts a buffer of whole, unsigned, known, CRC-valid frames itself and builds
the same message objects pymavlink's ``decode()`` does, skipping its byte-by-byte parser state
machine; a frame with an unknown id is counted as such, one with a bad CRC with pymavlink's reason, and
anything else (garbage, partial or signed frames) goes to pymavlink as before (a datagram of whole
frames frame by frame), so errors are counted with the same reasons. Signed links keep pymavlink's path.

**Source filter.** With :attr:`MavCodec.accept_sources` set (the daemon sets it to its vehicle's
autopilot once it is connected), a frame from any other (system, component) is dropped after
reading its header — before the CRC check, the unpacking and the message object — and counted in
``stats.filtered`` / ``stats.filtered_by_system``: a flood of unrelated traffic on the port costs
a few byte reads per frame. That cheap path needs a datagram of whole frames (UDP); frames that
pymavlink's parser returns (byte streams, garbage around frames, signed links) are filtered after
decoding, with the same counts. Counters stay bounded whatever arrives: at most 256 systems, and
at most :data:`MAX_BAD_REASONS` distinct reasons (past that many the rest are counted as ``"other"``)
and as many distinct unknown ids (the rest under id ``-1``).
"""

from __future__ import annotations

import collections
import operator
import time
from binascii import crc_hqx
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from offboard.mavlink.dialect import mavlink

MAVLinkMessage = mavlink.MAVLink_message

#: Each byte with its bits reversed: MAVLink's CRC-16/MCRF4XX is the bit-reflected form of the
#: CCITT CRC that ``binascii.crc_hqx`` computes in C, so reflecting the input bytes, the initial
#: value and the result turns one into the other.
_REV8 = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def _rev16(v: int) -> int:
    return _REV8[v & 0xFF] << 8 | _REV8[v >> 8]


def x25crc(data: bytes, crc_extra: int) -> int:
    """MAVLink's frame checksum (CRC-16/MCRF4XX, init 0xFFFF) of *data* followed by *crc_extra*."""
    c = crc_hqx(data.translate(_REV8), 0xFFFF)
    return _rev16(crc_hqx(_REV8[crc_extra:crc_extra + 1], c))


class _Layout:
    """One message type's wire layout, taken from pymavlink's generated class."""

    __slots__ = ("_pack_flat", "arrays", "crc_extra", "crc_extra_rev", "declared", "fields", "id_bytes", "in_order",
                 "msg_id", "order", "struct")

    def __init__(self, cls: type) -> None:
        self.msg_id: int = cls.id
        self.crc_extra: int = cls.crc_extra
        self.crc_extra_rev = _REV8[cls.crc_extra:cls.crc_extra + 1]
        self.id_bytes = self.msg_id.to_bytes(3, "little")
        self.struct = cls.unpacker
        decl = list(cls.fieldnames)
        #: Wire order: pymavlink's ordered_fieldnames; arrays other than char[] are flattened.
        wire = list(cls.ordered_fieldnames)
        types = dict(zip(decl, cls.fieldtypes, strict=True))
        # A message object keeps a char[] field's bytes as ``_<name>_raw`` (the attribute is text).
        attrs = [f"_{n}_raw" if types[n] == "char" else n for n in wire]
        self.fields = _tuple_getter(operator.attrgetter, attrs)
        wire_index = [decl.index(n) for n in wire]
        self.order = _tuple_getter(operator.itemgetter, wire_index)
        #: Declaration order is wire order (no field needs moving).
        self.in_order = wire_index == sorted(wire_index)
        lengths = dict(zip(wire, cls.array_lengths, strict=True))  # array_lengths is in wire order
        #: (wire position, length) of the numeric arrays, last first so that splicing keeps positions.
        self.arrays = [(i, lengths[n]) for i, n in enumerate(wire) if lengths[n] and types[n] != "char"][::-1]
        # payload() for a layout with arrays: the flattening written out for this layout, e.g.
        # ``lambda v: pack(v[0], *v[1][:4], v[2])`` (the same values in the same order as splicing).
        spliced = dict(self.arrays)
        self._pack_flat = eval(  # text built from this layout's integers only
            "lambda v: pack(" + ", ".join(f"*v[{i}][:{spliced[i]}]" if i in spliced else f"v[{i}]"
                                          for i in range(len(wire))) + ")",
            {"pack": self.struct.pack}) if self.arrays else None
        # Decoding: unpacked wire items → constructor arguments in declaration order (pymavlink's
        # decode(): numeric arrays as lists, strings cut at their first trailing NUL).
        items = list(cls.lengths)  # struct items per wire field
        starts = [sum(items[:k]) for k in range(len(items))]
        plan = [(starts[cls.orders[i]], items[cls.orders[i]], types[n] == "char") for i, n in enumerate(decl)]
        if all(count == 1 and not is_char for _, count, is_char in plan):
            self.declared = _tuple_getter(operator.itemgetter, [start for start, _, _ in plan])
        else:
            # Written out for this layout, e.g. ``lambda t: [t[0], list(t[1:5]), t[5].rstrip(b"\0")]``:
            # per field what a loop over the plan would do, without the loop.
            parts = [f"t[{s}].rstrip(b'\\x00')" if is_char else
                     (f"t[{s}]" if count == 1 else f"list(t[{s}:{s + count}])") for s, count, is_char in plan]
            self.declared = eval("lambda t: [" + ", ".join(parts) + "]", {"list": list})  # as above

    def payload(self, wire_values: tuple[Any, ...]) -> bytes:
        if self._pack_flat is not None:
            return self._pack_flat(wire_values)  # type: ignore[no-any-return]
        return self.struct.pack(*wire_values)  # type: ignore[no-any-return]


def _tuple_getter(kind: Callable[..., Callable[[Any], Any]], keys: list[Any]) -> Callable[[Any], tuple[Any, ...]]:
    """``operator.attrgetter`` / ``itemgetter`` of *keys* that returns a tuple for one key too."""
    get = kind(*keys)
    if len(keys) > 1:
        return get
    return lambda obj: (get(obj),)


_LAYOUTS: dict[type, _Layout] = {}


def split_frames(data: bytes) -> list[bytes] | None:
    """*data* cut into whole MAVLink 1/2 frames by their length fields; None if it is not exactly that."""
    out, i, n = [], 0, len(data)
    while i < n:
        magic = data[i]
        if magic == 0xFD and i + 3 <= n:
            size = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif magic == 0xFE and i + 2 <= n:
            size = 8 + data[i + 1]
        else:
            return None
        if i + size > n:
            return None
        out.append(data[i:i + size])
        i += size
    return out


def _layout(cls: type) -> _Layout:
    lay = _LAYOUTS.get(cls)
    if lay is None:
        lay = _LAYOUTS[cls] = _Layout(cls)
    return lay


#: Distinct keys kept in ``CodecStats.bad_reasons`` and in ``CodecStats.unknown_ids`` (a flood of
#: random message ids cannot grow them).
MAX_BAD_REASONS = 64
#: The ``unknown_ids`` key that counts the ids past the first ``MAX_BAD_REASONS - 1``.
OTHER_IDS = -1


@dataclass
class CodecStats:
    frames_ok: int = 0
    frames_bad: int = 0
    bad_reasons: collections.Counter[str] = field(default_factory=collections.Counter)
    #: Well-framed frames of a message id the dialect does not know (not counted in ``frames_bad``).
    frames_unknown: int = 0
    unknown_ids: collections.Counter[int] = field(default_factory=collections.Counter)
    #: Frames dropped by the source filter (``MavCodec.accept_sources``), total and by source system.
    filtered: int = 0
    filtered_by_system: collections.Counter[int] = field(default_factory=collections.Counter)
    #: Datagrams from another address than the pinned one (``MavConnection.accept_peer``), and the
    #: frames in them that claimed an accepted source (the vehicle's system and component).
    other_address_chunks: int = 0
    other_address_frames: int = 0


class MavCodec:
    """Encoder/decoder for one link. ``mav`` exposes pymavlink's ``*_encode`` message factories."""

    def __init__(self, system_id: int, component_id: int) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.stats = CodecStats()
        #: Set by :func:`offboard.mavlink.signing.configure_signing`.
        self.signing_required = False
        #: (system, component) pairs whose frames are decoded; None: every source (see the module doc).
        self.accept_sources: frozenset[tuple[int, int]] | None = None
        #: Whether the frame pymavlink is decoding right now carries a signature (read by the
        #: signing module's ``allow_unsigned_callback``, which pymavlink calls for bad signatures too).
        self.current_frame_signed = False
        decode = self.mav.decode

        def decode_tracking(msgbuf: bytearray) -> Any:
            self.current_frame_signed = len(msgbuf) > 2 and msgbuf[0] == 0xFD and bool(msgbuf[2] & 0x01)
            return decode(msgbuf)

        self.mav.decode = decode_tracking

    @property
    def system_id(self) -> int:
        return int(self.mav.srcSystem)

    @property
    def component_id(self) -> int:
        return int(self.mav.srcComponent)

    def encode(self, msg: MAVLinkMessage) -> bytes:
        """Pack *msg* as a MAVLink 2 frame with this link's sequence number (and signature)."""
        mav = self.mav
        if mav.signing.sign_outgoing:
            # MAVLink signing timestamp (10 µs since 2015-01-01): pymavlink adds 1 per frame; keep it
            # up with the wall clock too (never backwards), so that a peer that restarts accepts us.
            now = int((time.time() - 1420070400) * 100_000)
            if now > mav.signing.timestamp:
                mav.signing.timestamp = now
            frame = bytes(msg.pack(mav))
            mav.seq = (mav.seq + 1) % 256  # pack() itself does not advance the sequence
            mav.total_packets_sent += 1
            return frame
        lay = _layout(type(msg))
        return self._frame(lay, lay.payload(lay.fields(msg)))

    def packer(self, name: str) -> Callable[..., bytes]:
        """A function that takes the arguments of ``mav.<name>_encode(...)`` (*name* lower case,
        e.g. ``"attitude"``) and returns the frame :meth:`encode` would, without building the
        message object: for telemetry sent a thousand times a second."""
        factory = getattr(self.mav, f"{name}_encode")
        lay = _layout(getattr(mavlink, f"MAVLink_{name}_message"))
        n_args = factory.__code__.co_argcount - 1
        defaults = factory.__defaults__ or ()

        mav, frame, struct_pack = self.mav, self._frame, lay.struct.pack
        to_wire = None if lay.in_order else lay.order
        flatten = lay.payload if lay.arrays else None

        def pack(*args: Any) -> bytes:
            if mav.signing.sign_outgoing:
                return self.encode(factory(*args))
            if len(args) < n_args:  # trailing extension fields left at their defaults
                args += defaults[len(args) - n_args:]
            if to_wire is not None:
                args = to_wire(args)
            return frame(lay, struct_pack(*args) if flatten is None else flatten(args))

        return pack

    def _frame(self, lay: _Layout, payload: bytes) -> bytes:
        # MAVLink 2 drops the payload's trailing zero bytes (at least one byte stays), as pack() does.
        payload = payload.rstrip(b"\x00") or payload[:1]
        mav = self.mav
        seq = mav.seq
        mav.seq = (seq + 1) % 256
        mav.total_packets_sent += 1
        body = bytes((len(payload), 0, 0, seq, mav.srcSystem, mav.srcComponent)) + lay.id_bytes + payload
        c = crc_hqx(body.translate(_REV8), 0xFFFF)
        c = crc_hqx(lay.crc_extra_rev, c)  # then the reversed CRC_EXTRA byte, as x25crc() does
        return b"\xfd" + body + bytes((_REV8[c >> 8], _REV8[c & 0xFF]))

    def decode(self, data: bytes, datagram: bool = False) -> list[MAVLinkMessage]:
        """Decode every frame in *data*. For a UDP *datagram*, a partial frame at its end is dropped."""
        mav = self.mav
        accept = self.accept_sources
        if not mav.buf_len():
            frames = split_frames(data)
            if frames is not None:
                if accept is not None:
                    kept = [f for f in frames if ((f[5], f[6]) if f[0] == 0xFD else (f[3], f[4])) in accept]
                    if len(kept) < len(frames):
                        self._filter_frames(frames, accept)
                        if not kept:
                            return []
                        frames, data = kept, b"".join(kept)
                if mav.signing.secret_key is None:
                    return self._decode_frames(frames, datagram)
        msgs = self._decode_slow(data, datagram)
        if accept is not None and msgs:
            out = [m for m in msgs if (m.get_srcSystem(), m.get_srcComponent()) in accept]
            if len(out) < len(msgs):
                for m in msgs:
                    if (m.get_srcSystem(), m.get_srcComponent()) not in accept:
                        self._filtered(m.get_srcSystem())
                self.stats.frames_ok -= len(msgs) - len(out)
            return out
        return msgs

    def _decode_frames(self, frames: list[bytes], datagram: bool) -> list[MAVLinkMessage]:
        """Whole unsigned-link frames, in order: the fast path for each, the reason pymavlink would
        give for an unknown id or a bad CRC, and pymavlink itself (per frame) for anything else."""
        mav = self.mav
        out: list[MAVLinkMessage] = []
        fast = 0
        for f in frames:
            msg = self._decode_frame(f)
            if msg is not None:
                out.append(msg)
                fast += 1
                mav.total_bytes_received += len(f)
                continue
            reason = _fast_reject(f)
            if reason is None:
                out.extend(self._decode_slow(f, datagram))
            elif isinstance(reason, int):
                self._unknown(reason)
                mav.total_receive_errors += 1
            else:
                self._bad(reason)
                mav.total_receive_errors += 1
        self.stats.frames_ok += fast
        mav.total_packets_received += fast
        return out

    def drop_other_address(self, data: bytes) -> None:
        """Count a datagram from another address than the vehicle's, which is not decoded: frames
        claiming an accepted source in ``other_address_frames``, others as filtered by their system."""
        st = self.stats
        st.other_address_chunks += 1
        accept = self.accept_sources or frozenset()
        for f in split_frames(data) or ():
            src = (f[5], f[6]) if f[0] == 0xFD else (f[3], f[4])
            if src in accept:
                st.other_address_frames += 1
            else:
                self._filtered(src[0])

    def _filter_frames(self, frames: list[bytes], accept: frozenset[tuple[int, int]]) -> None:
        for f in frames:
            src = (f[5], f[6]) if f[0] == 0xFD else (f[3], f[4])
            if src not in accept:
                self._filtered(src[0])

    def _filtered(self, system: int) -> None:
        self.stats.filtered += 1
        self.stats.filtered_by_system[system] += 1

    def _decode_frame(self, frame: bytes) -> MAVLinkMessage | None:
        """pymavlink's ``MAVLink.decode`` for a well-formed unsigned frame of a known message (the
        same message object, fields and header); None for anything else, which the caller then
        leaves to pymavlink so that errors are reported exactly as before."""
        if frame[0] == 0xFD:
            if frame[2]:
                return None  # signed, or incompatibility flags we do not know
            header_len, msg_id = 10, frame[7] | frame[8] << 8 | frame[9] << 16
        else:
            header_len, msg_id = 6, frame[5]
        cls = mavlink.mavlink_map.get(msg_id)
        if cls is None:
            return None
        lay = _layout(cls)
        if x25crc(frame[1:-2], lay.crc_extra) != frame[-2] | frame[-1] << 8:
            return None
        size = lay.struct.size
        payload = frame[header_len:-2]
        payload = payload + bytes(size - len(payload)) if len(payload) < size else payload[:size]
        msg = cls(*lay.declared(lay.struct.unpack(payload)))
        msg._signed = False
        msg._msgbuf = bytearray(frame)
        msg._payload = msg._msgbuf[6:-2]  # sic: pymavlink's decode() slices from 6 for v1 and v2
        msg._crc = frame[-2] | frame[-1] << 8
        if header_len == 10:
            msg._header = mavlink.MAVLink_header(msg_id, 0, frame[3], frame[1], frame[4], frame[5], frame[6])
        else:
            msg._header = mavlink.MAVLink_header(msg_id, 0, 0, frame[1], frame[2], frame[3], frame[4])
        return msg

    def _decode_slow(self, data: bytes, datagram: bool) -> list[MAVLinkMessage]:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception as exc:
            msgs = []
            self._bad(f"parser error: {type(exc).__name__}")
            self._reset()
        out = []
        for m in msgs:
            if isinstance(m, mavlink.MAVLink_unknown):
                self._unknown(_unknown_id(m))
            elif isinstance(m, mavlink.MAVLink_bad_data):
                self._bad(_reason(m))
            else:
                out.append(m)
        self.stats.frames_ok += len(out)
        if datagram and self.mav.buf_len() > 0:
            self._bad("truncated datagram")
            self._reset()
        return out

    def _bad(self, reason: str) -> None:
        st = self.stats
        st.frames_bad += 1
        if reason not in st.bad_reasons and len(st.bad_reasons) >= MAX_BAD_REASONS - 1:
            reason = "other"  # the last key: at most MAX_BAD_REASONS in all
        st.bad_reasons[reason] += 1

    def _unknown(self, msg_id: int) -> None:
        st = self.stats
        st.frames_unknown += 1
        if msg_id not in st.unknown_ids and len(st.unknown_ids) >= MAX_BAD_REASONS - 1:
            msg_id = OTHER_IDS
        st.unknown_ids[msg_id] += 1

    def _reset(self) -> None:
        m = self.mav
        m.buf = bytearray()
        m.buf_index = 0
        m.expected_length = mavlink.HEADER_LEN_V1 + 2
        m.have_prefix_error = False


def _fast_reject(frame: bytes) -> int | str | None:
    """Why pymavlink would reject *frame* — a whole frame, unsigned, without incompatibility flags —
    if that is an unknown message id (the id, an int) or a bad CRC (``"bad CRC"``); None when
    pymavlink has to look at it."""
    if frame[0] == 0xFD:
        if frame[2]:
            return None
        msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
    else:
        msg_id = frame[5]
    cls = mavlink.mavlink_map.get(msg_id)
    if cls is None:
        return msg_id
    if x25crc(frame[1:-2], cls.crc_extra) != frame[-2] | frame[-1] << 8:
        return "bad CRC"
    return None


def _unknown_id(m: Any) -> int:
    """The message id of pymavlink's ``MAVLink_unknown`` (it names it ``UNKNOWN_<id>``)."""
    name = str(m.get_type())
    try:
        return int(name.rsplit("_", 1)[1])
    except (IndexError, ValueError):
        return OTHER_IDS


def _reason(bad: Any) -> str:
    text = str(getattr(bad, "reason", "bad data"))
    if text == "Invalid signature":  # pymavlink's words for both: tell them apart by the signed flag
        data = bytes(getattr(bad, "data", b"") or b"")
        return "bad signature" if len(data) > 2 and data[0] == 0xFD and data[2] & 0x01 else "unsigned"
    if "CRC" in text.upper():
        return "bad CRC"
    if "prefix" in text.lower() or "magic" in text.lower():
        return "bad prefix"
    return text.split(":")[0][:40] or "bad data"
