"""The offboard daemon: connect, sequence the autopilot, fly the law, hand over safely — the I/O around
the sans-IO :class:`~offboard.daemon.supervisor.FlightSupervisor`.

Pieces (docs/daemon.md has the picture): the link (:class:`~offboard.daemon.link.VehicleLink` over a
:class:`~offboard.mavlink.connection.MavConnection`), the vehicle's state
(:class:`~offboard.daemon.state.StateAssembler`, fed every message), the supervisor (every decision: its
legs — a take-off, then the mission — its output stage, its stop reasons), a tick scheduler
(:mod:`offboard.daemon.schedulers`: on telemetry with a watchdog, on the timer, or lockstep), the
autopilot sequencing (:mod:`offboard.daemon.sequencing`) and the link's diagnostics
(:mod:`offboard.daemon.diagnostics`).

Tasks: the control loop (the scheduler), the sequencing (into offboard control), the watch (waits for
the reason the law must stop; a vehicle that stopped answering) and the link's heartbeat. Once the
watch has a stop the daemon asks for the supervisor's hand-over and confirms it in the HEARTBEAT before
the stream stops, so the vehicle is never left in offboard without setpoints.

Unrelated traffic: once connected, only the target's autopilot (its system id, component 1) is
decoded; frames from any other source are dropped by the codec after reading their header and
counted (``MavCodec.accept_sources``); on UDP, datagrams from another address than the one the
vehicle's HEARTBEAT came from are not decoded at all (``pin_vehicle_address``). Before the target is
known, only lockstep markers are used.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import time
from collections.abc import Sequence
from typing import Any

from offboard.clock import ManualClock, WallClock
from offboard.daemon.autopilot import AutopilotKind, kind_from_heartbeat
from offboard.daemon.config import DaemonSettings
from offboard.daemon.diagnostics import LinkDiagnostics, link_counters
from offboard.daemon.legs import Leg, SourceLeg, TakeoffLeg
from offboard.daemon.link import CommandTimeout, VehicleLink
from offboard.daemon.mission import Mission, MissionRunner
from offboard.daemon.outcome import DaemonResult, FlightRecord, LinkCounters, Phase, Stop, StopCause
from offboard.daemon.output import LawOutput, OutputStage, make_output
from offboard.daemon.schedulers import LoopStats, Trigger, make_scheduler, sample_key
from offboard.daemon.sequencing import AutopilotSequencer, Changed, DaemonError, HandoverNotConfirmed, Waits, error_stop
from offboard.daemon.state import StateAssembler
from offboard.daemon.supervisor import AfterLastLeg, FlightSupervisor
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.signing import apply_signing
from offboard.recording.writer import Recorder
from offboard.trajectory.limits import Limits

MSG_SYSTEM_TIME = 2

__all__ = ["DaemonError", "DaemonResult", "FlightRecord", "OffboardDaemon"]


async def _ended(task: asyncio.Task[Any] | None) -> None:
    """Cancel *task* (the sequencing into offboard) and wait until it has ended: once the law has
    stopped, the hand-over is the only thing asked of the vehicle — a sequencing still arming or asking
    for the offboard mode would otherwise do so behind the Hold the hand-over confirms."""
    if task is None or task.done():
        return
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError, DaemonError, CommandTimeout):
        await task


class OffboardDaemon:
    """Fly *mission* (after a take-off) on the vehicle at *url*; :meth:`run` returns the result.
    *mission* may be None when *legs* are given (a live reference stream).

    *takeoff*: False to fly the mission from where the vehicle is. *legs*: what to fly instead of the
    take-off and the mission (the mission still says whether to land at the end); *after_last_leg*: end
    the flight when they are done, or hold. *output*: the output stage (default: the law →
    SET_ATTITUDE_TARGET; :func:`~offboard.daemon.output.make_output` of the settings: the autopilot's own
    position control → SET_POSITION_TARGET_LOCAL_NED for ``controller.variant: autopilot``). *start_gate*:
    once connected, wait for it before sequencing into offboard control (the Python API opens it at its
    take-off); idle setpoints stream meanwhile and nothing is asked of the vehicle."""

    def __init__(self, settings: DaemonSettings, mission: Mission | None, url: str, *, lockstep: bool = False,
                 stop: asyncio.Event | None = None, remotes: tuple[tuple[str, int], ...] = (),
                 recorder: Recorder | None = None, takeoff: bool = True, legs: Sequence[Leg] | None = None,
                 after_last_leg: AfterLastLeg = AfterLastLeg.END_FLIGHT, output: OutputStage | None = None,
                 start_gate: asyncio.Event | None = None) -> None:
        self.settings = settings
        self.cfg = cfg = settings.daemon
        self.mission = mission
        self.url = url
        self.lockstep = lockstep
        self.remotes = remotes
        self.stop_request = stop or asyncio.Event()
        self.start_gate = start_gate
        self.period_s = 1.0 / cfg.rate_hz
        self.assembler = StateAssembler(loop_rate_hz=cfg.rate_hz)
        self.output: OutputStage = output or make_output(settings)
        #: Vehicle time of the last setpoint sent (the output stage's send_period_s paces the stream).
        self._sent_s = -math.inf
        self.runner = MissionRunner(mission, limits=Limits.from_settings(settings)) if mission is not None else None
        if legs is None:
            if self.runner is None:
                raise ValueError("OffboardDaemon: give a mission or the legs to fly")
            first: list[Leg] = [TakeoffLeg(cfg.takeoff_altitude_m, cfg.takeoff_timeout_s)] if takeoff else []
            legs = [*first, SourceLeg(self.runner)]
        # The law waits for the motors (offboard/daemon/spool.py); another output stage flies no thrust of its own.
        spool = (self.output.spool_setpoint(cfg.takeoff_spool_thrust_of_weight)
                 if cfg.takeoff_waits_for_motors and isinstance(self.output, LawOutput) else None)
        self.supervisor = FlightSupervisor(cfg, self.assembler, self.output, legs, after_last_leg=after_last_leg,
                                           land_at_end=mission.land_at_end if mission is not None else True,
                                           spool_setpoint=spool)
        self.recorder = recorder
        self.stats = LoopStats()
        self.scheduler = make_scheduler(lockstep=lockstep, step_on_telemetry=cfg.step_on_telemetry,
                                        phase_lock=cfg.phase_lock, period_s=self.period_s, vehicle=self.assembler,
                                        stats=self.stats, lockstep_wait_wall_s=cfg.lockstep_wait_wall_s)
        self.diagnostics = LinkDiagnostics(self.supervisor.event)
        #: Vehicle time (its telemetry and lockstep markers) as a clock that code can sleep on.
        self.vehicle_clock = ManualClock()
        self._wall = WallClock()
        self._changed = Changed()
        #: Set once the link's socket is open (an in-process lockstep vehicle may start after it).
        self.link_open = asyncio.Event()
        self._phase_events: dict[Phase, asyncio.Event] = {}
        self.supervisor.on_phase.append(self._phase_entered)
        self.sequencer: AutopilotSequencer | None = None
        #: Vehicle time of the target's latest HEARTBEAT (its age in lockstep: see _heartbeat_age_s).
        self._heartbeat_vehicle_s: float | None = None

    # -- what the outside sees ----------------------------------------------------------------
    @property
    def recorder(self) -> Recorder | None:
        """Records every inbound chunk, tick, law step, setpoint and event (offboard.recording)."""
        return self._recorder

    @recorder.setter
    def recorder(self, rec: Recorder | None) -> None:
        self._recorder = rec
        self.supervisor.sink = self.supervisor.events.sink = rec

    @property
    def phase(self) -> Phase:
        return self.supervisor.phase

    @property
    def kind(self) -> AutopilotKind:
        return self.supervisor.kind

    @property
    def events(self) -> list[tuple[float, str]]:
        return self.supervisor.events.entries

    @property
    def vehicle_time_s(self) -> float:
        return self.supervisor.vehicle_time_s

    @property
    def finished(self) -> bool:
        return self.supervisor.phase is Phase.DONE

    def event(self, text: str, kind: str = "daemon") -> float:
        """Log *text* at the daemon's current vehicle time, never before the previous event."""
        return self.supervisor.event(text, kind)

    def _phase_entered(self, phase: Phase) -> None:
        ev = self._phase_events.get(phase)
        if ev is not None:
            ev.set()

    async def wait_phase(self, phase: Phase) -> None:
        """Until the flight has entered *phase* (at once if it already has)."""
        if any(p is phase for _, p in self.supervisor.phases):
            return
        await self._phase_events.setdefault(phase, asyncio.Event()).wait()

    @property
    def seq_clock(self) -> Any:
        """What the sequencing's timeouts and pauses count on: the vehicle's clock in lockstep (so a
        flight repeats exactly, however fast the machine runs it), else the wall clock."""
        return self.vehicle_clock if self.lockstep else self._wall

    # -- inbound ------------------------------------------------------------------------------
    def on_message(self, msg: Any, rx: float) -> None:
        """Every decoded message of the link (its receive time *rx*, wall clock)."""
        if self.link.target_system is None and msg.get_msgId() != MSG_SYSTEM_TIME:
            return  # not connected yet: nothing to tell whose telemetry this is (lockstep markers aside)
        if not self.link.from_target(msg):
            return
        what = self.assembler.update(msg, rx)
        self._changed.set()
        if what == "heartbeat":
            self._heartbeat_vehicle_s = self.vehicle_time_s
            if self.phase is not Phase.CONNECT:
                self.supervisor.note_mode()
        elif what == "marker" or (what in ("attitude", "position") and not self.lockstep):
            self.vehicle_clock.advance(self.vehicle_time_s)
            self.scheduler.on_frame()
        mtype = msg.get_type()
        if mtype == "COMMAND_ACK" and self.sequencer is not None:
            self.sequencer.note_ack(msg)
        elif mtype == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.link.statustext.append((int(msg.severity), text))
            self.event(f"STATUSTEXT {text.rstrip(chr(0))}")

    def _record_chunk(self, ch: Any) -> None:
        """Record an inbound chunk on the vehicle's clock (like everything else in the file), in
        arrival order; on a real link with its wall-clock receive time too."""
        assert self.recorder is not None
        self.recorder.inbound_frame(self.supervisor.now_s, ch.data, ch.datagram,
                                    ignored="other address" if self.link.conn.from_other_address(ch) else None,
                                    t_mono_s=None if self.lockstep else ch.rx_time_s)

    # -- a tick (the scheduler's TickCore) ----------------------------------------------------
    def step(self, t_s: float, trigger: Trigger | None = None) -> bool:
        """One control tick at vehicle time *t_s* and the setpoint's send; whether one was sent."""
        sup = self.supervisor
        sup.begin_tick(t_s)
        self.diagnostics.note_drops(self.link)
        self.diagnostics.note_clock(self.assembler)
        if self.recorder is not None:
            self.recorder.tick(t_s, self.assembler.state_time_s, sup.phase, reset=sup.law_reset,
                               target_system=self.link.target_system,
                               trigger=trigger, t_mono_s=None if self.lockstep else time.monotonic())
        if self.stop_request.is_set():
            sup.request(Stop(StopCause.SIGNAL))
        sup.control(t_s, None if self.lockstep else time.monotonic())
        return self._send(t_s)

    def _send(self, t_s: float) -> bool:
        sup = self.supervisor
        sp = sup.setpoint
        if not sup.streaming or sp is None:
            return False
        # A stage that streams slower than the loop (the autopilot's own position control: 50 Hz) sends on the
        # first tick at least its period after the last send (half a tick of slack: ticks are on a grid); a
        # vehicle clock that went back (a reboot) does not hold the stream back.
        period = self.output.send_period_s
        if period > 0.0 and 0.0 <= t_s - self._sent_s < period - 0.5 * self.period_s:
            return False
        self._sent_s = t_s
        conn = self.link.conn
        boot_ms = round(t_s * 1e3)
        frame = conn.send(self.output.encode(conn.mav, sp, self.link.target_system or 0, 1, boot_ms))
        if self.recorder is not None:
            self.output.record_setpoint(self.recorder, t_s, sp, boot_ms)
            self.recorder.outbound_frame(t_s, frame)
        a = self.assembler
        rx = max(a.attitude.rx_time_s, a.position.rx_time_s)
        if math.isfinite(rx) and sup.phase is Phase.FLYING:
            self.stats.sent(time.monotonic(), rx, sample_key(a))
        return True

    # -- ending -------------------------------------------------------------------------------
    async def _finish(self, stop: Stop) -> None:
        """Stop the law and hand the vehicle back, confirming the mode before the stream stops."""
        sup = self.supervisor
        plan = sup.law_stopped(stop)
        if plan is None:
            return
        assert self.sequencer is not None
        # The law holds the current reference while the mode change is negotiated.
        outcome = await self.sequencer.hand_over(plan)
        sup.handed_over(outcome)
        if outcome.confirmed and outcome.mode == sup.mode_set.land:
            sup.landed(await self.sequencer.await_disarm())
        sup.finish()
        if not outcome.confirmed:
            raise HandoverNotConfirmed(stop, str(outcome.mode))

    #: The watch looks at the vehicle's HEARTBEAT at least this often, s of wall time.
    WATCH_POLL_S = 0.1

    async def _watch(self) -> Stop:
        """Wait for the reason the law must stop (returns it): checked on every message from the vehicle.
        In lockstep a stop is taken on a message only — the vehicle's next frame after the tick that set
        it — never on this task's wall-clock timer, whose moment between a tick and the next frame would
        otherwise decide the tick the hand-over starts at; unless no message came for
        ``lockstep_wait_wall_s`` (the vehicle is gone: there is no next frame to wait for)."""
        sup, changed = self.supervisor, self._changed
        seen, heard_s = changed.count, time.monotonic()

        def take() -> bool:
            nonlocal seen, heard_s
            new, seen = changed.count != seen, changed.count
            if new:
                heard_s = time.monotonic()
            if sup.pending is None and not self.stop_request.is_set():
                return False
            return new or not self.lockstep or time.monotonic() - heard_s >= self.cfg.lockstep_wait_wall_s

        while True:
            deadline = time.monotonic() + self.WATCH_POLL_S
            while not take():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                await changed.wait(remaining)
            else:
                break
            self._check_heartbeat()
        if sup.pending is None:
            sup.pending = Stop(StopCause.SIGNAL)
        return sup.pending

    def _check_heartbeat(self) -> None:
        if (hb_age := self._heartbeat_age_s()) > self.cfg.heartbeat_lost_s:
            raise DaemonError(Stop(StopCause.VEHICLE_SILENT, f"no HEARTBEAT for {hb_age:.1f} s"))

    def _heartbeat_age_s(self) -> float:
        """Age of the target's latest HEARTBEAT, s of wall time; in lockstep the smaller of that and its
        age on the vehicle's clock. A machine that runs a lockstep flight slower than real time (a
        loaded CI runner) can take more than ``heartbeat_lost_s`` of wall time for one simulated second
        of the vehicle's 1 Hz HEARTBEAT: that is not a silent vehicle. (A vehicle that sends no frame at
        all is the lockstep scheduler's ``lockstep_wait_wall_s``.)"""
        wall_s = time.monotonic() - self.assembler.heartbeat.rx_time_s
        if not self.lockstep:
            return wall_s
        if self._heartbeat_vehicle_s is None:  # none since the connecting one: count from now
            self._heartbeat_vehicle_s = self.vehicle_time_s
        return min(wall_s, self.vehicle_time_s - self._heartbeat_vehicle_s)

    async def _enter_offboard(self) -> None:
        """Into offboard control, once the start gate (if any) is open."""
        if self.start_gate is not None:
            await self.start_gate.wait()
        assert self.sequencer is not None
        await self.sequencer.enter_offboard()

    def _connected(self, hb: Any) -> None:
        """The vehicle's first HEARTBEAT *hb*: only its autopilot is followed from now on; its kind."""
        conn, link = self.link.conn, self.link
        target = link.target_system
        assert target is not None  # wait_for_vehicle sets it
        conn.mav.srcSystem = target  # a companion shares the vehicle's sysid
        # From now on only the target's autopilot is decoded; the rest is dropped at its header.
        conn.codec.accept_sources = frozenset({(target, link.target_component)})
        # … and, on UDP, only from the address its HEARTBEAT came from (pin_vehicle_address).
        if self.cfg.pin_vehicle_address and link.vehicle_peer is not None:
            conn.accept_peer = link.vehicle_peer
        detected = kind_from_heartbeat(int(hb.autopilot))
        kind: AutopilotKind
        if self.cfg.autopilot != "auto":
            kind = self.cfg.autopilot
        elif detected is None:
            raise DaemonError(Stop(StopCause.UNKNOWN_AUTOPILOT, str(hb.autopilot)))
        else:
            kind = detected
        sup = self.supervisor
        sup.connected(kind)
        self.assembler.update(hb, time.monotonic())
        sup.note_mode()
        sup.event(f"connected to system {link.target_system} ({kind}), mode {self.assembler.mode}")
        sup.enter(Phase.STARTING)

    async def run(self) -> DaemonResult:
        async with MavConnection(self.url, system_id=self.cfg.sysid or 1, component_id=191,
                                 remotes=self.remotes) as conn:
            apply_signing(conn.codec, self.cfg.signing)
            self.link = link = VehicleLink(conn, self.cfg.sysid)
            if self.lockstep:
                link.clock = self.vehicle_clock  # command retries on the vehicle's time (link.py)
            self._waits = Waits(self.seq_clock, self._changed, lambda: link.wall_guard_s, self.lockstep)
            conn.on_message.append(lambda m, ch: self.on_message(m, ch.rx_time_s))
            self.scheduler.attach(conn, self)
            if self.recorder is not None:
                conn.on_chunk.append(self._record_chunk)
            self.link_open.set()
            if conn.endpoint.scheme in ("udpout", "tcp", "serial"):
                link.send_heartbeat()  # a listening vehicle must hear us first
            bootstrap = (asyncio.get_running_loop().create_task(self.scheduler.bootstrap(), name="bootstrap")
                         if self.scheduler.bootstraps else None)
            try:
                hb = await link.wait_for_vehicle(self.cfg.connect_timeout_s)
            finally:
                if bootstrap is not None:
                    bootstrap.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await bootstrap
            self._connected(hb)
            self.sequencer = AutopilotSequencer(self.cfg, link, self.supervisor, self._waits, self.vehicle_clock)
            # In lockstep on the vehicle's clock: a heartbeat at a wall-clock moment would draw the
            # mock's link-fault generator at a different place in each run.
            link.start_heartbeat(self.seq_clock)
            loop = asyncio.get_running_loop().create_task(self.scheduler.run(), name="control loop")
            error: DaemonError | CommandTimeout | None = None
            seq = watch = None
            try:
                seq = asyncio.get_running_loop().create_task(self._enter_offboard(), name="sequencing")
                watch = asyncio.get_running_loop().create_task(self._watch(), name="watch")
                pending: set[asyncio.Task[Any]] = {seq, watch, loop}
                while True:
                    done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
                    if loop in done:
                        raise loop.exception() or DaemonError(Stop(StopCause.LOOP_ENDED))
                    if seq in done and seq.exception() is not None:
                        watch.cancel()
                        raise seq.exception()  # type: ignore[misc]
                    if watch in done:
                        stop = watch.result()
                        break
                await _ended(seq)
                await self._finish(stop)
            except (DaemonError, CommandTimeout) as exc:
                error = exc
                self.event(f"error: {exc}")
                await _ended(seq)
                if self.phase in (Phase.FLYING, Phase.ARMING, Phase.PREROLL):
                    with contextlib.suppress(DaemonError, CommandTimeout):
                        await self._finish(error_stop(exc))
            finally:
                self.supervisor.finish()
                for task in (seq, watch):
                    if task is not None:
                        task.cancel()
                loop.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await loop
                await link.stop()
                self.diagnostics.note_clock(self.assembler)
                counters = link_counters(link, self.assembler)
                self.event("link counters: " + json.dumps(counters.counts(), sort_keys=True), "link")
            return self._result(counters, error)

    def _result(self, counters: LinkCounters, error: BaseException | None) -> DaemonResult:
        sup, a = self.supervisor, self.assembler
        # The law's stop (an error that came after it: its hand-over not confirmed), else the error's.
        stop = sup.stop
        if stop is None:
            assert error is not None, "a flight ends on a stop or an error"
            stop = error_stop(error)
        return DaemonResult(
            autopilot=sup.kind, stop=stop, handover=sup.handover, modes=sup.modes, events=sup.events.entries,
            offboard_start_s=sup.offboard_start_s, landed=a.landed, disarmed=not a.armed,
            loop=self.scheduler.summary(), record=sup.record, link_stats=counters, stopped_at_s=sup.stopped_at_s,
            phases=sup.phases, target_system=self.link.target_system, clock_jumps=self.diagnostics.clock_jumps,
            notices=self.diagnostics.notices,
            guid_options=self.sequencer.guid_options if self.sequencer is not None else None,
            motors_ready=sup.motors_ready)
