"""Tick schedulers: when the control loop ticks. One protocol, :class:`TickScheduler`, three ways:

* :class:`TelemetryScheduler` — wall clock, ``step_on_telemetry`` (the default on a real link): the law
  is stepped as soon as a *complete new sample* has arrived — an attitude and a position both newer than
  those of the previous step — right after the chunk that completed it is decoded (as PX4's modules run
  on their input's publication), so the telemetry→setpoint latency is the decode and the step. The timer
  is the **watchdog**: when no new sample came within :data:`WATCHDOG_PERIODS` periods of the previous
  setpoint, it steps on the state it has (predicted to the newest vehicle time) and sends on time; after
  a watchdog step the next is due one period later.
* :class:`TimerScheduler` — wall clock, a tick every 1/rate s of ``time.monotonic()``; with
  ``phase_lock`` (and telemetry at the loop rate) the ticks move to come just after the telemetry
  (:mod:`offboard.daemon.phase_lock`).
* :class:`LockstepScheduler` — the bundled mock in lockstep: the daemon grants simulated time. After
  each setpoint it sends SYSTEM_TIME(time_boot_ms = next tick); the mock runs up to there, emits the
  telemetry due, then its own SYSTEM_TIME as an end-of-frame marker, on which the daemon ticks (before
  the vehicle is known, :meth:`~LockstepScheduler.bootstrap` grants frame by frame until its HEARTBEAT).

A scheduler calls its :class:`TickCore` (the daemon) once per tick: ``step(t_s, trigger)`` ticks the
supervisor at vehicle time *t_s* and sends the setpoint, returning whether one was sent. It keeps the
loop's statistics (:class:`LoopStats`); the law is always stepped with the *vehicle's* timestamps, so a
replay of the recording is exact.
"""

from __future__ import annotations

import asyncio
import math
import statistics
import time
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from offboard.clock import WallClock
from offboard.daemon.outcome import LoopSummary
from offboard.daemon.phase_lock import PhaseLock
from offboard.daemon.state import StateAssembler
from offboard.mavlink.connection import MavConnection
from offboard.metrics import nearest_rank

#: Watchdog (``step_on_telemetry``): a telemetry step is followed by a timer step after this many periods.
WATCHDOG_PERIODS = 1.5

Trigger = Literal["telemetry", "timer"]
SampleKey = tuple[int, int, int]


def sample_key(vehicle: StateAssembler) -> SampleKey:
    """(reboots, attitude count, position count): which sample the vehicle's state is."""
    return vehicle.reboots, vehicle.attitude.count, vehicle.position.count


def _newer(key: SampleKey, used: SampleKey) -> bool:
    """A complete new sample: both the attitude and the position advanced (or the vehicle rebooted)."""
    return key[0] != used[0] or (key[1] > used[1] and key[2] > used[2])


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
    _credited: SampleKey = (0, 0, 0)  # the last sample whose latency was counted
    _last_tick_wall: float | None = None

    def tick(self, now_s: float, trigger: Trigger | None) -> None:
        """A tick started at wall time *now_s* (counted per trigger; None: lockstep, counted as a timer step)."""
        if self._last_tick_wall is not None:
            self.periods_s.append(now_s - self._last_tick_wall)
        self._last_tick_wall = now_s
        self.ticks += 1
        if trigger == "telemetry":
            self.telemetry_steps += 1
        else:
            self.timer_steps += 1

    def sent(self, now_s: float, rx_s: float, key: SampleKey) -> None:
        """A setpoint went out at *now_s* made from telemetry received at *rx_s* (sample *key*)."""
        self.latencies_s.append(now_s - rx_s)
        if _newer(key, self._credited):
            self.sample_latencies_s.append(now_s - rx_s)
            self._credited = key

    def summary(self, *, step_on_telemetry: bool = False, lock: PhaseLock | None = None) -> LoopSummary:
        pct = nearest_rank

        def ms(values: list[float], q: float) -> float | None:
            return (pct(values, q) or 0.0) * 1e3 if values else None

        mean_period = statistics.fmean(self.periods_s) if self.periods_s else None
        late = self.lateness_s
        return LoopSummary(
            ticks=self.ticks, loop_rate_hz=(1.0 / mean_period) if mean_period else None,
            jitter_ms=statistics.pstdev(self.periods_s) * 1e3 if len(self.periods_s) > 1 else None,
            latency_p50_ms=ms(self.latencies_s, 0.5), latency_p99_ms=ms(self.latencies_s, 0.99),
            sample_latency_p50_ms=ms(self.sample_latencies_s, 0.5),
            sample_latency_p99_ms=ms(self.sample_latencies_s, 0.99),
            telemetry_steps=self.telemetry_steps, timer_steps=self.timer_steps,
            lateness_p99_ms=ms(late, 0.99), lateness_max_ms=max(late) * 1e3 if late else None,
            late_setpoints=sum(x > self.period_s for x in late) if late else None,
            step_on_telemetry=step_on_telemetry,
            phase_locked=lock.locked_ticks / lock.ticks if lock is not None and lock.ticks else None,
            phase_shift_ms=lock.total_shift_s * 1e3 if lock is not None else None)


