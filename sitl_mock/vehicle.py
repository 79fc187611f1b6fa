"""The MAVLink mock vehicle: physics at a fixed step in simulated time, a personality (PX4 or
ArduPilot), telemetry streams and one or more MAVLink links, run on asyncio.

    async with MockVehicle(load_mock_config(sets=["time.speedup=20"])) as veh:
        await veh.clock.sleep_until(5.0)          # wait for 5 s of *simulated* time
        print(veh.mode, veh.armed, veh.truth.pos_ned_m)

**Time.** Simulated time advances in whole physics steps (``physics_dt_s``, 1 ms by default) and
is kept as an integer number of microseconds, published on :attr:`MockVehicle.clock` (a
:class:`~offboard.clock.ManualClock`, so tests and the CLI can wait in simulated time: the loop stops
exactly at a sleeper's deadline). Per step, in order: the personality's command for the step → one
physics step → payload changes due at the new time (``payload`` in the config: the mass from that
step boundary on, event "payload") → the personality's timers and failsafes at the new time →
delayed packets due → telemetry due at that time (streams at exact multiples of their interval).
A batch of steps ends with its frames packed into as few datagrams per link as fit (``link.coalesce_frames``).

*Free-running*: simulated time follows wall time × ``time.speedup`` (a huge speedup = as fast as the
CPU allows), in batches of ``time.max_batch_steps`` steps with a yield to the event loop after each
batch, so sockets are served even at full speed.

*Lockstep* (``time.lockstep: true``), the protocol the daemon implements on the other side:

1. A controller **grants** simulated time by sending SYSTEM_TIME with ``time_boot_ms = T``.
2. While lockstep is *engaged* — a grant arrived within the last ``time.lockstep_timeout_wall_s``
   of wall time — the mock advances physics as fast as it can but never beyond the newest grant.
3. On reaching T it first emits all telemetry due at T, then sends its own SYSTEM_TIME
   (``time_boot_ms = T``, ``time_unix_usec = time.epoch_unix_us + T``) on every link as the
   **end-of-frame marker**, then waits for a newer grant. The marker bypasses link faults (it is
   the clock, not telemetry); the regular SYSTEM_TIME stream is suppressed while engaged.
4. Inbound messages are processed at all times (also while paused), in arrival order, at the
   current simulated time; a setpoint applies from the next physics step on.
5. A grant not newer than the current simulated time (a retry, or the first grant after the mock
   free-ran past it) is answered at once with a marker carrying the current simulated time, so a
   controller can learn where the mock is.
6. No grant for ``lockstep_timeout_wall_s`` → disengage (``counters.lockstep_stalls`` += 1, event
   "lockstep") and free-run at ``speedup`` until the next grant. Before the first grant the mock
   free-runs too, unless ``time.hold_until_first_grant`` keeps it at t = 0. A controller in the same
   process passes ``controller_alive``: while that returns True the mock never disengages — such a
   controller only misses the timeout when the whole process stalled (a loaded machine, a thread
   starved of the GIL), and free-running then would change the flight.

With a controller that waits for each marker before sending its setpoints and next grant, two runs
are identical message for message (no wall clock enters the simulation; fault RNGs are seeded and
their latencies count simulated time).

**Links.** ``link.udp_listen`` (+ ``udp_send``, a fixed PX4-style destination; replies also go to
every recent sender) and/or ``link.tcp`` (a server, ArduPilot-style), all through
:class:`offboard.mavlink.connection.MavConnection`, MAVLink 2, sysid/compid from the config. Each link
has its own stream table (SET_MESSAGE_INTERVAL applies per link) and fault injectors
(:mod:`sitl_mock.faults`): chunk-level faults inbound before decoding, latency on decoded messages,
everything on outbound frames. Lockstep grants (SYSTEM_TIME frames, cut out of their datagram) and
markers bypass the faults: they are the clock (a grant delayed on the clock it advances would deadlock it).
A malformed or unknown frame is counted by the codec and dropped; an exception in a message handler
is counted (``handler_errors``) and never stops the vehicle.

**Recording.** With ``recorder=`` (an :class:`offboard.recording.Recorder`, the caller's to close)
the inbound chunks, outbound datagrams, events and the ground truth go to MCAP on the simulated
clock (:mod:`sitl_mock.recording` lists the channels and rates).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from offboard.clock import ManualClock
from offboard.mavlink.codec import split_frames, x25crc
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.signing import configure_signing, load_key
from offboard.mavlink.transport import Chunk, UdpTransport
from sitl_mock import telemetry as tm
from sitl_mock.config import DirectionFaults, MockConfig, split_host_port
from sitl_mock.disturbances import DisturbanceSet
from sitl_mock.estimator import Estimator
from sitl_mock.faults import FaultInjector, FaultStats, flip_bit
from sitl_mock.multirotor import Multirotor, MultirotorState, NonFiniteCommandError
from sitl_mock.personality import Counters, Personality, create
from sitl_mock.recording import NEVER_US, MockRecording

if TYPE_CHECKING:
    from offboard.recording.writer import Recorder

log = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
#: Coalesced frames are split into datagrams of at most this many bytes (below a typical MTU).
MAX_DATAGRAM_BYTES = 1200
_MSG_ID_SYSTEM_TIME = 2
_SYSTEM_TIME_CRC_EXTRA = 137  #: pymavlink MAVLink_system_time_message.crc_extra


@dataclass(frozen=True, slots=True)
class MockEvent:
    """Something that changed: ``mode``, ``arming``, ``failsafe``, ``lockstep``, ``statustext``, ``ekf``,
    ``payload``..."""

    t_s: float  #: simulated time
    kind: str
    detail: str


@dataclass(frozen=True, slots=True)
class TruthState:
    """The simulated vehicle's true state (NED world relative to home, FRD body)."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_ned_frd: Quat
    omega_frd_rad_s: Vec3
    landed: bool
    on_ground: bool
    #: Current total mass (the vehicle file's plus the payload, see ``payload`` in the config), kg.
    mass_kg: float


