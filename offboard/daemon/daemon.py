"""The offboard daemon: connect, sequence the autopilot, fly the law, hand over safely.

Phases: ``connect`` → ``preroll`` (idle setpoints stream so the autopilot sees a live stream) →
``arming`` (PX4: DO_SET_MODE OFFBOARD then arm; ArduPilot: GUID_OPTIONS bit 3, GUIDED, arm with
retries) → ``flying`` (the law, the mission) → ``landing`` (the autopilot's land mode) or
``handover`` (Hold/Loiter or Land per config) → ``done``.

The control loop runs on one of two time bases:

* wall clock (a real SITL or vehicle), ``step_on_telemetry`` (default): the law is stepped as soon
  as a *complete new sample* has arrived — an attitude and a position both newer than those of the
  previous step — right after the chunk that completed it is decoded (as PX4's modules run on their
  input's publication), so the telemetry→setpoint latency is the decode and the step. The timer is
  the **watchdog**: when no new sample came within 1.5 periods of the previous setpoint (telemetry
  late, lost, or slower than the loop), it steps the law on the state it has (predicted to the
  newest vehicle time, ``predict_latency``) and sends on time; after a watchdog step the next is due
  one period later. Telemetry faster than the loop steps the law at the telemetry's rate (ask for
  it at the loop rate: ``telemetry_rate_hz: null``); slower (ArduPilot's 71 Hz into 100 Hz, PX4 SIH's
  125 Hz estimate into 250 Hz) is stepped on every sample, the watchdog filling the gaps longer
  than 1.5 periods. The law is always stepped with the *vehicle's* timestamp of the state it uses,
  so a replay of the log is exact. With ``step_on_telemetry: false`` the loop ticks every 1/rate s
  of ``time.monotonic()`` instead, and with ``phase_lock`` (and telemetry at the loop rate) the
  ticks are moved to come 1.5 ms after the attitude telemetry arrives (:mod:`offboard.daemon.phase_lock`);
* **lockstep** (the bundled mock with ``lockstep``): the daemon grants simulated time. After each
  setpoint it sends SYSTEM_TIME(time_boot_ms = next tick); the mock runs up to there, emits the
  telemetry due, then its own SYSTEM_TIME as an end-of-frame marker, on which the daemon ticks.

Safety (each ends the law; the daemon then asks for ``handover`` and confirms it in the HEARTBEAT
before it stops streaming, so the vehicle is never left in offboard without setpoints): telemetry
older than ``stale_after_s``, a mode change by someone else (then it only stops commanding), the
geofence, a controller error or a non-finite setpoint, a vehicle reboot, SIGINT/SIGTERM.

Unrelated traffic: once connected, only the target's autopilot (its system id, component 1) is
decoded; frames from any other source are dropped by the codec after reading their header and
counted (``MavCodec.accept_sources``); on UDP, datagrams from another address than the one the
vehicle's HEARTBEAT came from are not decoded at all (``pin_vehicle_address``, counted: those frames
claiming to be the vehicle are spoofed or misrouted). Each newly seen foreign system is logged once
("ignoring MAVLink from system N"), the first bad frame, unknown message id and foreign address once,
and the link's counters (filtered by system, bad frames by reason, unknown ids, other addresses,
queue peak and bound, drops in the transport, the kernel and the subscriptions, telemetry out of
order / duplicated / off the time base) are in :attr:`DaemonResult.link_stats` and, at the end, in
one ``link`` event (so in the recording). Before the target is known, only lockstep markers are used.

Vehicle time (:mod:`offboard.daemon.state`): a sample off the vehicle's time base (a late duplicate
of any age) is dropped and counted; a reboot is declared only when the new time base persists and
is corroborated, and then stops the law as before; event times never go backwards.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from offboard.clock import ManualClock, WallClock
from offboard.control import make_controller, make_velocity_filter
from offboard.control.types import NonFiniteInputError, Reference
from offboard.daemon.autopilot import MODES, AutopilotKind, kind_from_heartbeat, set_mode_params
from offboard.daemon.config import DaemonSettings
from offboard.daemon.lawstep import law_inputs
from offboard.daemon.link import CommandTimeout, VehicleLink
from offboard.daemon.mission import Mission, MissionRunner
from offboard.daemon.phase_lock import PhaseLock
from offboard.daemon.setpoint import IDLE, RateSetpoint, UnsafeSetpoint, encode, rate_setpoint
from offboard.daemon.state import StateAssembler
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.signing import apply_signing
from offboard.metrics import nearest_rank
from offboard.recording.writer import Recorder

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_LAND = 21
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_EXTENDED_SYS_STATE = 245
MSG_SYS_STATUS = 1
MSG_SYSTEM_TIME = 2
GUID_OPTIONS_THRUST = 8
MAV_PARAM_TYPE_INT32 = 6
ACCEPTED = 0


def _newer(key: tuple[int, int, int], used: tuple[int, int, int]) -> bool:
    """A complete new sample: both the attitude and the position advanced (or the vehicle rebooted)."""
    return key[0] != used[0] or (key[1] > used[1] and key[2] > used[2])


class DaemonError(RuntimeError):
    """The flight could not be done (the reason is the message); the vehicle was made safe if possible."""


#: Watchdog (``step_on_telemetry``): a telemetry step is followed by a timer step after this many periods.
WATCHDOG_PERIODS = 1.5


@dataclass
class LoopStats:
    periods_s: list[float] = field(default_factory=list)
    #: Per setpoint sent while flying: the age of the newest telemetry it used (its arrival → the send).
    latencies_s: list[float] = field(default_factory=list)
    #: Per complete new sample: its arrival → the send of the first setpoint made from it.
    sample_latencies_s: list[float] = field(default_factory=list)
    ticks: int = 0
    telemetry_steps: int = 0  #: ticks started by a complete new sample (``step_on_telemetry``)
    timer_steps: int = 0  #: ticks started by the timer (the watchdog, or every tick without it)
    wall_start_s: float = field(default_factory=time.monotonic)
    #: Wall clock only: each setpoint's send time minus its tick's scheduled time, s (and the period).
    lateness_s: list[float] = field(default_factory=list)
    period_s: float = 0.0

    def summary(self) -> dict[str, float | None]:
        pct = nearest_rank
        mean_period = statistics.fmean(self.periods_s) if self.periods_s else None
        return {
            "ticks": float(self.ticks),
            "loop_rate_hz": (1.0 / mean_period) if mean_period else None,
            "jitter_ms": statistics.pstdev(self.periods_s) * 1e3 if len(self.periods_s) > 1 else None,
            "latency_p50_ms": (pct(self.latencies_s, 0.5) or 0.0) * 1e3 if self.latencies_s else None,
            "latency_p99_ms": (pct(self.latencies_s, 0.99) or 0.0) * 1e3 if self.latencies_s else None,
            "sample_latency_p50_ms": (pct(self.sample_latencies_s, 0.5) or 0.0) * 1e3 if self.sample_latencies_s
            else None,
            "sample_latency_p99_ms": (pct(self.sample_latencies_s, 0.99) or 0.0) * 1e3 if self.sample_latencies_s
            else None,
            "telemetry_steps": float(self.telemetry_steps), "timer_steps": float(self.timer_steps),
            "lateness_p99_ms": (pct(self.lateness_s, 0.99) or 0.0) * 1e3 if self.lateness_s else None,
            "lateness_max_ms": max(self.lateness_s) * 1e3 if self.lateness_s else None,
            "late_setpoints": float(sum(x > self.period_s for x in self.lateness_s)) if self.lateness_s else None,
        }


#: Law-stop reasons of a flight that did not end as planned (besides someone else's mode change or disarm).
FAILED_STOPS = ("telemetry", "geofence", "controller", "vehicle rebooted", "take-off")
#: Law-stop reasons set when someone else took the vehicle (``OffboardDaemon._external``).
EXTERNAL_STOPS = ("the vehicle disarmed", "mode changed to ")


def stop_ok(reason: str) -> bool:
    """Whether a flight whose law stopped for *reason* (and whose hand-over was confirmed) ended as planned:
    the daemon's ``DaemonResult.ok``."""
    return not reason.startswith(FAILED_STOPS + EXTERNAL_STOPS)