class TickCore(Protocol):
    """What a scheduler ticks (the daemon)."""

    @property
    def finished(self) -> bool:
        """The flight is done: the loop ends."""

    @property
    def vehicle_time_s(self) -> float:
        """The newest vehicle time (0 before any)."""

    def step(self, t_s: float, trigger: Trigger | None) -> bool:
        """Tick at vehicle time *t_s* and send the setpoint; whether one was sent (the stream is on)."""


class TickScheduler(Protocol):
    stats: LoopStats
    #: Lockstep: grant time before the vehicle is known (:meth:`bootstrap` runs until cancelled).
    bootstraps: bool

    def attach(self, conn: MavConnection, core: TickCore) -> None:
        """The link is open: hook into it."""

    def on_frame(self) -> None:
        """A lockstep marker (or telemetry sample) was folded into the vehicle's state."""

    async def bootstrap(self) -> None:
        """Before the vehicle is known (only if :attr:`bootstraps`)."""

    async def run(self) -> None:
        """Tick until the core is finished."""

    def summary(self) -> LoopSummary: ...


class _Scheduler:
    """What the schedulers share: the period, the vehicle's state, the statistics, the core."""

    bootstraps = False

    def __init__(self, period_s: float, vehicle: StateAssembler, stats: LoopStats) -> None:
        self.period_s = period_s
        self.vehicle = vehicle
        self.stats = stats
        self._conn: MavConnection | None = None
        self._core: TickCore | None = None

    def attach(self, conn: MavConnection, core: TickCore) -> None:
        self._conn = conn
        self._core = core

    @property
    def core(self) -> TickCore:
        assert self._core is not None, "attach() first"
        return self._core

    def on_frame(self) -> None:
        pass

    async def bootstrap(self) -> None:
        pass

    def summary(self) -> LoopSummary:
        return self.stats.summary()


class TelemetryScheduler(_Scheduler):
    """Step on each complete new sample, in the reader; this task is the watchdog (module docstring)."""

    def __init__(self, period_s: float, vehicle: StateAssembler, stats: LoopStats) -> None:
        super().__init__(period_s, vehicle, stats)
        self._running = False
        self._error: Exception | None = None
        self._deadline = 0.0  # time.monotonic() by which the next setpoint is due (the watchdog's)
        self._used: SampleKey = (0, 0, 0)  # the sample of the last step

    def attach(self, conn: MavConnection, core: TickCore) -> None:
        super().attach(conn, core)
        conn.on_chunk_done.append(self._on_chunk_done)

    def _on_chunk_done(self, chunk: Any) -> None:
        """Step now if the chunk just decoded completed a new sample. (In the reader: an error is handed
        to the loop task, which raises it as its own would be.)"""
        core = self._core
        if self._running and core is not None and not core.finished and _newer(sample_key(self.vehicle), self._used):
            try:
                self._step(core, "telemetry")
            except Exception as exc:
                self._running = False
                self._error = exc

    def _step(self, core: TickCore, trigger: Trigger) -> None:
        """One tick: the law, the setpoint, the next deadline."""
        self.stats.tick(time.monotonic(), trigger)
        self._used = sample_key(self.vehicle)
        sending = core.step(core.vehicle_time_s, trigger)
        sent = time.monotonic()
        if sending:
            self.stats.lateness_s.append(sent - self._deadline)
        self._deadline = sent + self.period_s * (WATCHDOG_PERIODS if trigger == "telemetry" else 1.0)

    async def run(self) -> None:
        core = self.core
        self.stats.period_s = self.period_s
        self._deadline = time.monotonic() + self.period_s
        self._running = True
        try:
            while not core.finished:
                if self._error is not None:
                    raise self._error
                delay = self._deadline - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)  # the deadline may have moved meanwhile: look again
                    continue
                self._step(core, "timer")
                await asyncio.sleep(0)
        finally:
            self._running = False

    def summary(self) -> LoopSummary:
        return self.stats.summary(step_on_telemetry=True)