@dataclass(frozen=True)
class MockCounters:
    """A snapshot of what was dropped, refused or ignored."""

    #: Frames the codec rejected (bad CRC, bad length, unknown message id, truncated …), all links.
    bad_frames: int
    bad_frame_reasons: dict[str, int]
    #: Setpoints ignored, by reason (non-finite, thrust out of range, not in GUIDED …).
    ignored_setpoints: dict[str, int]
    #: COMMAND_ACKs sent, by MAV_RESULT name.
    commands_by_result: dict[str, int]
    #: Commands addressed to another system/component (ignored without an ACK).
    commands_not_for_us: int
    #: Input chunks dropped by a full transport queue (the mock fell behind).
    dropped_input: int
    lockstep_stalls: int
    #: Exceptions raised by a message handler (a bug; the message was dropped, the vehicle flies on).
    handler_errors: int
    faults_inbound: FaultStats
    faults_outbound: FaultStats


class Link:
    """One MAVLink endpoint: connection, stream table, fault injectors and the output batch."""

    def __init__(self, veh: MockVehicle, conn: MavConnection, index: int) -> None:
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
            #: The transport's receive queue, to see whether more input waits (None: unknown).
            self._rx_queue: Any = getattr(conn.transport, "_queue", None)
        if veh._rec is not None:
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
        :meth:`MockVehicle._advance_on_grant`). Anything else goes the usual way."""
        veh = self.veh
        data = chunk.data
        grant_ms = _trailing_grant_ms(data, self._own_ids) if chunk.datagram else None
        if grant_ms is None:
            self._rx_lockstep(chunk)
        else:
            if len(data) > grant_ms[1]:
                self._rx_lockstep(Chunk(data[:-grant_ms[1]], chunk.rx_time_s, True, chunk.peer))
            veh._on_grant_ms(grant_ms[0])
        if veh._advance_now:
            queue = self._rx_queue
            veh._advance_on_grant(len(queue) if queue is not None else 1)

    def _on_chunk_recorded(self, chunk: Chunk) -> None:
        rec = self.veh._rec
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
            veh._on_grant(self, msg)
        elif self.inbound_delay.active:
            self.inbound_delay.push(msg, veh.t_us)
        else:
            self._handle_now(msg)

    def _handle_now(self, msg: Any) -> None:
        veh = self.veh
        try:
            veh.personality.handle(self, msg)
        except Exception:  # a bug in a handler must not take the vehicle down
            veh._handler_errors += 1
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
            self.veh._datagrams += 1

    def _send_recorded(self, data: bytes) -> None:
        rec = self.veh._rec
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


class MockVehicle:
    """A simulated PX4 / ArduPilot quadrotor on MAVLink; use as ``async with MockVehicle(cfg)``."""

    def __init__(self, config: MockConfig, on_event: Callable[[MockEvent], None] | None = None,
                 recorder: Recorder | None = None, controller_alive: Callable[[], bool] | None = None) -> None:
        self.config = config
        #: Lockstep: an in-process controller's liveness; while it answers True the mock waits for its
        #: grants however long the wall clock says (module docstring, lockstep rule 6).
        self.controller_alive = controller_alive
        self.on_event = on_event
        #: Where the vehicle records (:mod:`sitl_mock.recording`); the caller closes it.
        self.recorder = recorder
        self.dt_us = config.physics_dt_us
        self.clock = ManualClock(0.0)
        self.events: list[MockEvent] = []
        #: Mutable tallies the personality keeps (see :attr:`counters` for the full snapshot).
        self.stats = Counters()
        self._handler_errors = 0
        init = config.initial
        yaw = math.radians(init.yaw_deg)
        self.physics = Multirotor(config.plant, dt_s=config.physics_dt_s,
                                  disturbances=DisturbanceSet(config.disturbance))
        pos = init.position_ned_m
        self.physics.reset(self.physics.hover_state(pos, yaw) if pos[2] < 0 else
                           MultirotorState(pos_ned_m=pos, q_ned_frd=(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))))
        #: What the autopilot believes (:mod:`sitl_mock.estimator`): telemetry and its own control read it.
        self.estimator = Estimator(config.estimator, self.physics, self.dt_us)
        self.estimator.reset(0)
        self._wind: Vec3 | None = config.wind_ned_m_s if any(config.wind_ned_m_s) else None
        self._rec = (MockRecording(recorder, self.physics, config.wind_ned_m_s, config.record.truth_rate_hz)
                     if recorder is not None else None)
        #: Simulated time of the next ground-truth sample, µs (never without a recorder).
        self._truth_next_us = self._rec.first_due_us() if self._rec is not None else NEVER_US
        self._t_us = 0
        #: Payload changes as (time µs, payload kg after it, event), and the next one's time.
        self._payload = config.payload_schedule()
        self._payload_i = 0
        self._payload_next_us = self._payload[0][0] if self._payload else NEVER_US
        self.links: list[Link] = []
        #: The autopilot personality (``config.personality``, from :mod:`sitl_mock.personality`'s registry).
        self.personality: Personality = create(config.personality, self)
        # Lockstep state.
        self._grant_us: int | None = None
        self._grant_wall = 0.0
        self._engaged = False
        self._marker_for: int | None = None
        self._grant_event: asyncio.Event | None = None
        self._task: asyncio.Task[None] | None = None
        self._anchor_wall = 0.0
        self._anchor_us = 0
        self._datagrams = 0
        self._watchdog: asyncio.TimerHandle | None = None
        #: The loop is parked waiting for a grant while engaged (a grant may be served directly).
        self._parked = False
        #: A grant arrived while parked: advance once the chunk that carried it is dispatched.
        self._advance_now = False
        self._advance_error: BaseException | None = None
        #: That direct frame stopped short of the grant: the loop yields first, then carries on.
        self._yield_pending = False

    # ------------------------------------------------------------------ public state
    @property
    def t_us(self) -> int:
        """Simulated time since boot, µs."""
        return self._t_us

    @property
    def sim_time_s(self) -> float:
        return self._t_us * 1e-6

    @property
    def mode(self) -> str:
        """Current flight mode name (PX4: ``AUTO.LOITER``, ``OFFBOARD`` …; ArduPilot: ``GUIDED`` …)."""
        return self.personality.mode_name

    @property
    def armed(self) -> bool:
        return self.personality.armed

    @property
    def lockstep_engaged(self) -> bool:
        return self._engaged

    @property
    def truth(self) -> TruthState:
        p = self.physics
        return TruthState(self.sim_time_s, p.pos_ned_m, p.vel_ned_m_s, p.q_ned_frd, p.omega_frd_rad_s, p.landed,
                          p.on_ground, p.mass_kg)

    @property
    def counters(self) -> MockCounters:
        reasons: dict[str, int] = {}
        bad = dropped = 0
        fin, fout = FaultStats(), FaultStats()
        for link in self.links:
            st = link.conn.codec.stats
            bad += st.frames_bad + st.frames_unknown
            for k, v in st.bad_reasons.items():
                reasons[k] = reasons.get(k, 0) + v
            if st.frames_unknown:
                reasons["unknown message id"] = reasons.get("unknown message id", 0) + st.frames_unknown
            dropped += link.conn.transport.stats.dropped_in
            for acc, inj in ((fin, link.inbound), (fin, link.inbound_delay), (fout, link.outbound)):
                for f in dataclasses.fields(FaultStats):
                    setattr(acc, f.name, getattr(acc, f.name) + getattr(inj.stats, f.name))
        c = self.stats
        return MockCounters(bad, reasons, dict(c.ignored_setpoints), dict(c.commands_by_result), c.commands_not_for_us,
                            dropped, c.lockstep_stalls, self._handler_errors, fin, fout)

    @property
    def udp_address(self) -> tuple[str, int] | None:
        """The bound UDP (host, port), if a UDP link is open."""
        for link in self.links:
            if isinstance(link.conn.transport, UdpTransport):
                return link.conn.transport.local_address[:2]  # type: ignore[no-any-return]
        return None

    @property
    def failed(self) -> BaseException | None:
        """The exception that ended the simulation loop, if any."""
        t = self._task
        if t is not None and t.done() and not t.cancelled():
            return t.exception()
        return None

    def record(self, kind: str, detail: str) -> None:
        ev = MockEvent(self.sim_time_s, kind, detail)
        self.events.append(ev)
        if self._rec is not None:
            self._rec.event(ev.t_s, kind, detail)
        if self.on_event is not None:
            self.on_event(ev)

    def events_of(self, kind: str) -> list[MockEvent]:
        return [e for e in self.events if e.kind == kind]

    def inject(self, data: bytes, link: int = 0) -> None:
        """Feed raw bytes to a link as if received (tests); they pass the codec like any input."""
        if self._rec is not None:
            self._rec.inbound(self.sim_time_s, data, True)
        self.links[link].conn.dispatch(Chunk(data, time.monotonic(), True, None))
        if self._advance_now:
            self._advance_on_grant(0)

    # ------------------------------------------------------------------ lifecycle
    async def __aenter__(self) -> MockVehicle:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def start(self) -> None:
        cfg = self.config.link
        ids = (cfg.system_id, cfg.component_id)
        conns: list[MavConnection] = []
        signing = self.config.signing
        key = load_key(signing) if signing.enabled else None  # once, before any socket is opened
        try:
            if cfg.udp_listen is not None:
                host, port = split_host_port(cfg.udp_listen, "link.udp_listen")
                remotes = [split_host_port(cfg.udp_send, "link.udp_send")] if cfg.udp_send else []
                conns.append(MavConnection(f"udpin:{_url_host(host)}:{port}", *ids, remotes=remotes))
            if cfg.tcp is not None:
                host, port = split_host_port(cfg.tcp, "link.tcp")
                conns.append(MavConnection(f"tcpin:{_url_host(host)}:{port}", *ids))
            for conn in conns:
                if key is not None:
                    configure_signing(conn.codec, key, signing.link_id, signing.require)
                await conn.open()
        except BaseException:
            for conn in conns:
                await conn.close()
            raise
        self.links = [Link(self, conn, i) for i, conn in enumerate(conns)]
        self._grant_event = asyncio.Event()
        self.record("mode", self.mode)
        if self._t_us >= self._payload_next_us:
            self._apply_payload(self._t_us)
        if self._t_us >= self._truth_next_us:
            self._truth_next_us = self._record_truth(self._t_us)
        self._emit(0)
        for link in self.links:
            link.flush()
        self._task = asyncio.get_running_loop().create_task(self._run(), name="sitl_mock simulation")

    async def stop(self) -> None:
        if self._watchdog is not None:
            self._watchdog.cancel()
            self._watchdog = None
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        for link in self.links:
            with contextlib.suppress(Exception):
                link.flush()
            await link.conn.close()

    async def run_forever(self) -> None:
        """Wait until the simulation loop ends (it only ends by cancellation or an error)."""
        assert self._task is not None, "start() first"
        await asyncio.shield(self._task)

    # ------------------------------------------------------------------ simulation loop
    def _tick(self) -> None:
        pers, phys = self.personality, self.physics
        thrust, rates = pers.control(self._t_us)
        try:
            phys.step(thrust, rates, self._wind)
        except NonFiniteCommandError:
            self.stats.ignore("non-finite internal command")
            phys.step(0.0, (0.0, 0.0, 0.0), self._wind)
        self._t_us += self.dt_us
        t = self._t_us
        self.estimator.update(t)
        if t >= self._payload_next_us:
            self._apply_payload(t)
        pers.update(t)
        if t >= self._truth_next_us:
            self._truth_next_us = self._record_truth(t)
        self.clock.advance(t / 1_000_000)  # exactly rounded: 100000 µs is 0.1 s, not 0.09999999999999999
        self._emit(t)

    def _apply_payload(self, t_us: int) -> None:
        """Apply every payload event due at *t_us* (the mass from this step boundary on)."""
        sched, phys = self._payload, self.physics
        while self._payload_i < len(sched) and sched[self._payload_i][0] <= t_us:
            _, payload_kg, ev = sched[self._payload_i]
            before = phys.mass_kg
            phys.set_payload(payload_kg, ev.inertia_kg_m2)
            self._payload_i += 1
            self.record("payload", f"{phys.mass_kg - before:+.2f} kg at {t_us * 1e-6:.3f} s "
                                   f"(mass {phys.mass_kg:.3f} kg)")
        self._payload_next_us = sched[self._payload_i][0] if self._payload_i < len(sched) else NEVER_US

    def _record_truth(self, t_us: int) -> int:
        assert self._rec is not None
        return self._rec.truth(t_us)

    def _emit(self, t: int) -> None:
        pers = self.personality
        for link in self.links:
            if link.faulty:
                link.release(t)
            streams = link.streams
            if t >= streams.next_due_us:
                for msg_id in streams.due(t):
                    frame = pers.stream_frame(link, msg_id, t)
                    if frame is not None:
                        link.send_frame(frame)

    def _advance(self, limit_us: float, grant_us: int | None = None) -> None:
        """Up to ``max_batch_steps`` steps, not past *limit_us*, stopping early at a clock sleeper;
        then the batch's frames go out, packed into as few datagrams as fit — followed by the
        end-of-frame marker if this batch reached the lockstep grant *grant_us*."""
        n = self.config.time.max_batch_steps
        dt = self.dt_us
        clock = self.clock
        while n and self._t_us + dt <= limit_us:
            # Read before the step: the step's clock.advance wakes (and forgets) a sleeper now due.
            deadline = clock.next_deadline
            self._tick()
            n -= 1
            if deadline is not None and deadline <= clock.now():
                break
        if grant_us is not None and self._t_us + dt > grant_us and self._marker_for != grant_us:
            self._queue_markers()
            self._marker_for = grant_us
        most = 0
        for link in self.links:
            sent = link.flush()
            if sent > most:
                most = sent
        self._datagrams += most

    async def _yield(self) -> None:
        """Let the event loop run once per datagram just sent (at least once): asyncio's UDP
        transport reads one datagram per loop iteration, so a receiver on this loop (a test's
        ground station, the bench's controller) keeps up instead of overflowing its socket."""
        n, self._datagrams = self._datagrams, 0
        for _ in range(max(1, min(n, 64))):
            await asyncio.sleep(0)

    def _reanchor(self) -> None:
        self._anchor_wall = time.monotonic()
        self._anchor_us = self._t_us

    async def _wait_grant(self, timeout_s: float | None = None) -> None:
        """Wait for a grant, at most *timeout_s*; any wake-up may be early: the caller re-checks."""
        ev = self._grant_event
        assert ev is not None
        ev.clear()
        if timeout_s is None:
            await ev.wait()
            return
        timer = asyncio.get_running_loop().call_later(timeout_s, ev.set)
        try:
            await ev.wait()
        finally:
            timer.cancel()

    def _arm_watchdog(self, delay_s: float) -> None:
        """Wake the loop *delay_s* from now unless a wake-up is already pending. While engaged the
        loop waits for grants with this instead of a timeout per frame (creating and cancelling
        one per 4 ms frame was a visible share of the frame): at most one timer per
        ``lockstep_timeout_wall_s``, and the stall is still detected exactly that long after the
        last grant (an early wake-up re-arms for the time that is left)."""
        if self._watchdog is None:
            self._watchdog = asyncio.get_running_loop().call_later(delay_s, self._on_watchdog)

    def _on_watchdog(self) -> None:
        self._watchdog = None
        if self._grant_event is not None:
            self._grant_event.set()

    async def _run(self) -> None:
        tcfg = self.config.time
        rate_us_per_s = tcfg.speedup * 1e6
        dt = self.dt_us
        self._reanchor()
        while True:
            if self._engaged:
                grant = self._grant_us
                assert grant is not None
                if self._t_us + dt <= grant:
                    self._advance(grant, grant)
                    if self._marker_for != grant:
                        await self._yield()
                    else:
                        # The marker is out and the loop now waits for the controller, which
                        # serves the sockets as well as the yields would: skip them.
                        self._datagrams = 0
                    continue
                if self._marker_for != grant:
                    self._send_markers()
                    self._marker_for = grant
                remaining = tcfg.lockstep_timeout_wall_s - (time.monotonic() - self._grant_wall)
                if remaining <= 0 and self.controller_alive is not None and self.controller_alive():
                    remaining = tcfg.lockstep_timeout_wall_s  # a stalled process, not a lost controller
                if remaining > 0:
                    self._arm_watchdog(remaining)
                    self._parked = True
                    try:
                        await self._wait_grant()
                    finally:
                        self._parked = False
                    if self._advance_error is not None:
                        raise self._advance_error
                    if self._yield_pending:
                        self._yield_pending = False
                        await self._yield()
                    continue
                self._engaged = False
                self.stats.lockstep_stalls += 1
                self.record("lockstep", "no grant: free-running")
                self._reanchor()
                continue
            if tcfg.lockstep and tcfg.hold_until_first_grant and self._grant_us is None:
                await self._wait_grant(None)
                continue
            target = self._anchor_us + (time.monotonic() - self._anchor_wall) * rate_us_per_s
            if self._t_us + dt <= target:
                self._advance(target)
                await self._yield()
            else:
                await self._wait_grant((self._t_us + dt - target) / rate_us_per_s)

    # ------------------------------------------------------------------ lockstep
    def _on_grant(self, link: Link, msg: Any) -> None:
        self._on_grant_ms(int(msg.time_boot_ms))

    def _on_grant_ms(self, time_boot_ms: int) -> None:
        t_us = time_boot_ms * 1000
        self._grant_wall = time.monotonic()
        if not self._engaged:
            self._engaged = True
            self.record("lockstep", "engaged")
        if self._grant_us is None or t_us > self._grant_us:
            self._grant_us = t_us
        if t_us < self._t_us + self.dt_us:
            # Nothing to advance for this grant: answer at once with where we are. (An older grant
            # than the newest one still ahead does not count as that one's marker: the loop would
            # then run to it without yielding and never send it.)
            self._send_markers()
            if self._grant_us < self._t_us + self.dt_us:
                self._marker_for = self._grant_us
        elif self._parked and self._grant_us == t_us:
            # The loop waits for exactly this: run the frame as soon as the chunk is dispatched
            # (:meth:`_advance_on_grant`), which saves waking the loop's task once per frame.
            self._advance_now = True
            return
        assert self._grant_event is not None
        self._grant_event.set()

    def _advance_on_grant(self, pending_chunks: int) -> None:
        """Serve a grant that arrived while the loop was parked, from the reader, after the whole
        chunk that carried it was handled — what the loop would do next, one task wake-up earlier.
        With more input already queued (which the loop would handle before it ran), or a frame that
        does not end at the grant in one batch, the loop is woken instead, as without this path."""
        self._advance_now = False
        ev = self._grant_event
        assert ev is not None
        grant = self._grant_us
        if not self._parked or pending_chunks or grant is None or not self._engaged:
            ev.set()
            return
        try:
            self._advance(grant, grant)
        except BaseException as exc:  # end the loop with it, as if it had run the frame itself
            self._advance_error = exc
            ev.set()
            return
        if self._marker_for != grant:
            # Batch limit (or a clock sleeper): the loop yields, as after any batch, and carries on.
            self._yield_pending = True
            ev.set()
        else:
            self._datagrams = 0

    def _queue_markers(self) -> None:
        for link in self.links:
            link.queue_marker(self._t_us)

    def _send_markers(self) -> None:
        self._queue_markers()
        for link in self.links:
            link.flush()


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host