@dataclass
class FlightRecord:
    """What the loop did, at the loop rate (columns as :data:`offboard.simulate.COLUMNS` where they exist)."""

    rows: dict[str, list[float]] = field(default_factory=dict)

    def add(self, **values: float) -> None:
        for k, v in values.items():
            self.rows.setdefault(k, []).append(v)


@dataclass
class DaemonResult:
    autopilot: str
    reason: str
    ok: bool
    modes: list[str]
    events: list[tuple[float, str]]
    offboard_start_s: float | None
    landed: bool
    disarmed: bool
    loop: dict[str, Any]
    record: FlightRecord
    link_stats: dict[str, Any]



class _Changed:
    """What ``_until`` waits on: woken by :meth:`set` (every message from the vehicle) or after its own
    timeout, whichever comes first — an ``asyncio.Event`` cleared before each wait plus an
    ``asyncio.timeout`` around it, in the same order of wake-ups (waiters woken in the order they
    began waiting, a timed-out one alone), without a timeout block per message."""

    __slots__ = ("_waiters",)

    def __init__(self) -> None:
        self._waiters: list[asyncio.Future[None]] = []

    def set(self) -> None:
        waiters, self._waiters = self._waiters, []
        for fut in waiters:
            if not fut.done():
                fut.set_result(None)

    async def wait(self, timeout_s: float) -> None:
        """Until the next :meth:`set`, or *timeout_s* (wall clock) have passed."""
        loop = asyncio.get_running_loop()
        fut = loop.create_future()
        self._waiters.append(fut)
        timer = loop.call_later(timeout_s, _wake, fut)
        try:
            await fut
        finally:
            timer.cancel()
            if fut in self._waiters:
                self._waiters.remove(fut)


def _wake(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)