class TimerScheduler(_Scheduler):
    """A tick every period of the wall clock, phase-locked to the telemetry with *phase_lock*."""

    def __init__(self, period_s: float, vehicle: StateAssembler, stats: LoopStats, phase_lock: bool) -> None:
        super().__init__(period_s, vehicle, stats)
        self.lock: PhaseLock | None = PhaseLock(period_s) if phase_lock else None

    async def run(self) -> None:
        core = self.core
        period = self.stats.period_s = self.period_s
        wall = WallClock()
        wall_next = time.monotonic()
        lock = self.lock
        while not core.finished:
            wall_next += period
            await wall.sleep_until(wall_next)
            t_s = core.vehicle_time_s
            now = time.monotonic()
            self.stats.tick(now, "timer")
            if core.step(t_s, "timer"):
                self.stats.lateness_s.append(time.monotonic() - wall_next)
            if lock is not None:
                att = self.vehicle.attitude
                wall_next += lock.correction(now, att.rx_time_s, att.count)
            await asyncio.sleep(0)

    def summary(self) -> LoopSummary:
        return self.stats.summary(lock=self.lock)


class LockstepScheduler(_Scheduler):
    """Grant simulated time tick by tick; tick on the vehicle's end-of-frame marker (module docstring)."""

    bootstraps = True

    def __init__(self, period_s: float, vehicle: StateAssembler, stats: LoopStats, wait_wall_s: float) -> None:
        super().__init__(period_s, vehicle, stats)
        self.wait_wall_s = wait_wall_s
        self._frame = asyncio.Event()

    def on_frame(self) -> None:
        self._frame.set()

    def grant(self, t_s: float) -> None:
        """Let the simulated vehicle run up to *t_s* (SYSTEM_TIME.time_boot_ms)."""
        conn = self._conn
        assert conn is not None, "attach() first"
        conn.send(conn.mav.system_time_encode(0, round(t_s * 1e3)))

    async def wait_frame(self, t_s: float, timeout_s: float) -> bool:
        """Until the vehicle's end-of-frame marker at *t_s*; False after *timeout_s* of wall time."""
        deadline = time.monotonic() + timeout_s
        while self.vehicle.marker_time_s + 1e-6 < t_s:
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

    async def bootstrap(self) -> None:
        """Before the vehicle is known: grant time frame by frame so it reaches its heartbeat."""
        t = self.period_s
        while True:
            self.grant(t)
            if await self.wait_frame(t, 0.2):
                t = (math.floor(self.vehicle.marker_time_s / self.period_s + 1e-9) + 1) * self.period_s

    async def run(self) -> None:
        core = self.core
        period = self.stats.period_s = self.period_s
        # Tick k is at k × period exactly (a running sum would drift by ~1 ns and put log times
        # behind the events written at them).
        k_next = math.floor(core.vehicle_time_s / period + 1e-9) + 1
        t_next = k_next * period
        self.grant(t_next)
        while not core.finished:
            if not await self.wait_frame(t_next, self.wait_wall_s):
                self.grant(t_next)  # lost, or the vehicle is gone: re-grant; safety sees the age
            self.stats.tick(time.monotonic(), None)
            core.step(t_next, None)
            k_next += 1
            t_next = k_next * period
            self.grant(t_next)
            await asyncio.sleep(0)


def make_scheduler(*, lockstep: bool, step_on_telemetry: bool, phase_lock: bool, period_s: float,
                   vehicle: StateAssembler, stats: LoopStats, lockstep_wait_wall_s: float) -> TickScheduler:
    """The scheduler of a daemon's settings: lockstep with the mock; else on telemetry, or on the timer."""
    if lockstep:
        return LockstepScheduler(period_s, vehicle, stats, lockstep_wait_wall_s)
    if step_on_telemetry:
        return TelemetryScheduler(period_s, vehicle, stats)
    return TimerScheduler(period_s, vehicle, stats, phase_lock)
