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

The mock's side of this protocol is :class:`sitl_mock.lockstep.Lockstep` (its states:
:class:`~sitl_mock.lockstep.LockstepState`); the vehicle runs its frames (:meth:`MockVehicle.advance`).

**Links** (:mod:`sitl_mock.link`). ``link.udp_listen`` (+ ``udp_send``, a fixed PX4-style
destination; replies also go to every recent sender) and/or ``link.tcp`` (a server, ArduPilot-style)
and/or ``link.memory`` (``mem:NAME``, an in-process link to a controller in the same process:
:mod:`offboard.mavlink.memory`), all through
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
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from offboard.clock import ManualClock
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.signing import configure_signing, load_key
from offboard.mavlink.transport import Chunk, UdpTransport
from sitl_mock.config import MockConfig, split_host_port
from sitl_mock.disturbances import DisturbanceSet
from sitl_mock.estimator import Estimator
from sitl_mock.faults import FaultStats
from sitl_mock.link import MAX_DATAGRAM_BYTES, Link
from sitl_mock.lockstep import Lockstep
from sitl_mock.multirotor import Multirotor, MultirotorState, NonFiniteCommandError
from sitl_mock.personality import Counters, Personality, create
from sitl_mock.recording import NEVER_US, MockRecording

if TYPE_CHECKING:
    from offboard.recording.writer import Recorder

__all__ = ["MAX_DATAGRAM_BYTES", "Link", "MockCounters", "MockEvent", "MockVehicle", "TruthState"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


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


class MockVehicle:
    """A simulated PX4 / ArduPilot quadrotor on MAVLink; use as ``async with MockVehicle(cfg)``."""

    def __init__(self, config: MockConfig, on_event: Callable[[MockEvent], None] | None = None,
                 recorder: Recorder | None = None, controller_alive: Callable[[], bool] | None = None) -> None:
        self.config = config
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
        #: What the vehicle records through *recorder* (None without one).
        self.recording = (MockRecording(recorder, self.physics, config.wind_ned_m_s, config.record.truth_rate_hz)
                          if recorder is not None else None)
        #: Simulated time of the next ground-truth sample, µs (never without a recorder).
        self._truth_next_us = self.recording.first_due_us() if self.recording is not None else NEVER_US
        self._t_us = 0
        #: Payload changes as (time µs, payload kg after it, event), and the next one's time.
        self._payload = config.payload_schedule()
        self._payload_i = 0
        self._payload_next_us = self._payload[0][0] if self._payload else NEVER_US
        self.links: list[Link] = []
        #: The autopilot personality (``config.personality``, from :mod:`sitl_mock.personality`'s registry).
        self.personality: Personality = create(config.personality, self)
        #: The lockstep protocol's state (:mod:`sitl_mock.lockstep`). *controller_alive*: an in-process
        #: controller's liveness; while it answers True the mock waits for its grants however long the
        #: wall clock says (module docstring, lockstep rule 6).
        self.lockstep = Lockstep(config.time, self.dt_us, self, controller_alive)
        self._task: asyncio.Task[None] | None = None
        self._anchor_wall = 0.0
        self._anchor_us = 0
        #: Datagrams sent since the loop last yielded (it yields once per datagram).
        self._datagrams = 0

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
        return self.lockstep.engaged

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
        if self.recording is not None:
            self.recording.event(ev.t_s, kind, detail)
        if self.on_event is not None:
            self.on_event(ev)

    def events_of(self, kind: str) -> list[MockEvent]:
        return [e for e in self.events if e.kind == kind]

    def inject(self, data: bytes, link: int = 0) -> None:
        """Feed raw bytes to a link as if received (tests); they pass the codec like any input."""
        if self.recording is not None:
            self.recording.inbound(self.sim_time_s, data, True)
        self.links[link].conn.dispatch(Chunk(data, time.monotonic(), True, None))
        if self.lockstep.frame_due:
            self.lockstep.run_due_frame(0)

    def note_handler_error(self) -> None:
        self._handler_errors += 1

    def note_datagrams(self, count: int) -> None:
        self._datagrams += count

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
            if cfg.memory is not None:
                conns.append(MavConnection(f"mem:{cfg.memory}", *ids))
            for conn in conns:
                if key is not None:
                    configure_signing(conn.codec, key, signing.link_id, signing.require)
                await conn.open()
        except BaseException:
            for conn in conns:
                await conn.close()
            raise
        self.links = [Link(self, conn, i) for i, conn in enumerate(conns)]
        self.lockstep.start()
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
        self.lockstep.stop()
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
        wind = self._wind
        sim = pers.sim
        if sim is not None and sim.active:  # the simulator's own parameters (sitl_mock/sim_params.py)
            sx, sy, sz = sim.step(self._t_us)
            bx, by, bz = wind or (0.0, 0.0, 0.0)
            wind = (bx + sx, by + sy, bz + sz)
        try:
            phys.step(thrust, rates, wind)
        except NonFiniteCommandError:
            self.stats.ignore("non-finite internal command")
            phys.step(0.0, (0.0, 0.0, 0.0), wind)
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
        assert self.recording is not None
        return self.recording.truth(t_us)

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

    def advance(self, limit_us: float, grant_us: int | None = None) -> None:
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
        lockstep = self.lockstep
        if grant_us is not None and self._t_us + dt > grant_us and lockstep.marker_for != grant_us:
            self._queue_markers()
            lockstep.marker_for = grant_us
        most = 0
        for link in self.links:
            sent = link.flush()
            if sent > most:
                most = sent
        self._datagrams += most

    async def yield_to_loop(self) -> None:
        """Let the event loop run once per datagram just sent (at least once): asyncio's UDP
        transport reads one datagram per loop iteration, so a receiver on this loop (a test's
        ground station, the bench's controller) keeps up instead of overflowing its socket."""
        n, self._datagrams = self._datagrams, 0
        for _ in range(max(1, min(n, 64))):
            await asyncio.sleep(0)

    def forget_datagrams(self) -> None:
        self._datagrams = 0

    def reanchor(self) -> None:
        self._anchor_wall = time.monotonic()
        self._anchor_us = self._t_us

    def on_stall(self) -> None:
        self.stats.lockstep_stalls += 1
        self.record("lockstep", "no grant: free-running")

    async def _run(self) -> None:
        tcfg = self.config.time
        rate_us_per_s = tcfg.speedup * 1e6
        dt = self.dt_us
        lockstep = self.lockstep
        self.reanchor()
        while True:
            if await lockstep.run_engaged():
                continue
            if lockstep.holding:
                await lockstep.wait(None)
                continue
            target = self._anchor_us + (time.monotonic() - self._anchor_wall) * rate_us_per_s
            if self._t_us + dt <= target:
                self.advance(target)
                await self.yield_to_loop()
            else:
                await lockstep.wait((self._t_us + dt - target) / rate_us_per_s)

    # ------------------------------------------------------------------ lockstep markers
    def _queue_markers(self) -> None:
        for link in self.links:
            link.queue_marker(self._t_us)

    def send_markers(self) -> None:
        self._queue_markers()
        for link in self.links:
            link.flush()


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host

