"""The flight supervisor: every decision of a flight, sans I/O.

It is fed the vehicle's state (a :class:`~offboard.daemon.state.StateAssembler`, itself fed the
vehicle's messages) and the times of the control ticks, and it answers the setpoint to stream
(:attr:`FlightSupervisor.setpoint`, :attr:`~FlightSupervisor.streaming`), the reason the law must stop
(:attr:`~FlightSupervisor.pending`) and, once told it stopped, what to ask the autopilot for
(:class:`HandoverPlan`). It never waits, sleeps, sends or reads a clock: the daemon
(:mod:`offboard.daemon.daemon`) does that around it, a tick scheduler (:mod:`offboard.daemon.schedulers`)
calls its tick, the autopilot sequencing (:mod:`offboard.daemon.sequencing`) runs the commands.

**A tick** (:meth:`FlightSupervisor.tick`, in the ``flying`` phase): a reboot of the vehicle, a disarm or a
mode change by someone else (external: the stream stops at once) or a request (a signal, the API's land /
hand-over) stops the law; otherwise the law steps: the state (:func:`~offboard.daemon.lawstep.law_inputs`)
must be fresh (``stale_after_s``) and inside the geofence; the current :class:`~offboard.daemon.legs.Leg`
gives the reference — when it is done and another is queued, the next one is asked within the same tick;
the :class:`~offboard.daemon.output.OutputStage` turns it into the setpoint (a ``ValueError``: the law
stops, the previous setpoint stays). After the last leg the flight ends (``mission complete``,
:attr:`AfterLastLeg.END_FLIGHT`) or holds the last leg's end at rest (:attr:`AfterLastLeg.HOLD`) until
legs are added or a stop is requested. In ``landing`` / ``handover`` the law goes on flying (holding the
legs' reference) until the autopilot confirms the new mode; its stops are not taken then.

**The motors first** (:mod:`offboard.daemon.spool`): on ArduPilot from the ground the law does not step
until the motors can fly (the sequencer's :class:`~offboard.daemon.spool.MotorPlan`); meanwhile the
spool setpoint is streamed (the state still must be fresh and inside the geofence). The tick that ends the
wait starts the output stage afresh in :meth:`~FlightSupervisor.begin_tick` (:attr:`~FlightSupervisor.law_reset`:
the recording's tick says ``reset``, where the replay resets too) and flies the first leg from there.

A stop is taken by the daemon (:meth:`FlightSupervisor.law_stopped`), whose hand-over outcome comes back
through :meth:`~FlightSupervisor.handed_over`. Listeners (:attr:`~FlightSupervisor.on_phase`,
``on_leg_end``, ``on_stop``) are called synchronously, within the tick or the call that caused them: an
async caller turns them into futures (the daemon's :meth:`~offboard.daemon.daemon.OffboardDaemon.wait_phase`).
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from enum import StrEnum

from offboard.control.types import Reference, VehicleState
from offboard.daemon.autopilot import MODES, AutopilotKind, ModeSet
from offboard.daemon.config import DaemonConfig
from offboard.daemon.lawstep import law_inputs
from offboard.daemon.legs import HoldLeg, Leg, TakeoffLeg
from offboard.daemon.outcome import FlightRecord, HandOver, Phase, Stop, StopCause, StopKind
from offboard.daemon.output import FlightSink, OutputStage, Setpoint
from offboard.daemon.setpoint import RateSetpoint
from offboard.daemon.spool import MotorPlan, MotorsReady, MotorWait
from offboard.daemon.state import StateAssembler


class AfterLastLeg(StrEnum):
    END_FLIGHT = "end flight"  #: the last leg done is ``mission complete``: land (or hand over)
    HOLD = "hold"  #: hold the last leg's end at rest until legs are added or a stop is requested


@dataclass(frozen=True, slots=True)
class HandoverPlan:
    """What to ask the autopilot for once the law stopped."""

    phase: Phase  #: LANDING or HANDOVER
    mode: str  #: asked first
    fallback: str | None  #: asked if *mode* is not confirmed (Land after Hold); None: none


class EventLog:
    """The flight's event log: (vehicle time, text), its times never going back (a reboot restarts the
    vehicle's clock; the log's does not), each also written to the sink (the recording)."""

    def __init__(self, now: Callable[[], float], sink: FlightSink | None = None) -> None:
        self.entries: list[tuple[float, str]] = []
        self._now = now
        self.sink = sink

    def add(self, text: str, kind: str = "daemon") -> float:
        """Log *text* now (the newest tick or telemetry time); returns the time it got."""
        return self.add_at(self._now(), text, kind)

    def add_at(self, t_s: float, text: str, kind: str = "daemon") -> float:
        t = max(t_s, self.entries[-1][0]) if self.entries else t_s
        self.entries.append((t, text))
        if self.sink is not None:
            self.sink.event(t, kind, text)
        return t


class FlightSupervisor:
    """See the module docstring. *legs* are flown in order (the daemon's: a take-off, then the mission).
    *spool_setpoint*: what to stream while the motors spool (None: the law never waits for them)."""

    def __init__(self, cfg: DaemonConfig, vehicle: StateAssembler, output: OutputStage, legs: Iterable[Leg] = (),
                 *, after_last_leg: AfterLastLeg = AfterLastLeg.END_FLIGHT, land_at_end: bool = True,
                 sink: FlightSink | None = None, spool_setpoint: RateSetpoint | None = None) -> None:
        self.cfg = cfg
        self.vehicle = vehicle
        self.output = output
        self.after_last_leg = after_last_leg
        #: ``mission complete`` lands (the autopilot's land mode); False: hands over like any stop.
        self.land_at_end = land_at_end
        self.sink = sink
        self.kind: AutopilotKind = "px4"
        self.mode_set: ModeSet = MODES["px4"]
        self.events = EventLog(lambda: self.now_s, sink)
        self.record = FlightRecord()
        self.phase = Phase.CONNECT
        self.phases: list[tuple[float, Phase]] = [(0.0, Phase.CONNECT)]
        #: Modes the vehicle reported, in order (each change once).
        self.modes: list[str] = []
        #: The setpoint to stream (None: nothing to send, e.g. an autopilot stage before offboard control).
        self.setpoint: Setpoint | None = output.idle
        self.streaming = True
        #: The newest reason the law must stop (set by a tick; the daemon takes it: :meth:`law_stopped`).
        self.pending: Stop | None = None
        #: A stop asked for from outside (a signal, the API): taken at the next flying tick.
        self.requested: Stop | None = None
        #: The stop taken, and when (its event's time).
        self.stop: Stop | None = None
        self.stopped_at_s: float | None = None
        #: Someone else took the vehicle (a disarm, a mode change): no hand-over, the stream stopped.
        self.external = False
        self.handover = HandOver()
        self.offboard_start_s: float | None = None
        self.spool_setpoint = spool_setpoint
        #: The sequencer's plan for the motors (set before :meth:`start_offboard`; None: nothing to wait for).
        self.motor_plan: MotorPlan | None = None
        #: The wait for the motors and how it ended (None: the law did not wait).
        self.motors_ready: MotorsReady | None = None
        #: The output stage started afresh at this tick (the motors became ready).
        self.law_reset = False
        self._motor_wait: MotorWait | None = None
        self._t_tick = -math.inf
        self._queue: collections.deque[Leg] = collections.deque(legs)
        self._leg: Leg | None = None
        self._logged = 0  # lines of the current leg's log already written as events
        self._legs_finished = False  # the last leg is done (and nothing was queued after it)
        self.on_phase: list[Callable[[Phase], None]] = []
        #: (leg, completed): a leg ended — completed, or abandoned (replaced, or the flight ended first).
        self.on_leg_end: list[Callable[[Leg, bool], None]] = []
        self.on_stop: list[Callable[[Stop], None]] = []

    # -- time and events ----------------------------------------------------------------------
    @property
    def now_s(self) -> float:
        """The newest tick or telemetry time (vehicle time), 0 before either."""
        t = max(self.vehicle.vehicle_time_s, self._t_tick)
        return t if math.isfinite(t) else 0.0

    @property
    def vehicle_time_s(self) -> float:
        t = self.vehicle.vehicle_time_s
        return t if math.isfinite(t) else 0.0

    def event(self, text: str, kind: str = "daemon") -> float:
        return self.events.add(text, kind)

    # -- the vehicle --------------------------------------------------------------------------
    def connected(self, kind: AutopilotKind) -> None:
        """The autopilot is known: its modes, and the output stage's configuration for it."""
        self.kind = kind
        self.mode_set = MODES[kind]
        self.vehicle.kind = kind
        self.output.configure(kind)

    def note_mode(self) -> None:
        """A HEARTBEAT was folded in: log a change of the vehicle's mode."""
        mode = self.vehicle.mode
        if not self.modes or self.modes[-1] != mode:
            self.modes.append(mode)
            if self.phase is not Phase.CONNECT:
                self.event(f"mode {mode}{' (armed)' if self.vehicle.armed else ''}")

    # -- phases -------------------------------------------------------------------------------
    def enter(self, phase: Phase) -> None:
        if phase is self.phase:
            return
        self.phase = phase
        self.phases.append((self.now_s, phase))
        for f in list(self.on_phase):
            f(phase)

    def start_offboard(self) -> None:
        """Armed in offboard: the output stage starts afresh, the legs are flown from the next tick — or, with
        a :attr:`motor_plan` and the vehicle on the ground, from the tick its motors can fly."""
        self.output.reset()
        self.offboard_start_s = self.vehicle_time_s
        self.enter(Phase.FLYING)
        self.event("offboard control started")
        plan = self.motor_plan
        if plan is None or self.spool_setpoint is None:
            return
        if not self.vehicle.landed:
            self.event("not waiting for the motors: the vehicle does not report being on the ground")
            return
        self._motor_wait = MotorWait(plan, self.spool_setpoint)
        read = "MOT_SPOOL_TIME" if plan.spool_time_read else "MOT_SPOOL_TIME unread, default"
        self.event(f"waiting for the motors: armed at {plan.armed_at_s:.3f} s, arming delay {plan.arming_delay_s:g} s"
                   f" + {read} {plan.spool_time_s:g} s: ready at {plan.expected_s:.3f} s, or once the vehicle "
                   "reports it left the ground")

    @property
    def waiting_for_motors(self) -> bool:
        """The law is not flying yet: the motors are spooling (:mod:`offboard.daemon.spool`)."""
        return self._motor_wait is not None

    # -- legs ---------------------------------------------------------------------------------
    @property
    def leg(self) -> Leg | None:
        """The leg being flown (None before the first flying tick)."""
        return self._leg

    @property
    def queued(self) -> list[Leg]:
        return list(self._queue)

    @property
    def legs_finished(self) -> bool:
        """The last leg is done and nothing is queued after it."""
        return self._legs_finished

    def add_leg(self, leg: Leg) -> None:
        """Fly *leg* after the queued ones (at once, within the next tick, if the last one is done)."""
        self._queue.append(leg)
        self._legs_finished = False

    def replace_legs(self, *legs: Leg) -> None:
        """Abandon the current leg and the queued ones; fly *legs* from the next tick (none: hold where
        the vehicle is then)."""
        old = [leg for leg in (self._leg, *self._queue) if leg is not None and not (leg is self._leg and leg.done)]
        self._leg = None
        self._queue = collections.deque(legs)
        self._legs_finished = False
        for leg in old:
            self._leg_ended(leg, completed=False)

    def _leg_ended(self, leg: Leg, completed: bool) -> None:
        for f in list(self.on_leg_end):
            f(leg, completed)

    def _start_leg(self) -> Leg:
        self._leg = leg = self._queue.popleft() if self._queue else HoldLeg()
        self._logged = 0
        return leg

    def _write_log(self, leg: Leg) -> None:
        """The leg's new log lines (segment started / reached / done …) as events at their own times."""
        log = leg.log
        for t, text in log[self._logged:]:
            self.events.add_at(t, text, leg.event_kind)
        self._logged = len(log)

    def _reference(self, t_s: float, st: VehicleState) -> tuple[Reference, Stop | None]:
        """The current leg's reference; a leg done hands over to the next queued one within the tick."""
        stop: Stop | None = None
        leg = self._leg if self._leg is not None else self._start_leg()
        while True:
            ref = leg.reference(t_s, st)
            self._write_log(leg)
            if leg.failure is not None:
                stop = leg.failure
            if not leg.done:
                return ref, stop
            if self._queue:
                self._leg_ended(leg, completed=True)
                leg = self._start_leg()
                continue
            if not self._legs_finished:
                self._legs_finished = True
                self._leg_ended(leg, completed=True)
            return ref, stop

    # -- requests -----------------------------------------------------------------------------
    def request(self, stop: Stop) -> None:
        """Stop the law from outside (a signal; the API's land or hand-over): taken at the next flying tick
        (the first request counts)."""
        if stop.kind is not StopKind.REQUESTED:
            raise ValueError(f"{stop.cause}: not a request (a stop of kind {stop.kind})")
        if self.requested is None:
            self.requested = stop

    # -- the tick -----------------------------------------------------------------------------
    def begin_tick(self, t_s: float) -> None:
        """A control tick at vehicle time *t_s* starts: events are stamped at it from now on, and the
        vehicle's view counts it (a candidate time base must last so many ticks)."""
        self._t_tick = t_s
        self.vehicle.tick()
        self.law_reset = False
        wait = self._motor_wait
        if wait is not None and self.phase is Phase.FLYING:
            cause = wait.ready(t_s, self.vehicle.landed_state)
            if cause is not None:
                self._motor_wait = None
                self.motors_ready = MotorsReady(wait.plan, t_s, cause, wait.setpoint.thrust_norm)
                self.output.reset()
                self.law_reset = True
                self.event(f"motors ready ({cause}) {t_s - wait.plan.armed_at_s:.3f} s after the arm: the law starts")

    def control(self, t_s: float, rx_now_s: float | None = None) -> None:
        """The tick's decisions (module docstring): updates :attr:`setpoint`, :attr:`pending`,
        :attr:`streaming`. *rx_now_s*: the receive clock's time now (telemetry ages are measured on it);
        None: by vehicle time (lockstep: the tick's time minus the state's)."""
        phase = self.phase
        if phase is Phase.FLYING:
            a = self.vehicle
            if a.reboots:
                self.pending = Stop(StopCause.REBOOTED)
            elif not a.armed:
                self._taken(Stop(StopCause.DISARMED))
            elif a.mode != self.mode_set.offboard:
                self._taken(Stop(StopCause.MODE_CHANGED, a.mode))
            elif self.requested is not None:
                self.pending = self.requested
            else:
                self.setpoint, stop = self._law_step(t_s, rx_now_s)
                if stop is not None:
                    self.pending = stop
        elif phase in (Phase.HANDOVER, Phase.LANDING) and self.streaming and self.offboard_start_s is not None:
            # Keep flying the law (holding the last reference) until the autopilot confirms the new
            # mode; a state it cannot use keeps the previous setpoint, and its stops are not taken.
            self.setpoint = self._law_step(t_s, rx_now_s)[0]
        elif phase in (Phase.PREROLL, Phase.ARMING, Phase.CONNECT, Phase.STARTING):
            self.setpoint = self.output.idle

    def tick(self, t_s: float, rx_now_s: float | None = None) -> None:
        """:meth:`begin_tick` and :meth:`control` (the daemon does its link diagnostics in between)."""
        self.begin_tick(t_s)
        self.control(t_s, rx_now_s)

    def _taken(self, stop: Stop) -> None:
        self.external = True
        self.pending = stop
        self.streaming = False

    def _law_step(self, t_s: float, rx_now_s: float | None) -> tuple[Setpoint | None, Stop | None]:
        """One step of the law: the setpoint (the previous one if there is none to send) and the reason
        the law must stop, if any (the last one found, as they are checked in order)."""
        a = self.vehicle
        wait = self._motor_wait
        if wait is not None:  # the motors cannot fly yet: nothing for the law to act on, nor to integrate
            return wait.setpoint, self._state_stop(t_s, rx_now_s, a.state())
        inputs = law_inputs(a, t_s, self.cfg.predict_latency, self.output.velocity_filter)
        stop = self._state_stop(t_s, rx_now_s, inputs.state if inputs is not None else None)
        if inputs is None or stop is not None:
            return self.setpoint, stop
        st = inputs.state
        ref, stop = self._reference(t_s, st)
        try:
            step = self.output.step(inputs, ref)
        except ValueError as exc:  # NonFiniteInputError, UnsafeSetpoint: nothing that may be sent
            return self.setpoint, Stop(StopCause.CONTROLLER, str(exc))
        if self.sink is not None:
            self.output.record(self.sink, inputs.t_law_s, st, ref, step)
        leg = self._leg
        self.record.add(**self.output.row(t_s, st, ref, step, flying=self.phase is Phase.FLYING,
                                          takeoff=isinstance(leg, TakeoffLeg) and not leg.done))
        if stop is None and self._legs_finished and self.after_last_leg is AfterLastLeg.END_FLIGHT:
            stop = Stop(StopCause.MISSION_COMPLETE)
        return step.setpoint, stop

    def _state_stop(self, t_s: float, rx_now_s: float | None, st: VehicleState | None) -> Stop | None:
        """Why the law cannot go on with *st*: none, stale, or outside the geofence (checked in that order)."""
        if st is None:
            return Stop(StopCause.NO_STATE)
        a = self.vehicle
        if rx_now_s is None:
            age = t_s - a.state_time_s
        else:
            ages = a.ages_s(rx_now_s)
            age = max(ages["attitude"], ages["position"])
        if age > self.cfg.stale_after_s:
            c = a.candidate
            note = (f"the vehicle's clock went back to {c.first_s:.3f} s (from {c.from_s:.3f} s): a reboot, "
                    "if it persists" if c is not None and c.behind else "")
            return Stop(StopCause.TELEMETRY_STALE, f"{age * 1e3:.0f} ms", note)
        if not self.cfg.geofence.contains(st.pos_enu_m):
            return Stop(StopCause.GEOFENCE, str(tuple(round(v, 2) for v in st.pos_enu_m)))
        return None

    # -- ending -------------------------------------------------------------------------------
    def law_stopped(self, stop: Stop) -> HandoverPlan | None:
        """The daemon took *stop*: log it, and say what to ask the autopilot for (None: nothing — someone
        else has the vehicle; the flight is done)."""
        self.stop = stop
        self.stopped_at_s = self.event(f"law stopped: {stop.text}")
        for f in list(self.on_stop):
            f(stop)
        for leg in (self._leg, *self._queue):
            if leg is not None and not leg.done:
                self._leg_ended(leg, completed=False)
        modes = self.mode_set
        if self.external:
            self.enter(Phase.DONE)
            return None
        if (stop.cause is StopCause.MISSION_COMPLETE and self.land_at_end) or stop.cause is StopCause.LAND_REQUESTED:
            self.enter(Phase.LANDING)
            return HandoverPlan(Phase.LANDING, modes.land, None)
        wanted = modes.land if self.cfg.handover == "land" else modes.hold
        self.enter(Phase.HANDOVER)
        return HandoverPlan(Phase.HANDOVER, wanted, modes.land if wanted != modes.land else None)

    def handed_over(self, outcome: HandOver) -> None:
        """The autopilot answered the plan (or did not): the stream stops."""
        self.streaming = False
        self.handover = outcome
        self.event(f"hand-over to {outcome.mode} {'confirmed' if outcome.confirmed else 'NOT confirmed'}")

    def landed(self, disarmed: bool) -> None:
        """After a confirmed land mode: the disarm was seen, or its wait timed out."""
        self.handover = replace(self.handover, disarmed=disarmed)
        self.event("landed and disarmed" if disarmed else "landing timed out")

    def finish(self) -> None:
        self.enter(Phase.DONE)
