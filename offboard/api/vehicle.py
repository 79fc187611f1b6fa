"""``Vehicle``: the object of ``async with offboard.connect(url) as vehicle`` (docs/api.md).

Underneath, the daemon (:class:`~offboard.daemon.daemon.OffboardDaemon`) flies as ``offboard run`` does —
its geofence, stale-telemetry and reboot checks, a pilot's mode change or disarm, signing, the MCAP
recording, the hand-over confirmed before the setpoint stream stops. The API gives it its legs: at
:meth:`Vehicle.takeoff` the daemon's own take-off, then one :class:`~offboard.api.commands.CommandSource`
whose commands (:meth:`~Vehicle.goto`, :meth:`~Vehicle.follow`, :meth:`~Vehicle.hold`) the coroutines
here start and await; :meth:`~Vehicle.land` and leaving the block are requests to the daemon's supervisor
(:class:`~offboard.daemon.outcome.StopCause` ``LAND_REQUESTED`` / ``HANDOVER_REQUESTED``), flown like any
stop and confirmed.

Every call runs on the caller's event loop and returns between control ticks; nothing here blocks. Vehicle
times (``LegResult``, ``Telemetry.time_s``) are the daemon's clock: the autopilot's, or the mock's
simulated one.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from collections.abc import AsyncIterator, Awaitable, Coroutine
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, TypeVar

from offboard.api.commands import Arrival, Command, CommandSource, LegResult
from offboard.api.config import ApiConfig
from offboard.api.errors import CommandInterrupted, ConnectionFailed, FlightEnded, NotArrived, PhaseError, Stage
from offboard.api.telemetry import Telemetry, TelemetryFeed
from offboard.conf import to_plain
from offboard.control.types import Reference, VehicleState
from offboard.daemon.config import DaemonSettings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.legs import SourceLeg, TakeoffLeg
from offboard.daemon.outcome import DaemonResult, Phase, Stop, StopCause
from offboard.daemon.supervisor import AfterLastLeg
from offboard.recording.writer import Recorder
from offboard.trajectory.limits import Limits
from offboard.trajectory.trajectory import Trajectory, YawMode

if TYPE_CHECKING:  # never at run time: a URL flight imports nothing of sitl_mock
    from offboard.api.mock import InProcessMock

T = TypeVar("T")


class Vehicle:
    """A vehicle reached through the daemon; made by :func:`offboard.connect` and used as an async context
    manager (entering connects; leaving lands nothing but hands the vehicle over and confirms it, unless the
    flight already ended)."""

    def __init__(self, url: str, daemon_url: str, settings: DaemonSettings, api: ApiConfig, *, lockstep: bool,
                 mock: InProcessMock | None = None, record: Path | None = None,
                 remotes: tuple[tuple[str, int], ...] = ()) -> None:
        self.url = url
        self.settings = settings
        #: What a trajectory may ask of this vehicle (``daemon.limits``, the geofence, the tilt limit).
        self.limits = Limits.from_settings(settings)
        self.api = api
        self._arrival = Arrival(api.acceptance_m, api.rest_speed_m_s, api.arrival_timeout_s)
        self._daemon_url = daemon_url
        self._lockstep = lockstep
        self._mock = mock
        self._record = record
        self._remotes = remotes
        self.daemon: OffboardDaemon | None = None
        #: The flight's outcome once the daemon finished (None before, or if it could not run).
        self.result: DaemonResult | None = None
        self._task: asyncio.Task[DaemonResult] | None = None
        self._gate = asyncio.Event()
        self._source: CommandSource | None = None
        self._takeoff: Command | None = None
        self._landing = False
        self._pending: set[asyncio.Future[LegResult]] = set()
        self._feed: TelemetryFeed | None = None
        self._files = contextlib.ExitStack()

    # -- what the outside sees ----------------------------------------------------------------
    @property
    def stage(self) -> Stage:
        task, d = self._task, self.daemon
        if task is None or d is None:
            return Stage.GROUND
        stop = d.supervisor.stop
        if task.done() or (stop is not None and stop.cause is not StopCause.LAND_REQUESTED):
            return Stage.ENDED
        if self._landing or stop is not None:
            return Stage.LANDING
        if not self._gate.is_set():
            return Stage.GROUND
        tk, src = self._takeoff, self._source
        if tk is None or src is None or not (tk.ended and src.started):
            return Stage.TAKING_OFF
        return Stage.AIRBORNE

    @property
    def phase(self) -> Phase:
        """The daemon's phase (``connect`` before the block is entered)."""
        return self.daemon.phase if self.daemon is not None else Phase.CONNECT

    @property
    def state(self) -> Telemetry | None:
        """The newest telemetry sample (None before the first complete estimate)."""
        return self._feed.latest if self._feed is not None else None

    @property
    def reference(self) -> Reference:
        """Where a command given now starts (ENU, at rest: the point held, or the reference flown this tick):
        the ``start`` to build a :class:`~offboard.trajectory.Trajectory` from (``Trajectory.waypoints(
        vehicle.reference, …)``). Only once airborne."""
        if self._source is None or not self._source.started:
            raise PhaseError("reference", self.stage, self.phase, "there is a reference once the take-off is over")
        return self._source.start_reference

    @property
    def mock(self) -> Any:
        """The in-process :class:`sitl_mock.vehicle.MockVehicle` of a ``mock:`` URL (None otherwise)."""
        return self._mock.vehicle if self._mock is not None else None

    # -- the block ----------------------------------------------------------------------------
    async def __aenter__(self) -> Vehicle:
        if self._task is not None:
            raise RuntimeError("a Vehicle is connected once (make another with offboard.connect)")
        recorder = None
        if self._record is not None:
            self._record.parent.mkdir(parents=True, exist_ok=True)
            meta = {"command": "offboard.connect", "url": self.url}
            if self._mock is not None:
                meta |= {"personality": self._mock.config.personality,
                         "mock_config": json.dumps(to_plain(self._mock.config), default=str)}
            recorder = self._files.enter_context(Recorder(self._record, config=to_plain(self.settings),
                                                          metadata=meta))
        d = self.daemon = OffboardDaemon(self.settings, None, self._daemon_url, lockstep=self._lockstep,
                                         remotes=self._remotes, recorder=recorder, legs=[],
                                         after_last_leg=AfterLastLeg.HOLD, start_gate=self._gate)
        d.supervisor.on_stop.append(self._law_stopped)
        self._feed = TelemetryFeed(d.assembler, lambda: d.phase, self.api.telemetry_buffer)
        self._task = task = asyncio.get_running_loop().create_task(d.run(), name="offboard daemon")
        task.add_done_callback(self._daemon_done)
        try:
            if not await self._until(d.link_open.wait()):
                raise self._connection_failed()
            d.link.conn.on_message.append(self._feed.on_message)  # after the daemon's own hook
            if self._mock is not None:
                await self._mock.start(controller_alive=lambda: not task.done())
            if not await self._until(d.wait_phase(Phase.STARTING)):
                raise self._connection_failed()
        except BaseException:
            await _uncancellable(self._shutdown("api: connecting failed"))
            raise
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        """Leaving the block: a flight still going is handed over (Hold, or Land if that is not confirmed)
        and confirmed, however the block was left — an exception, a cancellation (even a repeated one) or
        its end; a land asked for is flown to its end. Raises :class:`FlightEnded` if the block ended
        normally and that hand-over was not confirmed."""
        why = "the block ended" if exc_type is None else \
            "cancelled" if issubclass(exc_type, asyncio.CancelledError) else f"{exc_type.__name__} in the block"
        asked = await _uncancellable(self._shutdown(f"api: {why}"))
        res = self.result
        if exc_type is None and asked and res is not None and not res.ok:
            raise FlightEnded(res.stop, res)

    async def _shutdown(self, detail: str) -> bool:
        """End the flight (module docstring) and release everything; True if this asked for the hand-over."""
        asked = False
        task, d = self._task, self.daemon
        try:
            if task is not None and d is not None and not task.done():
                if not self._gate.is_set():  # nothing was asked of the vehicle: nothing to hand over
                    task.cancel()
                else:
                    # A request is taken at a flying tick: wait out the arming (the sequence may not be cut
                    # short between a mode change and an arm).
                    await self._until(d.wait_phase(Phase.FLYING))
                    sup = d.supervisor
                    if not task.done() and sup.stop is None and sup.requested is None:
                        sup.request(Stop(StopCause.HANDOVER_REQUESTED, detail))
                        asked = True
                await asyncio.wait({task})
        finally:
            try:
                if self._mock is not None:
                    await self._mock.stop()
            finally:
                self._files.close()
                if self._feed is not None:
                    self._feed.close()
        return asked

    # -- commands -----------------------------------------------------------------------------
    async def takeoff(self, altitude_m: float | None = None) -> LegResult:
        """Arm in offboard control and climb *altitude_m* (default ``daemon.takeoff_altitude_m``) straight
        up from where the vehicle is, holding its heading; returns once it is hovering there (within
        ``api.acceptance_m``, at rest). The daemon's sequence: streams, an estimate, the setpoint pre-roll,
        OFFBOARD / GUIDED, arming, the take-off leg (its timeout ``daemon.takeoff_timeout_s``)."""
        self._check("takeoff", Stage.GROUND, "a take-off starts the flight, once")
        d = self.daemon
        assert d is not None
        alt = d.cfg.takeoff_altitude_m if altitude_m is None else float(altitude_m)
        if not (math.isfinite(alt) and alt > 0.0):
            raise ValueError(f"takeoff: altitude_m must be finite and > 0, got {altitude_m!r}")
        fence_top = d.cfg.geofence.max_enu_m[2]
        here = self.state
        if here is not None and here.altitude_m + alt > fence_top:
            raise ValueError(f"takeoff: {alt:g} m up would leave the geofence (top {fence_top:g} m ENU)")
        leg = TakeoffLeg(alt, d.cfg.takeoff_timeout_s, then="")

        def start(st: VehicleState) -> Reference:
            return leg.target or Reference(pos_enu_m=st.pos_enu_m, yaw_rad=st.euler_rad[2])

        self._source = CommandSource(initial=start)
        d.supervisor.add_leg(leg)
        d.supervisor.add_leg(SourceLeg(self._source, name="api", event_kind="api"))
        self._takeoff = cmd = Command("takeoff", arrival=self._arrival)
        self._gate.set()
        return await self._fly(cmd)

    async def goto(self, north_m: float, east_m: float, down_m: float, *, speed_m_s: float,
                   yaw_deg: float | None = None, yaw: YawMode | None = None, acc_m_s2: float | None = None,
                   speed_up_m_s: float | None = None, speed_down_m_s: float | None = None) -> LegResult:
        """Fly straight to (*north_m*, *east_m*, *down_m*) in the local NED frame and stop there; returns once
        the vehicle is at rest within ``api.acceptance_m`` of it (:class:`NotArrived` after
        ``api.arrival_timeout_s``). The leg: :meth:`Trajectory.goto` from the point held — an S-curve at
        *speed_m_s* (horizontal; *acc_m_s2*, *speed_up_m_s*, *speed_down_m_s* default to the limits),
        checked against the vehicle's limits and geofence before anything flies (a
        :class:`~offboard.trajectory.TrajectoryError` otherwise). Heading: *yaw_deg* (from north,
        clockwise, turned to on the way), ``yaw="velocity"`` (face the direction of travel) or held."""
        src = await self._airborne("goto")
        traj = Trajectory.goto(src.start_reference, speed_m_s=speed_m_s, position_ned_m=(north_m, east_m, down_m),
                               acc_m_s2=acc_m_s2, speed_up_m_s=speed_up_m_s, speed_down_m_s=speed_down_m_s,
                               yaw=yaw, yaw_ned_rad=None if yaw_deg is None else math.radians(yaw_deg),
                               limits=self.limits)
        return await self._fly(Command("goto", traj, arrival=self._arrival))

    async def follow(self, trajectory: Trajectory, *, lead_in_speed_m_s: float | None = None) -> LegResult:
        """Fly *trajectory* (any :class:`~offboard.trajectory.Trajectory`: a CSV file, a circle, waypoints …)
        with its velocity and acceleration fed forward; returns at its end (the vehicle then holds its last
        point). Checked against the vehicle's limits first. One that does not start at the point held is
        entered with a lead-in (:meth:`Trajectory.with_lead_in`, at *lead_in_speed_m_s*, default its own peak
        horizontal speed, at least 0.5 m/s)."""
        src = await self._airborne("follow")
        traj = trajectory.within(self.limits)
        speed = lead_in_speed_m_s or max(traj.peaks.speed_xy_m_s, 0.5)
        return await self._fly(Command("follow", traj.with_lead_in(src.start_reference, speed)))

    async def hold(self, duration_s: float) -> LegResult:
        """Hold the point (at rest) for *duration_s* of vehicle time; a command flying is stopped where its
        reference is (the law brakes within its tilt limit)."""
        await self._airborne("hold")
        return await self._fly(Command("hold", hold_s=float(duration_s)))

    async def land(self) -> DaemonResult:
        """Land with the autopilot's land mode (PX4 MAV_CMD_NAV_LAND, ArduPilot LAND) and wait for the
        disarm; returns the flight's result. A command flying ends as :class:`CommandInterrupted`. Raises
        :class:`FlightEnded` if the flight ended otherwise (or the land was not confirmed). Cancelling the
        wait does not cancel the landing."""
        stage = self.stage
        if stage is Stage.GROUND:
            raise PhaseError("land", stage, self.phase, "take off first (nothing was asked of the vehicle)")
        if stage is Stage.ENDED:
            raise await self._ended()
        d, task = self.daemon, self._task
        assert d is not None and task is not None
        if not self._landing:
            self._landing = True
            if self._source is not None:
                self._source.interrupt("land")
            d.supervisor.request(Stop(StopCause.LAND_REQUESTED, "api"))
        await asyncio.wait({task})
        res = self.result
        if res is not None and res.stop.cause is StopCause.LAND_REQUESTED and res.ok:
            return res
        raise await self._ended()

    async def telemetry(self) -> AsyncIterator[Telemetry]:
        """Every new telemetry sample (:class:`Telemetry`, NED/FRD) from now until the flight is over; a reader
        that falls ``api.telemetry_buffer`` samples behind loses the oldest (the daemon never waits for it)."""
        if self._feed is None:
            raise PhaseError("telemetry", self.stage, self.phase, "connect first (async with offboard.connect(…))")
        sub = self._feed.subscribe()
        try:
            while (sample := await sub.get()) is not None:
                yield sample
        finally:
            self._feed.unsubscribe(sub)

    # -- plumbing -----------------------------------------------------------------------------
    def _check(self, command: str, stage: Stage, needs: str) -> None:
        if self._task is None:
            raise PhaseError(command, Stage.GROUND, Phase.CONNECT, "connect first (async with offboard.connect(…))")
        if self.stage is not stage:
            raise PhaseError(command, self.stage, self.phase, needs)

    async def _airborne(self, command: str) -> CommandSource:
        if self.stage is Stage.ENDED:
            raise await self._ended()
        self._check(command, Stage.AIRBORNE, "commands are flown once the take-off is over, until the land")
        assert self._source is not None
        return self._source

    async def _ended(self) -> FlightEnded:
        """The :class:`FlightEnded` of this flight, once the daemon has finished (its hand-over included)."""
        assert self._task is not None
        await asyncio.wait({self._task})
        return FlightEnded(self._stop(), self.result)

    def _stop(self) -> Stop:
        if self.result is not None:
            return self.result.stop
        sup = self.daemon.supervisor if self.daemon is not None else None
        if sup is not None and sup.stop is not None:
            return sup.stop
        return Stop(StopCause.OTHER, "the daemon ended without a stop (it could not connect, or was cancelled)")

    async def _fly(self, cmd: Command) -> LegResult:
        """Start *cmd* on the source and wait for its end (its result, :class:`NotArrived`,
        :class:`CommandInterrupted`, or :class:`FlightEnded` once the daemon finished). Cancelled, the
        command is stopped: the vehicle holds the reference of that moment."""
        src = self._source
        assert src is not None
        fut: asyncio.Future[LegResult] = asyncio.get_running_loop().create_future()

        def ended(c: Command) -> None:
            if fut.done():
                return
            if c.result is None:
                fut.set_exception(CommandInterrupted(c.kind, c.interrupted_by or "another command"))
            elif c.result.arrived is False:
                fut.set_exception(NotArrived(c.result))
            else:
                fut.set_result(c.result)

        cmd.on_end = ended
        self._pending.add(fut)
        src.start(cmd)
        try:
            return await fut
        except asyncio.CancelledError:
            if src.active is cmd:
                src.interrupt("a cancellation")
            raise
        finally:
            self._pending.discard(fut)

    def _law_stopped(self, stop: Stop) -> None:
        """The supervisor's stop (within a tick or the watch): nothing more is flown from the commands; the law
        holds the reference of that moment while the daemon hands over."""
        if self._source is not None:
            self._source.finish()

    def _daemon_done(self, task: asyncio.Task[DaemonResult]) -> None:
        if not task.cancelled() and task.exception() is None:
            self.result = task.result()
        if self._source is not None:
            self._source.finish()
        for fut in list(self._pending):
            if not fut.done():
                fut.set_exception(FlightEnded(self._stop(), self.result))
        if self._feed is not None:
            self._feed.close()

    def _connection_failed(self) -> ConnectionFailed:
        task = self._task
        assert task is not None and task.done()
        if task.cancelled():
            return ConnectionFailed(f"{self.url}: cancelled before the vehicle answered")
        exc = task.exception()
        if exc is not None:
            err = ConnectionFailed(f"{self.url}: {exc}")
            err.__cause__ = exc
            return err
        return ConnectionFailed(f"{self.url}: the flight ended before the vehicle answered: {task.result().reason}")

    async def _until(self, aw: Awaitable[Any]) -> bool:
        """Until *aw* is done or the daemon has ended, whichever first; whether *aw* was."""
        assert self._task is not None
        fut = asyncio.ensure_future(aw)
        try:
            await asyncio.wait({fut, self._task}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            if not fut.done():
                fut.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await fut
        return not fut.cancelled()


async def _uncancellable(coro: Coroutine[Any, Any, T]) -> T:
    """Run *coro* to its end even if the caller is cancelled meanwhile (again and again); the cancellation is
    raised once it is over. What the hand-over needs: it may not be cut short between the request and its
    confirmation (it is bounded by the daemon's own timeouts)."""
    task = asyncio.ensure_future(coro)
    cancelled = False
    while True:
        try:
            result = await asyncio.shield(task)
            break
        except asyncio.CancelledError:
            if task.done():
                raise
            cancelled = True
    if cancelled:
        raise asyncio.CancelledError
    return result
