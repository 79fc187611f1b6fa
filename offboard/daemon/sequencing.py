"""Autopilot sequencing: streams, offboard mode, arming, the hand-over and its confirmation.

**Into offboard control** (:meth:`AutopilotSequencer.enter_offboard`, beside the control loop, which
streams idle setpoints all along): SET_MESSAGE_INTERVAL for ATTITUDE and LOCAL_POSITION_NED at the loop
rate and EXTENDED_SYS_STATE at 5 Hz; a complete estimate; ``stream_preroll_s`` of vehicle time; then
**PX4**: DO_SET_MODE OFFBOARD, arm; **ArduPilot**: GUID_OPTIONS bit 3 (thrust as thrust) set and read
back, GUIDED, arm — retried while it refuses, for ``arm_timeout_s``. Each mode change is confirmed in the
HEARTBEAT (the state assembler takes the change asked for from one HEARTBEAT). With
``takeoff_waits_for_motors`` on ArduPilot it also reads MOT_SPOOL_TIME and notes the arm's time: the
supervisor's :class:`~offboard.daemon.spool.MotorPlan`. An output stage that streams position targets
(the autopilot's own position control) needs no GUID_OPTIONS, and on ArduPilot it needs the autopilot's own
take-off (:meth:`AutopilotSequencer.autopilot_takeoff`: GUIDED does not leave the ground on position targets).

**The hand-over** (:meth:`AutopilotSequencer.hand_over`): the plan's mode (PX4's land by
MAV_CMD_NAV_LAND, every other by DO_SET_MODE, 3 tries), the fallback (Land) if it is not confirmed; after
a confirmed land mode, the disarm (:meth:`~AutopilotSequencer.await_disarm`).

Every timeout and pause counts on the clock given (the vehicle's in lockstep, so a flight repeats
exactly); a wall-clock guard still ends a wait whose simulated time stopped.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable
from typing import Any

from offboard.clock import Clock, ManualClock, WallClock
from offboard.daemon.autopilot import MODES, AutopilotKind, set_mode_params
from offboard.daemon.config import DaemonConfig
from offboard.daemon.link import CommandTimeout, VehicleLink
from offboard.daemon.outcome import HandOver, Phase, Stop, StopCause
from offboard.daemon.spool import MotorPlan
from offboard.daemon.state import StateAssembler
from offboard.daemon.supervisor import FlightSupervisor, HandoverPlan

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_LANDED_STATE_IN_AIR = 2
MAV_LANDED_STATE_TAKEOFF = 3
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_EXTENDED_SYS_STATE = 245
GUID_OPTIONS_THRUST = 8
MAV_PARAM_TYPE_INT32 = 6
ACCEPTED = 0


class DaemonError(RuntimeError):
    """The flight could not be done (its :attr:`stop` says why); the vehicle was made safe if possible."""

    def __init__(self, stop: Stop) -> None:
        super().__init__(stop.text)
        self.stop = stop


class HandoverNotConfirmed(DaemonError):
    """The law stopped for :attr:`stop` and the autopilot did not confirm the hand-over to :attr:`mode`."""

    def __init__(self, stop: Stop, mode: str) -> None:
        RuntimeError.__init__(self, f"{stop.text}; and the hand-over to {mode} was not confirmed")
        self.stop = stop
        self.mode = mode


class Changed:
    """What :meth:`Waits.until` waits on: woken by :meth:`set` (every message from the vehicle) or after its
    own timeout, whichever comes first — an ``asyncio.Event`` cleared before each wait plus an
    ``asyncio.timeout`` around it, in the same order of wake-ups (waiters woken in the order they
    began waiting, a timed-out one alone), without a timeout block per message."""

    __slots__ = ("_waiters", "count")

    def __init__(self) -> None:
        self._waiters: list[asyncio.Future[None]] = []
        #: How many times :meth:`set` was called (messages from the vehicle).
        self.count = 0

    def set(self) -> None:
        self.count += 1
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


class Waits:
    """Waiting on the vehicle: a predicate re-checked on every message, pauses — on *clock* (the vehicle's
    in lockstep, else the wall's), each bounded in wall time by ``wall_guard_s`` (× 10 for a predicate)."""

    def __init__(self, clock: Clock, changed: Changed, wall_guard_s: Callable[[], float], lockstep: bool) -> None:
        self.clock = clock
        self.changed = changed
        self._wall = WallClock()
        self._guard = wall_guard_s
        self._lockstep = lockstep

    async def pause(self, dt_s: float) -> None:
        """Sleep *dt_s* on :attr:`clock` (in lockstep at most ``wall_guard_s`` of wall time)."""
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(self._guard() if self._lockstep else None):
                await self.clock.sleep(dt_s)

    async def until(self, predicate: Callable[[], bool], timeout_s: float, wall: bool = False) -> bool:
        """Until *predicate* holds, re-checked on every message; False after *timeout_s* of :attr:`clock`
        (in lockstep also after ``wall_guard_s`` × 10 of wall time), or of the wall clock with *wall*."""
        clock = self._wall if wall else self.clock
        deadline = clock.now() + timeout_s
        wall_deadline = time.monotonic() + max(timeout_s, self._guard() * 10)
        while not predicate():
            remaining = deadline - clock.now()
            if remaining <= 0 or time.monotonic() > wall_deadline:
                return False
            await self.changed.wait(min(remaining, 0.1))
        return True


class AutopilotSequencer:
    """The commands that bring the vehicle into offboard control and hand it back (module docstring)."""

    def __init__(self, cfg: DaemonConfig, link: VehicleLink, supervisor: FlightSupervisor, waits: Waits,
                 vehicle_clock: ManualClock) -> None:
        self.cfg = cfg
        self.link = link
        self.sup = supervisor
        self.vehicle: StateAssembler = supervisor.vehicle
        self.waits = waits
        self.vehicle_clock = vehicle_clock
        #: ArduPilot: GUID_OPTIONS as read back once bit 3 was set.
        self.guid_options: int | None = None
        #: Vehicle time of the arm's first COMMAND_ACK ACCEPTED.
        self.armed_at_s: float | None = None

    @property
    def kind(self) -> AutopilotKind:
        return self.sup.kind

    def event(self, text: str) -> None:
        self.sup.event(text)

    # -- modes --------------------------------------------------------------------------------
    async def await_mode(self, name: str, armed: bool | None = None, timeout_s: float | None = None) -> bool:
        """Until the HEARTBEAT shows mode *name* (and the armed state, if given). The state assembler
        takes that change — with the armed state given, or else unchanged — from a single HEARTBEAT;
        any other from two in a row (offboard/daemon/state.py)."""
        a = self.vehicle
        a.expected = (name, a.armed if armed is None else armed)
        try:
            return await self.waits.until(lambda: a.mode == name and (armed is None or a.armed == armed),
                                          timeout_s or self.cfg.mode_confirm_timeout_s)
        finally:
            a.expected = None

    async def set_mode(self, name: str, retries: int = 5) -> bool:
        p1, p2, p3 = set_mode_params(self.kind, name)
        for _ in range(retries):
            if self.vehicle.armed:
                p1 = float(int(p1) | 128)
            try:
                result = await self.link.command(MAV_CMD_DO_SET_MODE, p1, p2, p3)
            except CommandTimeout as exc:
                self.event(str(exc))
                continue
            if result == ACCEPTED:
                return await self.await_mode(name)
            self.event(f"DO_SET_MODE {name}: result {result}")
            await self.waits.pause(0.2)
        return False

    # -- into offboard control ----------------------------------------------------------------
    async def request_streams(self) -> None:
        rate = self.cfg.telemetry_rate_hz or self.cfg.rate_hz
        for msg_id, hz in ((MSG_ATTITUDE, rate), (MSG_LOCAL_POSITION_NED, rate), (MSG_EXTENDED_SYS_STATE, 5.0)):
            with contextlib.suppress(CommandTimeout):
                result = await self.link.set_message_interval(msg_id, hz)
                if result != ACCEPTED:
                    self.event(f"SET_MESSAGE_INTERVAL {msg_id} @ {hz:g} Hz: result {result}")

    async def wait_estimate(self) -> None:
        if not await self.waits.until(lambda: self.vehicle.complete, self.cfg.estimate_timeout_s):
            raise DaemonError(Stop(StopCause.NO_ESTIMATE, f"{self.cfg.estimate_timeout_s:g} s"))

    def note_ack(self, msg: Any) -> None:
        """Every COMMAND_ACK of the target, as it is decoded: the arm's ACCEPTED one stamps
        :attr:`armed_at_s` with the vehicle time of the frame it came in — not the time the waiting task
        resumes, which depends on the event loop's scheduling (in lockstep the UDP and the in-memory links
        resume it a frame apart) and would move the motors' ready time with it."""
        if (self.armed_at_s is None and self.sup.phase is Phase.ARMING
                and int(msg.command) == MAV_CMD_COMPONENT_ARM_DISARM and int(msg.result) == ACCEPTED):
            self.armed_at_s = self.sup.vehicle_time_s

    async def arm(self) -> None:
        clock = self.waits.clock
        deadline = clock.now() + self.cfg.arm_timeout_s
        while True:
            try:
                result = await self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            except CommandTimeout as exc:  # a lossy link: keep trying until arm_timeout_s
                self.event(str(exc))
                result = -1
            if result == ACCEPTED and self.armed_at_s is None:  # an ACK note_ack was not shown (it stamps the frame)
                self.armed_at_s = self.sup.vehicle_time_s  # the ACK comes once the vehicle armed
            if result == ACCEPTED and await self.await_mode(self.vehicle.mode, armed=True):
                self.event("armed")
                return
            if clock.now() > deadline:
                last = self.link.statustext[-1][1] if self.link.statustext else "no reason given"
                raise DaemonError(Stop(StopCause.ARMING_REFUSED, f"{self.cfg.arm_timeout_s:g} s (last: {last})"))
            await self.waits.pause(0.5)

    async def set_guid_options(self) -> float:
        """Set GUID_OPTIONS bit 3 (thrust as thrust) and verify the read-back; retried on a lossy link."""
        clock = self.waits.clock
        deadline = clock.now() + self.cfg.arm_timeout_s
        while True:
            try:
                current = await self.link.param_get("GUID_OPTIONS")
                got = await self.link.param_set("GUID_OPTIONS", float(int(current) | GUID_OPTIONS_THRUST),
                                                MAV_PARAM_TYPE_INT32)
            except CommandTimeout as exc:
                if clock.now() > deadline:
                    raise DaemonError(Stop(StopCause.GUID_OPTIONS_UNSET, str(exc))) from None
                self.event(str(exc))
                continue
            if int(got) & GUID_OPTIONS_THRUST == 0:
                raise DaemonError(Stop(StopCause.GUID_OPTIONS_REJECTED, f"{got:g}"))
            return got

    async def spool_time(self) -> tuple[float, bool]:
        """ArduPilot's MOT_SPOOL_TIME, s, and whether it was read (else ``ardupilot_spool_time_s``)."""
        try:
            value = await self.link.param_get("MOT_SPOOL_TIME")
        except CommandTimeout as exc:
            self.event(f"{exc}: MOT_SPOOL_TIME taken as {self.cfg.ardupilot_spool_time_s:g} s")
            return self.cfg.ardupilot_spool_time_s, False
        if not math.isfinite(value) or value < 0:
            self.event(f"MOT_SPOOL_TIME read as {value}: taken as {self.cfg.ardupilot_spool_time_s:g} s")
            return self.cfg.ardupilot_spool_time_s, False
        return value, True

    async def autopilot_takeoff(self) -> None:
        """ArduPilot, the autopilot's own position control: MAV_CMD_NAV_TAKEOFF to ``takeoff_altitude_m`` (param7,
        m above home: ``GCS_MAVLink_Copter.cpp``, ``handle_MAV_CMD_NAV_TAKEOFF``), then wait — streaming
        nothing — until the vehicle reports itself off the ground (EXTENDED_SYS_STATE TAKEOFF or IN_AIR).
        ArduCopter's GUIDED flies position targets only once ``land_complete`` is clear
        (``ModeGuided::posvelaccel_control_run``: ``is_disarmed_or_landed`` holds the motors at ground idle), and
        a target sent before its spool-up ends cancels the take-off (``set_destination_posvelaccel`` leaves the
        TakeOff sub-mode) and leaves it on the ground."""
        alt = self.cfg.takeoff_altitude_m
        # param3 0 (horizontal navigation), param4-6 yaw / latitude / longitude unused by ArduCopter's take-off
        result = await self.link.command(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt)
        if result != ACCEPTED:
            raise DaemonError(Stop(StopCause.TAKEOFF_REFUSED, f"NAV_TAKEOFF to {alt:g} m: result {result}"))
        self.event(f"NAV_TAKEOFF to {alt:g} m accepted; waiting for the lift-off")
        a = self.vehicle
        airborne = (MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_IN_AIR)
        if not await self.waits.until(lambda: a.landed_state in airborne, self.cfg.takeoff_timeout_s):
            raise DaemonError(Stop(StopCause.TAKEOFF_TIMEOUT, f"the lift-off within {self.cfg.takeoff_timeout_s:g} s "
                                                              "of NAV_TAKEOFF"))
        self.event("off the ground (the autopilot's take-off)")

    async def enter_offboard(self) -> None:
        """Bring the vehicle into offboard control (runs beside the loop, which is streaming); the
        supervisor's phases follow (``preroll``, ``arming``, ``flying``)."""
        modes = MODES[self.kind]
        sup = self.sup
        await self.request_streams()
        await self.wait_estimate()
        sup.enter(Phase.PREROLL)
        # The vehicle's clock (offboard.clock.ManualClock, advanced by its timestamps): the pre-roll
        # counts vehicle time, in lockstep as on a real link.
        await self.vehicle_clock.sleep_until(sup.vehicle_time_s + self.cfg.stream_preroll_s)
        sup.enter(Phase.ARMING)
        if self.kind == "ardupilot" and sup.output.needs_guid_thrust:
            got = await self.set_guid_options()
            self.guid_options = int(got)
            self.event(f"GUID_OPTIONS = {int(got)}")
        spool: tuple[float, bool] | None = None
        if self.kind == "ardupilot" and sup.spool_setpoint is not None:  # the law waits for the motors
            spool = await self.spool_time()
        if not await self.set_mode(modes.offboard):
            raise DaemonError(Stop(StopCause.MODE_REFUSED, modes.offboard))
        await self.arm()
        if spool is not None and self.armed_at_s is not None:
            sup.motor_plan = MotorPlan(self.armed_at_s, self.cfg.ardupilot_arming_delay_s, *spool)
        if not await self.await_mode(modes.offboard, armed=True):
            raise DaemonError(Stop(StopCause.NOT_ARMED, modes.offboard))
        if sup.output.needs_autopilot_takeoff and sup.phase is Phase.ARMING:
            await self.autopilot_takeoff()
        if sup.phase is Phase.ARMING:  # not if the law was stopped meanwhile (a signal while arming)
            sup.start_offboard()

    # -- the hand-over ------------------------------------------------------------------------
    async def hand_over(self, plan: HandoverPlan) -> HandOver:
        """Ask for the plan's mode (then its fallback) and confirm it in the HEARTBEAT; the stream goes on
        meanwhile (the caller stops it once this returns)."""
        land = MODES[self.kind].land
        wanted, ok, fell_back = plan.mode, False, False
        try:
            if wanted == land and self.kind == "px4":
                result = await self.link.command(MAV_CMD_NAV_LAND, math.nan, math.nan, math.nan, math.nan,
                                                 math.nan, math.nan, math.nan)
                ok = result == ACCEPTED and await self.await_mode(wanted)
            else:
                ok = await self.set_mode(wanted, retries=3)
            if not ok and plan.fallback is not None:
                self.event(f"{wanted} not confirmed; asking for {plan.fallback}")
                wanted, fell_back = plan.fallback, True
                ok = await self.set_mode(wanted, retries=3)
        except CommandTimeout as exc:
            self.event(f"hand-over command unanswered: {exc}")
        return HandOver(mode=wanted, confirmed=ok, fell_back=fell_back)

    async def await_disarm(self) -> bool:
        """After a confirmed land mode: until the vehicle disarms (``landing_timeout_s``); True if it did.
        One HEARTBEAT shows it (PX4 also returns to the mode chosen last)."""
        a = self.vehicle
        a.expected = (None, False)
        try:
            await self.waits.until(lambda: not a.armed, self.cfg.landing_timeout_s)
        finally:
            a.expected = None
        return not a.armed


def error_stop(exc: BaseException) -> Stop:
    """The stop of an error that ended a flight (a :class:`DaemonError`'s own; an unanswered command)."""
    if isinstance(exc, DaemonError):
        return exc.stop
    return Stop(StopCause.COMMAND_UNANSWERED, str(exc))


__all__ = ["AutopilotSequencer", "Changed", "DaemonError", "HandoverNotConfirmed", "Waits", "error_stop"]
