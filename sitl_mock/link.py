"""One MAVLink link of the mock vehicle: a connection, its stream table, its fault injectors and its
output batch (:class:`Link`).

The link talks to the vehicle only through :class:`LinkVehicle` (the vehicle's public interface:
its configuration, clock, personality, recording and :class:`~sitl_mock.lockstep.Lockstep`) and to
its transport only through the transport's public interface. Per direction (see
:mod:`sitl_mock.vehicle`, **Links**): chunk-level faults inbound before decoding, latency on decoded
messages, everything on outbound frames; lockstep grants (SYSTEM_TIME frames, cut out of their
datagram) and end-of-frame markers bypass the faults.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from offboard.mavlink.codec import split_frames, x25crc
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.transport import Chunk
from sitl_mock import telemetry as tm
from sitl_mock.config import DirectionFaults, MockConfig
from sitl_mock.faults import FaultInjector, flip_bit
from sitl_mock.personality import Personality

if TYPE_CHECKING:
    from sitl_mock.lockstep import Lockstep
    from sitl_mock.recording import MockRecording

log = logging.getLogger(__name__)

#: Coalesced frames are split into datagrams of at most this many bytes (below a typical MTU).
MAX_DATAGRAM_BYTES = 1200
_MSG_ID_SYSTEM_TIME = 2
_SYSTEM_TIME_CRC_EXTRA = 137  #: pymavlink MAVLink_system_time_message.crc_extra


class LinkVehicle(Protocol):
    """What a :class:`Link` uses of its vehicle."""

    config: MockConfig
    personality: Personality
    #: The vehicle's recording (None: not recorded).
    recording: MockRecording | None
    lockstep: Lockstep

    @property
    def t_us(self) -> int: ...

    @property
    def sim_time_s(self) -> float: ...

    def note_handler_error(self) -> None:
        """A message handler raised (the message was dropped)."""

    def note_datagrams(self, count: int) -> None:
        """*count* datagrams were sent outside a batch flush (the loop yields once per datagram)."""


class Link:
    """One MAVLink endpoint: connection, stream table, fault injectors and the output batch."""

    def __init__(self, veh: LinkVehicle, conn: MavConnection, index: int) -> None:
        self.veh = veh
        self.conn = conn
        self.mav = conn.mav
        self.index = index
        self.streams = tm.StreamTable(veh.config.streams)
        cfg = veh.config
        faults = cfg.faults
        self._coalesce = cfg.link.coalesce_frames
        self._pending: list[bytes] = []
        seed = faults.seed * 1000 + 10 * index
        # Inbound: packet faults on raw chunks; latency/jitter on decoded messages (grants exempt).
        chunk_faults = dataclasses.replace(faults.inbound, latency_ms=0.0, jitter_ms=0.0)
        delay_faults = DirectionFaults(0.0, faults.inbound.latency_ms, faults.inbound.jitter_ms, 0.0, 0.0, 0.0, [])
        self.inbound: FaultInjector[Chunk] = FaultInjector(chunk_faults, seed + 1, conn.dispatch, _corrupt_chunk)
        self.inbound_delay: FaultInjector[Any] = FaultInjector(delay_faults, seed + 2, self._handle_now,
                                                               lambda m, rng: m)
        self.outbound: FaultInjector[bytes] = FaultInjector(faults.outbound, seed + 3, self._queue_frame, flip_bit)
        #: Frame packers of the frequent streams (see Autopilot.stream_frame) and of the marker.
        self.packers = {msg_id: conn.codec.packer(name) for msg_id, name in tm.FAST_STREAMS.items()}
        self._pack_system_time = conn.codec.packer("system_time")
        self.faulty = self.inbound.active or self.inbound_delay.active or self.outbound.active
        #: Hands a datagram to the transport (recording it first when the vehicle records).
        self._tx: Callable[[bytes], None] = conn.transport.send
        # What the reader does with a chunk: [record] → [lockstep: a trailing grant, then the
        # frame it grants] → [inbound faults] → decode (conn.dispatch, looked up per call: a bench
        # may wrap it).
        rx: Callable[[Chunk], None] | None = self._on_chunk if self.inbound.active else None
        if cfg.time.lockstep:
            self._rx_lockstep: Callable[[Chunk], None] = rx or self._dispatch
            rx = self._on_chunk_lockstep
            self._own_ids = (cfg.link.system_id, cfg.link.component_id)
            self._lockstep = veh.lockstep
        if veh.recording is not None:
            self._rx_next: Callable[[Chunk], None] = rx or self._dispatch
            rx = self._on_chunk_recorded
            self._tx = self._send_recorded
        conn.rx_interceptor = rx
        conn.tx_interceptor = self.send_frame
        conn.on_message.append(self._on_message)

    # -------------------------------------------------------------- inbound
    def _dispatch(self, chunk: Chunk) -> None:
        self.conn.dispatch(chunk)

    def _on_chunk_lockstep(self, chunk: Chunk) -> None:
        """A datagram ending in a grant (a controller's setpoint + grant) has the grant read here,
        after the rest of the datagram is handled, as the codec would in that order — without
        building a message object for it; then the granted frame may run at once (see
        :meth:`Lockstep.run_due_frame <sitl_mock.lockstep.Lockstep.run_due_frame>`). Anything else
        goes the usual way."""
        lockstep = self._lockstep
        data = chunk.data
        grant_ms = _trailing_grant_ms(data, self._own_ids) if chunk.datagram else None
        if grant_ms is None:
            self._rx_lockstep(chunk)
        else:
            if len(data) > grant_ms[1]:
                self._rx_lockstep(Chunk(data[:-grant_ms[1]], chunk.rx_time_s, True, chunk.peer))
            lockstep.on_grant_ms(grant_ms[0])
        if lockstep.frame_due:
            lockstep.run_due_frame(self.conn.transport.queued)

    def _on_chunk_recorded(self, chunk: Chunk) -> None:
        rec = self.veh.recording
        assert rec is not None
        rec.inbound(self.veh.sim_time_s, chunk.data, chunk.datagram)
        self._rx_next(chunk)

    def _on_chunk(self, chunk: Chunk) -> None:
        now = self.veh.t_us
        frames = split_frames(chunk.data) if self.veh.config.time.lockstep else None
        if not frames or (len(frames) == 1 and _first_msg_id(frames[0]) != _MSG_ID_SYSTEM_TIME):
            self.inbound.push(chunk, now)
            return
        for frame in frames:  # a lockstep grant is the clock, not traffic: it passes untouched
            part = Chunk(frame, chunk.rx_time_s, chunk.datagram, chunk.peer)
            if _first_msg_id(frame) == _MSG_ID_SYSTEM_TIME:
                self.conn.dispatch(part)
            else:
                self.inbound.push(part, now)

    def _on_message(self, msg: Any, chunk: Chunk) -> None:
        veh = self.veh
        if msg.get_srcSystem() == veh.config.link.system_id and msg.get_srcComponent() == veh.config.link.component_id:
            return  # our own frame echoed back (e.g. a UDP loop)
        if msg.get_msgId() == _MSG_ID_SYSTEM_TIME and veh.config.time.lockstep:
            veh.lockstep.on_grant_ms(int(msg.time_boot_ms))
        elif self.inbound_delay.active:
            self.inbound_delay.push(msg, veh.t_us)
        else:
            self._handle_now(msg)

    def _handle_now(self, msg: Any) -> None:
        veh = self.veh
        try:
            veh.personality.handle(self, msg)
        except Exception:  # a bug in a handler must not take the vehicle down
            veh.note_handler_error()
            log.exception("error handling %s", msg.get_type())
        self.flush()

    # -------------------------------------------------------------- outbound
    def send(self, msg: Any) -> None:
        """Encode and send *msg* (through the outbound faults, batched until :meth:`flush`)."""
        self.conn.send(msg)

    def send_frame(self, frame: bytes) -> None:
        """Send a frame this link's codec encoded (the path :meth:`send` takes after encoding)."""
        self.outbound.push(frame, self.veh.t_us)

    def _queue_frame(self, frame: bytes) -> None:
        if self._coalesce:
            self._pending.append(frame)
        else:
            self._tx(frame)
            self.veh.note_datagrams(1)

    def _send_recorded(self, data: bytes) -> None:
        rec = self.veh.recording
        assert rec is not None
        rec.outbound(self.veh.sim_time_s, data)
        self.conn.transport.send(data)

    def queue_marker(self, t_us: int) -> None:
        """The lockstep end-of-frame marker (SYSTEM_TIME at *t_us*): after everything pending (in
        the same datagram when frames are coalesced), past the fault injector."""
        frame = self._pack_system_time(*tm.system_time_args(t_us, self.veh.config.time.epoch_unix_us))
        if self._coalesce:
            self._pending.append(frame)
        else:
            self._tx(frame)

    def flush(self) -> int:
        """Send the batched frames (as few datagrams as fit); returns how many were sent."""
        pending = self._pending
        if not pending:
            return 0
        self._pending = []
        count = 1
        send = self._tx
        batch: list[bytes] = []
        size = 0
        for frame in pending:
            if batch and size + len(frame) > MAX_DATAGRAM_BYTES:
                send(b"".join(batch))
                batch, size = [], 0
                count += 1
            batch.append(frame)
            size += len(frame)
        send(b"".join(batch))
        return count

    def release(self, t_us: int) -> None:
        self.inbound.release(t_us)
        self.inbound_delay.release(t_us)
        self.outbound.release(t_us)


def _trailing_grant_ms(data: bytes, own_ids: tuple[int, int]) -> tuple[int, int] | None:
    """(time_boot_ms, frame length) of a well-formed unsigned MAVLink 2 SYSTEM_TIME frame from
    someone else that ends *data*, a datagram of whole frames; None otherwise."""
    frames = split_frames(data)
    if not frames:
        return None
    f = frames[-1]
    if f[0] != 0xFD or f[2] or f[7] != _MSG_ID_SYSTEM_TIME or f[8] or f[9] or (f[5], f[6]) == own_ids:
        return None
    if x25crc(f[1:-2], _SYSTEM_TIME_CRC_EXTRA) != f[-2] | f[-1] << 8:
        return None
    payload = f[10:-2] + bytes(12 - (len(f) - 12)) if len(f) < 24 else f[10:22]
    return int.from_bytes(payload[8:12], "little"), len(f)


def _first_msg_id(data: bytes) -> int:
    """Message id of the first MAVLink frame in *data* (−1 if it does not start with a frame)."""
    if len(data) >= 10 and data[0] == 0xFD:
        return data[7] | data[8] << 8 | data[9] << 16
    if len(data) >= 6 and data[0] == 0xFE:
        return data[5]
    return -1


def _corrupt_chunk(chunk: Chunk, rng: Any) -> Chunk:
    return Chunk(flip_bit(chunk.data, rng), chunk.rx_time_s, chunk.datagram, chunk.peer)