class OffboardDaemon:
    def __init__(self, settings: DaemonSettings, mission: Mission, url: str, *, lockstep: bool = False,
                 stop: asyncio.Event | None = None, remotes: tuple[tuple[str, int], ...] = (),
                 recorder: Recorder | None = None) -> None:
        self.settings = settings
        self.cfg = settings.daemon
        self.mission = mission
        self.url = url
        self.lockstep = lockstep
        self.remotes = remotes
        #: Records every inbound chunk, tick, law step, setpoint and event (offboard.recording).
        self.recorder = recorder
        self.stop_request = stop or asyncio.Event()
        self.period_s = 1.0 / self.cfg.rate_hz
        self.controller = make_controller(settings.controller, output="rates")
        self.velocity_filter = make_velocity_filter(settings.controller)
        lim = settings.controller.limits
        self.max_rates = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
        self.assembler = StateAssembler(loop_rate_hz=self.cfg.rate_hz)
        self.kind: AutopilotKind = "px4"
        self.phase = "connect"
        self.events: list[tuple[float, str]] = []
        self.modes: list[str] = []
        self.stats = LoopStats()
        self._phase_lock: PhaseLock | None = None
        #: Wall clock, step_on_telemetry: step on each complete new sample (module docstring).
        self._event_driven = self.cfg.step_on_telemetry and not lockstep
        self._loop_running = False
        self._step_error: Exception | None = None
        self._deadline = 0.0  # time.monotonic() by which the next setpoint is due (the watchdog's)
        self._used: tuple[int, int, int] = (0, 0, 0)  # (reboots, attitude, position counts) of the last step
        self._credited: tuple[int, int, int] = (0, 0, 0)  # … of the last sample whose latency was counted
        self.record = FlightRecord()
        self.runner = MissionRunner(mission)
        self._mission_logged = 0  # runner.log lines already written as events
        self._setpoint: RateSetpoint = IDLE
        self._streaming = True
        self._frame = asyncio.Event()
        self._changed = _Changed()
        self._offboard_t0: float | None = None
        self._reason = ""
        self._law_stop: str | None = None
        self._external = False
        self._last_tick_wall: float | None = None
        #: Vehicle time (its telemetry and lockstep markers) as a clock that code can sleep on.
        self.vehicle_clock = ManualClock()
        self._wall = WallClock()
        self._takeoff_ref: Reference | None = None
        self._t_tick = -math.inf
        #: Set once the link's socket is open (an in-process lockstep vehicle may start after it).
        self.link_open = asyncio.Event()
        self._takeoff_done = False
        self._takeoff_t0: float | None = None
        self._ignored_systems: set[int] = set()
        self._bad_logged = False
        self._unknown_logged = False
        self._address_logged = False
        self._reboots_logged = 0
        self._forward_logged = 0
        self._off_base_logged = False

    # -- small helpers ------------------------------------------------------------------------
    def _now_vehicle(self) -> float:
        t = max(self.assembler.vehicle_time_s, self._t_tick)
        return t if math.isfinite(t) else 0.0

    def event(self, text: str, kind: str = "daemon") -> None:
        """Log *text* at the daemon's current vehicle time (the newest tick or telemetry time), never
        before the previous event (a reboot restarts the vehicle's clock; the log's does not)."""
        t = max(self.assembler.vehicle_time_s, self._t_tick)
        t = max(t if math.isfinite(t) else 0.0, self.events[-1][0] if self.events else 0.0)
        self.events.append((t, text))
        if self.recorder is not None:
            self.recorder.event(t, kind, text)

    @property
    def vehicle_time_s(self) -> float:
        t = self.assembler.vehicle_time_s
        return t if math.isfinite(t) else 0.0

    def _on_message(self, msg: Any, rx: float) -> None:
        if self.link.target_system is None and msg.get_msgId() != MSG_SYSTEM_TIME:
            return  # not connected yet: nothing to tell whose telemetry this is (lockstep markers aside)
        if not self.link.from_target(msg):
            return
        what = self.assembler.update(msg, rx)
        self._changed.set()
        if what == "heartbeat" and self.phase != "connect":
            mode = self.assembler.mode
            if not self.modes or self.modes[-1] != mode:
                self.modes.append(mode)
                self.event(f"mode {mode}{' (armed)' if self.assembler.armed else ''}")
        elif what == "marker" or (what in ("attitude", "position") and not self.lockstep):
            self.vehicle_clock.advance(self.vehicle_time_s)
            self._frame.set()
        if msg.get_type() == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.link.statustext.append((int(msg.severity), text))
            self.event(f"STATUSTEXT {text.rstrip(chr(0))}")

    @property
    def seq_clock(self) -> Any:
        """What the sequencing's timeouts and pauses count on: the vehicle's clock in lockstep (so a
        flight repeats exactly, however fast the machine runs it), else the wall clock."""
        return self.vehicle_clock if self.lockstep else self._wall

    async def _pause(self, dt_s: float) -> None:
        """Sleep *dt_s* on :attr:`seq_clock` (in lockstep at most ``link.wall_guard_s`` of wall time)."""
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(self.link.wall_guard_s if self.lockstep else None):
                await self.seq_clock.sleep(dt_s)

    async def _until(self, predicate: Callable[[], bool], timeout_s: float, wall: bool = False) -> bool:
        """Wait until *predicate* holds, re-checked on every message; False after *timeout_s* of
        :attr:`seq_clock` (in lockstep also after ``link.wall_guard_s`` × 10 of wall time), or of
        the wall clock with *wall* (liveness checks)."""
        clock = self._wall if wall else self.seq_clock
        deadline = clock.now() + timeout_s
        wall_deadline = time.monotonic() + max(timeout_s, self.link.wall_guard_s * 10)
        while not predicate():
            remaining = deadline - clock.now()
            if remaining <= 0 or time.monotonic() > wall_deadline:
                return False
            await self._changed.wait(min(remaining, 0.1))
        return True

    async def _await_mode(self, name: str, armed: bool | None = None, timeout_s: float | None = None) -> bool:
        """Wait until the HEARTBEAT shows mode *name* (and the armed state, if given). The state
        assembler takes that change — with the armed state given, or else unchanged — from a single
        HEARTBEAT; any other from two in a row (offboard/daemon/state.py)."""
        a = self.assembler
        a.expected = (name, a.armed if armed is None else armed)
        try:
            return await self._until(lambda: a.mode == name and (armed is None or a.armed == armed),
                                     timeout_s or self.cfg.mode_confirm_timeout_s)
        finally:
            a.expected = None

    async def _set_mode(self, name: str, retries: int = 5) -> bool:
        p1, p2, p3 = set_mode_params(self.kind, name)
        for _ in range(retries):
            if self.assembler.armed:
                p1 = float(int(p1) | 128)
            try:
                result = await self.link.command(MAV_CMD_DO_SET_MODE, p1, p2, p3)
            except CommandTimeout as exc:
                self.event(str(exc))
                continue
            if result == ACCEPTED:
                return await self._await_mode(name)
            self.event(f"DO_SET_MODE {name}: result {result}")
            await self._pause(0.2)
        return False

    # -- sequencing ---------------------------------------------------------------------------
    async def _request_streams(self) -> None:
        rate = self.cfg.telemetry_rate_hz or self.cfg.rate_hz
        for msg_id, hz in ((MSG_ATTITUDE, rate), (MSG_LOCAL_POSITION_NED, rate), (MSG_EXTENDED_SYS_STATE, 5.0)):
            with contextlib.suppress(CommandTimeout):
                result = await self.link.set_message_interval(msg_id, hz)
                if result != ACCEPTED:
                    self.event(f"SET_MESSAGE_INTERVAL {msg_id} @ {hz:g} Hz: result {result}")

    async def _wait_estimate(self) -> None:
        if not await self._until(lambda: self.assembler.complete, self.cfg.estimate_timeout_s):
            raise DaemonError(f"no attitude + position estimate within {self.cfg.estimate_timeout_s:g} s")

    async def _arm(self) -> None:
        deadline = self.seq_clock.now() + self.cfg.arm_timeout_s
        while True:
            try:
                result = await self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            except CommandTimeout as exc:  # a lossy link: keep trying until arm_timeout_s
                self.event(str(exc))
                result = -1
            if result == ACCEPTED and await self._await_mode(self.assembler.mode, armed=True):
                self.event("armed")
                return
            if self.seq_clock.now() > deadline:
                last = self.link.statustext[-1][1] if self.link.statustext else "no reason given"
                raise DaemonError(f"arming refused for {self.cfg.arm_timeout_s:g} s (last: {last})")
            await self._pause(0.5)

    async def _set_guid_options(self) -> float:
        """Set GUID_OPTIONS bit 3 (thrust as thrust) and verify the read-back; retried on a lossy link."""
        deadline = self.seq_clock.now() + self.cfg.arm_timeout_s
        while True:
            try:
                current = await self.link.param_get("GUID_OPTIONS")
                got = await self.link.param_set("GUID_OPTIONS", float(int(current) | GUID_OPTIONS_THRUST),
                                                MAV_PARAM_TYPE_INT32)
            except CommandTimeout as exc:
                if self.seq_clock.now() > deadline:
                    raise DaemonError(f"GUID_OPTIONS could not be set: {exc}") from None
                self.event(str(exc))
                continue
            if int(got) & GUID_OPTIONS_THRUST == 0:
                raise DaemonError(f"GUID_OPTIONS read back as {got:g}: bit 3 (thrust as thrust) not set")
            return got

    async def _sequence(self) -> None:
        """Bring the vehicle into offboard control (runs beside the loop, which is streaming)."""
        modes = MODES[self.kind]
        await self._request_streams()
        await self._wait_estimate()
        self.phase = "preroll"
        # The vehicle's clock (offboard.clock.ManualClock, advanced by its timestamps): the pre-roll
        # counts vehicle time, in lockstep as on a real link.
        await self.vehicle_clock.sleep_until(self.vehicle_time_s + self.cfg.stream_preroll_s)
        self.phase = "arming"
        if self.kind == "ardupilot":
            got = await self._set_guid_options()
            self.event(f"GUID_OPTIONS = {int(got)}")
            if not await self._set_mode(modes.offboard):
                raise DaemonError(f"the vehicle did not enter {modes.offboard}")
            await self._arm()
        else:
            if not await self._set_mode(modes.offboard):
                raise DaemonError(f"the vehicle did not enter {modes.offboard}")
            await self._arm()
        if not await self._await_mode(modes.offboard, armed=True):
            raise DaemonError(f"not armed in {modes.offboard}")
        self.controller.reset()
        if self.velocity_filter is not None:
            self.velocity_filter.reset()
        self._offboard_t0 = self.vehicle_time_s
        self.phase = "flying"
        self.event("offboard control started")

    # -- the loop -----------------------------------------------------------------------------
    def _law_step(self, t_s: float) -> RateSetpoint:
        """One step of the law in the ``flying`` phase; sets ``_law_stop`` on any safety event."""
        inputs = law_inputs(self.assembler, t_s, self.cfg.predict_latency, self.velocity_filter)
        if inputs is None:
            self._law_stop = "no state"
            return self._setpoint
        st = inputs.state
        ages = self.assembler.ages_s(time.monotonic())
        age = (t_s - self.assembler.state_time_s) if self.lockstep else max(ages["attitude"], ages["position"])
        if age > self.cfg.stale_after_s:
            self._law_stop = f"telemetry stale ({age * 1e3:.0f} ms)"
            c = self.assembler.candidate
            if c is not None and c.behind:
                self._law_stop += (f"; the vehicle's clock went back to {c.first_s:.3f} s (from {c.from_s:.3f} s): "
                                   "a reboot, if it persists")
            return self._setpoint
        if not self.cfg.geofence.contains(st.pos_enu_m):
            self._law_stop = f"geofence breached at {tuple(round(v, 2) for v in st.pos_enu_m)}"
            return self._setpoint
        ref = self._takeoff_reference(t_s, st) or self.runner.reference(t_s, st.pos_enu_m)
        self._note_mission()
        try:
            out = self.controller.step(inputs.t_law_s, st, ref, state_time_s=inputs.state_time_s)
            boost = self.kind == "ardupilot" and self.cfg.ardupilot_angle_boost
            sp = rate_setpoint(out, self.max_rates, st.euler_rad if boost else None)
        except (NonFiniteInputError, UnsafeSetpoint, ValueError) as exc:
            self._law_stop = f"controller: {exc}"
            return self._setpoint
        if self.recorder is not None:
            self.recorder.state(inputs.t_law_s, st)
            self.recorder.control(inputs.t_law_s, out, ref)
        self._record(t_s, st, ref, out)
        if self.runner.done:
            self._law_stop = "mission complete"
        return sp

    def _note_mission(self) -> None:
        """The mission runner's new log lines (segment started / reached / done) as ``mission`` events,
        at their own times, so a recording shows the mission's progress (and can be judged alone)."""
        log = self.runner.log
        for t, text in log[self._mission_logged:]:
            self.events.append((t, text))
            if self.recorder is not None:
                self.recorder.event(t, "mission", text)
        self._mission_logged = len(log)

    def _takeoff_reference(self, t_s: float, st: Any) -> Reference | None:
        """Vertical take-off first: hold the start position and heading and climb ``takeoff_altitude_m``.

        On the ground the airframe cannot tilt or turn, so chasing a far target's tilt and yaw from
        there only saturates the rate loop; the mission starts once the climb is 80 % done.
        """
        if self._takeoff_done:
            return None
        if self._takeoff_ref is None:
            x, y, z = st.pos_enu_m
            self._takeoff_ref = Reference(pos_enu_m=(x, y, z + self.cfg.takeoff_altitude_m), yaw_rad=st.euler_rad[2])
            self.event(f"take-off to {self.cfg.takeoff_altitude_m:g} m above the start")
        z_goal = self._takeoff_ref.pos_enu_m[2]
        if self._takeoff_t0 is None:
            self._takeoff_t0 = t_s
        elif t_s - self._takeoff_t0 > self.cfg.takeoff_timeout_s:
            self._law_stop = (f"take-off did not reach {self.cfg.takeoff_altitude_m:g} m within "
                              f"{self.cfg.takeoff_timeout_s:g} s")
        if st.pos_enu_m[2] >= z_goal - 0.2 * self.cfg.takeoff_altitude_m:
            self._takeoff_done = True
            self.event("take-off complete; mission started")
            return None
        return self._takeoff_ref

    def _record(self, t_s: float, st: Any, ref: Reference, out: Any) -> None:
        sg = out.signals
        row = {"t_s": t_s, "x_m": st.pos_enu_m[0], "y_m": st.pos_enu_m[1], "z_m": st.pos_enu_m[2],
               "vx_m_s": st.vel_enu_m_s[0], "vy_m_s": st.vel_enu_m_s[1], "vz_m_s": st.vel_enu_m_s[2],
               "roll_rad": st.euler_rad[0], "pitch_rad": st.euler_rad[1], "yaw_rad": st.euler_rad[2],
               "u1_n": out.thrust_n, "thrust_norm": out.thrust_norm, "p_rad_s": out.body_rates_flu_rad_s[0],
               "q_rad_s": out.body_rates_flu_rad_s[1], "r_rad_s": out.body_rates_flu_rad_s[2],
               "target_x": ref.pos_enu_m[0], "target_y": ref.pos_enu_m[1], "target_z": ref.pos_enu_m[2],
               "target_yaw": ref.yaw_rad, "roll_des_rad": sg.euler_desired_rad[0],
               "pitch_des_rad": sg.euler_desired_rad[1],
               "thrust_sat": float(sg.thrust_saturated), "tilt_sat": float(sg.tilt_saturated),
               "flying": 1.0 if self.phase == "flying" else 0.0,
               "takeoff": 0.0 if self._takeoff_done else 1.0}
        for i, c in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
            row[f"ref_{c}"] = sg.ref[i]
            row[f"d_hat_{c}"] = sg.d_hat[i]
            row[f"delta_hat_{c}"] = sg.delta_hat[i]
            row[f"e1_{c}"] = sg.e1[i]
        self.record.add(**row)

    def _send_setpoint(self, t_s: float) -> None:
        if not self._streaming:
            return
        boot_ms = round(t_s * 1e3)
        msg = encode(self.link.conn.mav, self._setpoint, self.link.target_system or 0, 1, boot_ms)
        frame = self.link.conn.send(msg)
        if self.recorder is not None:
            self.recorder.setpoint(t_s, self._setpoint.thrust_norm, self._setpoint.body_rates_frd_rad_s, boot_ms)
            self.recorder.outbound_frame(t_s, frame)
        a = self.assembler
        rx = max(a.attitude.rx_time_s, a.position.rx_time_s)
        if math.isfinite(rx) and self.phase == "flying":
            now = time.monotonic()
            self.stats.latencies_s.append(now - rx)
            key = self._sample_key()
            if _newer(key, self._credited):
                self.stats.sample_latencies_s.append(now - rx)
                self._credited = key

    def _grant(self, t_s: float) -> None:
        """Lockstep: let the simulated vehicle run up to *t_s* (SYSTEM_TIME.time_boot_ms)."""
        self.link.conn.send(self.link.conn.mav.system_time_encode(0, round(t_s * 1e3)))

    async def _wait_frame(self, t_s: float) -> bool:
        """Lockstep: wait for the vehicle's end-of-frame marker at *t_s*; False after the wall timeout."""
        return await self._wait_frame_for(t_s, self.cfg.lockstep_wait_wall_s)

    async def _bootstrap_grants(self) -> None:
        """Lockstep, before the vehicle is known: grant time frame by frame so it reaches its heartbeat."""
        t = self.period_s
        while True:
            self._grant(t)
            if await self._wait_frame_for(t, 0.2):
                t = (math.floor(self.assembler.marker_time_s / self.period_s + 1e-9) + 1) * self.period_s

    async def _wait_frame_for(self, t_s: float, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while self.assembler.marker_time_s + 1e-6 < t_s:
            self._frame.clear()
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            # The timeout wakes the wait like a marker would (this is the only waiter of _frame):
            # cheaper per frame than an asyncio.timeout block, and the loop re-checks either way.
            timer = asyncio.get_running_loop().call_later(remaining, self._frame.set)
            try:
                await self._frame.wait()
            finally:
                timer.cancel()
        return True

    def _sample_key(self) -> tuple[int, int, int]:
        a = self.assembler
        return a.reboots, a.attitude.count, a.position.count

    def _on_chunk_done(self, chunk: Any) -> None:
        """``step_on_telemetry``: step now if the chunk just decoded completed a new sample. (In the
        reader: an error is handed to the loop task, which raises it as its own would be.)"""
        if self._loop_running and self.phase != "done" and _newer(self._sample_key(), self._used):
            try:
                self._step_now("telemetry")
            except Exception as exc:
                self._loop_running = False
                self._step_error = exc

    def _step_now(self, trigger: str) -> None:
        """One wall-clock tick of the event-driven loop: the law, the setpoint, the next deadline."""
        now = time.monotonic()
        if self._last_tick_wall is not None:
            self.stats.periods_s.append(now - self._last_tick_wall)
        self._last_tick_wall = now
        self.stats.ticks += 1
        if trigger == "telemetry":
            self.stats.telemetry_steps += 1
        else:
            self.stats.timer_steps += 1
        self._used = self._sample_key()
        t_s = self.vehicle_time_s
        self._tick(t_s, trigger)
        sending = self._streaming
        self._send_setpoint(t_s)
        sent = time.monotonic()
        if sending:
            self.stats.lateness_s.append(sent - self._deadline)
        self._deadline = sent + self.period_s * (WATCHDOG_PERIODS if trigger == "telemetry" else 1.0)

    async def _event_loop(self) -> None:
        """``step_on_telemetry`` on the wall clock: telemetry steps run in the reader
        (:meth:`_on_chunk_done`); this task is the watchdog."""
        self.stats.period_s = self.period_s
        self._deadline = time.monotonic() + self.period_s
        self._loop_running = True
        try:
            while self.phase != "done":
                if self._step_error is not None:
                    raise self._step_error
                delay = self._deadline - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)  # the deadline may have moved meanwhile: look again
                    continue
                self._step_now("timer")
                await asyncio.sleep(0)
        finally:
            self._loop_running = False

    async def _loop(self) -> None:
        """Tick at the loop rate until the flight is over; commands run elsewhere, never in here."""
        if self._event_driven:
            await self._event_loop()
            return
        period = self.stats.period_s = self.period_s
        # Tick k is at k × period exactly (a running sum would drift by ~1 ns and put log times
        # behind the events written at them).
        k_next = math.floor(self.vehicle_time_s / period + 1e-9) + 1
        t_next = k_next * period
        wall = self._wall
        wall_next = time.monotonic()
        lock = PhaseLock(period) if self.cfg.phase_lock and not self.lockstep else None
        self._phase_lock = lock
        if self.lockstep:
            self._grant(t_next)
        while self.phase != "done":
            if self.lockstep:
                if not await self._wait_frame(t_next):
                    self._grant(t_next)  # lost, or the vehicle is gone: re-grant; safety sees the age
                t_s = t_next
            else:
                wall_next += period
                await wall.sleep_until(wall_next)
                t_s = self.vehicle_time_s
            now = time.monotonic()
            if self._last_tick_wall is not None:
                self.stats.periods_s.append(now - self._last_tick_wall)
            self._last_tick_wall = now
            self.stats.ticks += 1
            self.stats.timer_steps += 1
            self._tick(t_s, None if self.lockstep else "timer")
            sending = self._streaming
            self._send_setpoint(t_s)
            if sending and not self.lockstep:
                self.stats.lateness_s.append(time.monotonic() - wall_next)
            if lock is not None:
                att = self.assembler.attitude
                wall_next += lock.correction(now, att.rx_time_s, att.count)
            k_next += 1
            t_next = k_next * period
            if self.lockstep:
                self._grant(t_next)
            await asyncio.sleep(0)

    def _loop_summary(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.stats.summary())
        out["step_on_telemetry"] = self._event_driven
        lock = self._phase_lock
        out["phase_locked"] = lock.locked_ticks / lock.ticks if lock is not None and lock.ticks else None
        out["phase_shift_ms"] = lock.total_shift_s * 1e3 if lock is not None else None
        return out

    def _record_chunk(self, ch: Any) -> None:
        """Record an inbound chunk on the vehicle's clock (like everything else in the file), in
        arrival order; on a real link with its wall-clock receive time too."""
        assert self.recorder is not None
        self.recorder.inbound_frame(self._now_vehicle(), ch.data, ch.datagram,
                                    ignored="other address" if self.link.conn.from_other_address(ch) else None,
                                    t_mono_s=None if self.lockstep else ch.rx_time_s)

    def _note_link_drops(self) -> None:
        """Log each newly filtered source system and the first bad frame, once (per tick: cheap)."""
        st = self.link.conn.codec.stats
        if len(st.filtered_by_system) != len(self._ignored_systems):
            target = self.link.target_system
            for sysid in sorted(set(st.filtered_by_system) - self._ignored_systems):
                self._ignored_systems.add(sysid)
                self.event(f"ignoring MAVLink from other components of system {sysid} (only the autopilot, "
                           "component 1, is followed)" if sysid == target else
                           f"ignoring MAVLink from system {sysid} (following system {target})", "link")
        if st.frames_bad and not self._bad_logged:
            self._bad_logged = True
            first = next(iter(st.bad_reasons), "?")
            self.event(f"dropping bad frames (first: {first}); counted per reason", "link")
        if st.other_address_chunks and not self._address_logged:
            self._address_logged = True
            self.event(f"ignoring datagrams from other addresses than the vehicle's {self.link.vehicle_peer} "
                       f"(so far {st.other_address_frames} frames of them claimed to be system "
                       f"{self.link.target_system}); counted", "link")
        if st.frames_unknown and not self._unknown_logged:
            self._unknown_logged = True
            first_id = next(iter(st.unknown_ids), "?")
            self.event(f"ignoring MAVLink messages of ids the dialect does not know (first: {first_id}); "
                       "counted per id", "link")

    def link_counters(self) -> dict[str, Any]:
        """What the inbound path dropped and why, and how long its queues got (see the module doc)."""
        conn = self.link.conn
        tr = conn.transport
        kernel = getattr(tr, "kernel_drops", None)
        a = self.assembler.stats
        return {"other_system": self.link.stats.other_system + conn.codec.stats.filtered,
                "filtered_by_system": dict(conn.codec.stats.filtered_by_system),
                "codec_bad": dict(conn.codec.stats.bad_reasons),
                "unknown_message_id": dict(conn.codec.stats.unknown_ids),
                "other_address_chunks": conn.codec.stats.other_address_chunks,
                "other_address_vehicle_frames": conn.codec.stats.other_address_frames,
                "dropped_in": tr.stats.dropped_in, "queue_peak": tr.stats.queue_peak, "queue_max": tr.queue_max,
                "kernel_drops": kernel() if kernel is not None else None,
                "subscription_dropped": conn.subscription_dropped,
                "telemetry_out_of_order": a.stale_order, "telemetry_duplicates": a.duplicates,
                "telemetry_redundant": a.redundant, "telemetry_off_base": a.off_base,
                "telemetry_time_bases_dropped": a.time_bases_dropped,
                "heartbeats_unconfirmed": a.heartbeats_unconfirmed,
                "telemetry_non_finite": dict(a.non_finite)}

    def _note_reboot(self) -> None:
        """Log a reboot or a forward jump of the vehicle's clock the state assembler adopted, once each
        (per tick, and at the end in case the loop had already stopped), and the first sample off
        the vehicle's time base (a late duplicate, or the start of a reboot)."""
        a = self.assembler
        if a.stats.off_base and not self._off_base_logged:
            self._off_base_logged = True
            c = a.candidate
            where = f" (first: stamped {c.first_s:.3f} s at vehicle time {c.from_s:.3f} s)" if c is not None else ""
            self.event(f"ignoring telemetry off the vehicle's time base{where}; counted, and taken as a reboot "
                       "only if it persists", "link")
        if a.reboots == self._reboots_logged and a.forward_jumps == self._forward_logged:
            return
        c = a.last_time_base
        how = (f"{c.samples} samples over {c.span_s:.2f} s, "
               f"{'HEARTBEAT' if c.heartbeat else 'SYSTEM_TIME'} on the new clock" if c is not None else "")
        if a.reboots != self._reboots_logged:
            self._reboots_logged = a.reboots
            before, after = a.last_reboot_jump_s or (math.nan, math.nan)
            self.event(f"vehicle clock went back from {before:.3f} s to {after:.3f} s and stayed there ({how}): "
                       "taken as a reboot, the state from before it is forgotten")
        if a.forward_jumps != self._forward_logged:
            self._forward_logged = a.forward_jumps
            before, after = a.last_forward_jump_s or (math.nan, math.nan)
            self.event(f"vehicle clock jumped ahead from {before:.3f} s to {after:.3f} s and stayed there ({how})")

    def _tick(self, t_s: float, trigger: str | None = None) -> None:
        self._t_tick = t_s
        a = self.assembler
        a.tick()  # a candidate time base must last so many ticks (the replay calls it at each tick too)
        self._note_link_drops()
        self._note_reboot()
        if self.recorder is not None:
            self.recorder.tick(t_s, a.state_time_s, self.phase, target_system=self.link.target_system,
                               trigger=trigger, t_mono_s=None if self.lockstep else time.monotonic())
        if self.phase == "flying":
            if a.reboots:
                self._law_stop = "vehicle rebooted (timestamps went back)"
            elif not a.armed:
                self._external = True
                self._law_stop = "the vehicle disarmed (failsafe or another client)"
                self._streaming = False
            elif a.mode != MODES[self.kind].offboard:
                self._external = True
                self._law_stop = f"mode changed to {a.mode} by someone else"
                self._streaming = False
            elif self.stop_request.is_set():
                self._law_stop = "stop requested (signal)"
            else:
                self._setpoint = self._law_step(t_s)
        elif self.phase in ("handover", "landing") and self._streaming and self._offboard_t0 is not None:
            # Keep flying the law (holding the last reference) until the autopilot confirms the new
            # mode; _law_step keeps the previous setpoint if the state is unusable.
            stop = self._law_stop
            self._setpoint = self._law_step(t_s)
            self._law_stop = stop
        elif self.phase in ("preroll", "arming", "connect", "starting"):
            self._setpoint = IDLE

    # -- ending -------------------------------------------------------------------------------
    async def _finish(self, reason: str) -> None:
        """Stop the law and hand the vehicle back, confirming the mode before the stream stops."""
        modes = MODES[self.kind]
        self.event(f"law stopped: {reason}")
        if self._external:
            self.phase = "done"
            return
        # Hold the current position with the law while the mode change is negotiated.
        if reason == "mission complete" and self.mission.land_at_end:
            self.phase = "landing"
            wanted = modes.land
        else:
            self.phase = "handover"
            wanted = modes.land if self.cfg.handover == "land" else modes.hold
        ok = False
        try:
            if wanted == modes.land and self.kind == "px4":
                result = await self.link.command(MAV_CMD_NAV_LAND, math.nan, math.nan, math.nan, math.nan,
                                                 math.nan, math.nan, math.nan)
                ok = result == ACCEPTED and await self._await_mode(wanted)
            else:
                ok = await self._set_mode(wanted, retries=3)
            if not ok and wanted != modes.land:
                self.event(f"{wanted} not confirmed; asking for {modes.land}")
                wanted = modes.land
                ok = await self._set_mode(wanted, retries=3)
        except CommandTimeout as exc:
            self.event(f"hand-over command unanswered: {exc}")
        self._streaming = False
        self.event(f"hand-over to {wanted} {'confirmed' if ok else 'NOT confirmed'}")
        if ok and wanted == modes.land:
            # The disarm is awaited: one HEARTBEAT shows it (PX4 also returns to the mode chosen last).
            self.assembler.expected = (None, False)
            try:
                await self._until(lambda: not self.assembler.armed, self.cfg.landing_timeout_s)
            finally:
                self.assembler.expected = None
            self.event("landed and disarmed" if not self.assembler.armed else "landing timed out")
        self.phase = "done"
        if not ok:
            raise DaemonError(f"{reason}; and the hand-over to {wanted} was not confirmed")

    async def _watch(self) -> str:
        """Wait for the reason the law must stop (returns it)."""
        while True:
            await self._until(lambda: bool(self._law_stop) or self.stop_request.is_set(), 0.1, wall=True)
            if self._law_stop:
                return self._law_stop
            if self.stop_request.is_set():
                self._law_stop = "stop requested (signal)"
                return self._law_stop
            hb_age = time.monotonic() - self.assembler.heartbeat.rx_time_s
            if hb_age > self.cfg.heartbeat_lost_s:
                raise DaemonError(f"the vehicle stopped answering (no HEARTBEAT for {hb_age:.1f} s)")

    async def run(self) -> DaemonResult:
        async with MavConnection(self.url, system_id=self.cfg.sysid or 1, component_id=191,
                                 remotes=self.remotes) as conn:
            apply_signing(conn.codec, self.cfg.signing)
            self.link = VehicleLink(conn, self.cfg.sysid)
            if self.lockstep:
                self.link.clock = self.vehicle_clock  # command retries on the vehicle's time (link.py)
            conn.on_message.append(lambda m, ch: self._on_message(m, ch.rx_time_s))
            if self._event_driven:
                conn.on_chunk_done.append(self._on_chunk_done)
            if self.recorder is not None:
                conn.on_chunk.append(self._record_chunk)
            self.link_open.set()
            if conn.endpoint.scheme in ("udpout", "tcp", "serial"):
                self.link.send_heartbeat()  # a listening vehicle must hear us first
            bootstrap = (asyncio.get_running_loop().create_task(self._bootstrap_grants(), name="bootstrap")
                         if self.lockstep else None)
            try:
                hb = await self.link.wait_for_vehicle(self.cfg.connect_timeout_s)
            finally:
                if bootstrap is not None:
                    bootstrap.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await bootstrap
            conn.mav.srcSystem = self.link.target_system  # a companion shares the vehicle's sysid
            # From now on only the target's autopilot is decoded; the rest is dropped at its header.
            conn.codec.accept_sources = frozenset({(self.link.target_system, self.link.target_component)})
            # … and, on UDP, only from the address its HEARTBEAT came from (pin_vehicle_address).
            if self.cfg.pin_vehicle_address and self.link.vehicle_peer is not None:
                conn.accept_peer = self.link.vehicle_peer
            detected = kind_from_heartbeat(int(hb.autopilot))
            if self.cfg.autopilot != "auto":
                self.kind = self.cfg.autopilot
            elif detected is None:
                raise DaemonError(f"unknown autopilot type {hb.autopilot} in HEARTBEAT; use --autopilot")
            else:
                self.kind = detected
            self.assembler.kind = self.kind
            self.assembler.update(hb, time.monotonic())
            if not self.modes or self.modes[-1] != self.assembler.mode:
                self.modes.append(self.assembler.mode)
            self.event(f"connected to system {self.link.target_system} ({self.kind}), mode {self.assembler.mode}")
            self.phase = "starting"
            # In lockstep on the vehicle's clock: a heartbeat at a wall-clock moment would draw the
            # mock's link-fault generator at a different place in each run.
            self.link.start_heartbeat(self.seq_clock)
            loop = asyncio.get_running_loop().create_task(self._loop(), name="control loop")
            ok = False
            try:
                seq = asyncio.get_running_loop().create_task(self._sequence(), name="sequencing")
                watch = asyncio.get_running_loop().create_task(self._watch(), name="watch")
                pending: set[asyncio.Task[Any]] = {seq, watch, loop}
                while True:
                    done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
                    if loop in done:
                        raise loop.exception() or DaemonError("the control loop ended unexpectedly")
                    if seq in done and seq.exception() is not None:
                        watch.cancel()
                        raise seq.exception()  # type: ignore[misc]
                    if watch in done:
                        reason = watch.result()
                        break
                await self._finish(reason)
                self._reason = reason
                ok = not self._external and stop_ok(reason)
            except (DaemonError, CommandTimeout) as exc:
                self._reason = str(exc)
                self.event(f"error: {exc}")
                if self.phase in ("flying", "arming", "preroll"):
                    with contextlib.suppress(DaemonError, CommandTimeout):
                        await self._finish(str(exc))
            finally:
                self.phase = "done"
                for task in asyncio.all_tasks():
                    if task.get_name() in ("sequencing", "watch"):
                        task.cancel()
                loop.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await loop
                await self.link.stop()
                self._note_reboot()
                counters = self.link_counters()
                self.event("link counters: " + json.dumps(counters, sort_keys=True), "link")
            return DaemonResult(
                autopilot=self.kind, reason=self._reason, ok=ok, modes=self.modes, events=self.events,
                offboard_start_s=self._offboard_t0, landed=self.assembler.landed,
                disarmed=not self.assembler.armed, loop=self._loop_summary(), record=self.record,
                link_stats={**counters, "commands": dict(self.link.stats.commands)})
