"""The mock's side of the lockstep protocol (:mod:`sitl_mock.vehicle` states the protocol): grants in,
frames run, end-of-frame markers out, the stall watchdog — one object with an explicit state.

:class:`Lockstep` is told of grants by the links (:meth:`Lockstep.on_grant_ms`) and drives the
vehicle's simulation loop while engaged (:meth:`Lockstep.run_engaged`); it reaches the vehicle only
through :class:`LockstepVehicle` (advance up to a time, send the markers, yield to the event loop).

States (:class:`LockstepState`):

* ``FREE`` — not engaged: the vehicle free-runs at ``time.speedup`` (before the first grant, or
  after a stall: no grant for ``time.lockstep_timeout_wall_s``);
* ``HOLDING`` — ``time.hold_until_first_grant`` and no grant yet: the vehicle stays at t = 0;
* ``RUNNING`` — engaged: the loop runs frames towards the newest grant, in batches, yielding to
  the event loop between them;
* ``PARKED`` — engaged and at the newest grant with its marker sent: the loop waits for a newer one;
* ``DUE`` — parked, and a newer grant arrived in the chunk being handled: the frame runs from the
  reader as soon as that chunk is done (:meth:`Lockstep.run_due_frame`), one task wake-up earlier
  than the loop would run it — or, with more input already queued (which the loop would handle
  first) the loop is woken instead.

What the loop does first when it resumes from ``PARKED`` is :attr:`Lockstep.resume`: nothing, or a
yield (a frame run from the reader stopped short of its grant at the batch limit or a clock
sleeper: the loop yields, as after any batch, and carries on), or raising the error that frame
raised.
"""

from __future__ import annotations

import asyncio
import enum
import time
from collections.abc import Callable
from typing import Protocol

from sitl_mock.config import TimeConfig


class LockstepState(enum.Enum):
    FREE = "free"
    HOLDING = "holding"
    RUNNING = "running"
    PARKED = "parked"
    DUE = "due"


class Resume(enum.Enum):
    """What the loop does first when it wakes from ``PARKED``."""

    CONTINUE = "continue"
    YIELD = "yield"


class LockstepVehicle(Protocol):
    """What :class:`Lockstep` uses of the vehicle."""

    @property
    def t_us(self) -> int: ...

    def advance(self, limit_us: float, grant_us: int | None = None) -> None:
        """Up to a batch of steps, not past *limit_us*; the marker too if the batch reached *grant_us*."""

    def send_markers(self) -> None:
        """The end-of-frame marker at the current time on every link, now."""

    async def yield_to_loop(self) -> None:
        """Let the event loop run (once per datagram sent since the last yield)."""

    def forget_datagrams(self) -> None:
        """Drop the count of datagrams sent since the last yield (the controller serves the sockets)."""

    def reanchor(self) -> None:
        """Free-running from now on: simulated time follows wall time × speedup from here."""

    def on_stall(self) -> None:
        """Count and log a stall (no grant for the timeout)."""

    def record(self, kind: str, detail: str) -> None: ...


class Lockstep:
    """The lockstep state machine (module docstring). *controller_alive*: an in-process
    controller's liveness; while it answers True a missed timeout is a stalled process, never a
    reason to free-run (lockstep rule 6 in :mod:`sitl_mock.vehicle`)."""

    def __init__(self, cfg: TimeConfig, dt_us: int, vehicle: LockstepVehicle,
                 controller_alive: Callable[[], bool] | None = None) -> None:
        self.cfg = cfg
        self.dt_us = dt_us
        self.vehicle = vehicle
        self.controller_alive = controller_alive
        self.state = LockstepState.HOLDING if cfg.lockstep and cfg.hold_until_first_grant else LockstepState.FREE
        #: The newest grant, µs (None: none yet).
        self.grant_us: int | None = None
        #: time.monotonic() of the newest grant's arrival.
        self.grant_wall = 0.0
        #: The grant whose end-of-frame marker was sent last, µs.
        self.marker_for: int | None = None
        self.resume = Resume.CONTINUE
        #: The exception a frame run from the reader raised (the loop raises it).
        self.error: BaseException | None = None
        self._event: asyncio.Event | None = None
        self._watchdog: asyncio.TimerHandle | None = None

    @property
    def engaged(self) -> bool:
        return self.state in (LockstepState.RUNNING, LockstepState.PARKED, LockstepState.DUE)

    @property
    def parked(self) -> bool:
        return self.state in (LockstepState.PARKED, LockstepState.DUE)

    @property
    def frame_due(self) -> bool:
        """A grant arrived while parked: :meth:`run_due_frame` once the chunk that carried it is handled."""
        return self.state is LockstepState.DUE

    def start(self) -> None:
        """On the event loop, before the simulation loop runs."""
        self._event = asyncio.Event()

    def stop(self) -> None:
        if self._watchdog is not None:
            self._watchdog.cancel()
            self._watchdog = None

    # -------------------------------------------------------------- grants (from the links)
    def on_grant_ms(self, time_boot_ms: int) -> None:
        """A grant: SYSTEM_TIME.time_boot_ms from a controller."""
        t_us = time_boot_ms * 1000
        self.grant_wall = time.monotonic()
        if not self.engaged:
            self.state = LockstepState.RUNNING
            self.vehicle.record("lockstep", "engaged")
        if self.grant_us is None or t_us > self.grant_us:
            self.grant_us = t_us
        now_us = self.vehicle.t_us
        if t_us < now_us + self.dt_us:
            # Nothing to advance for this grant: answer at once with where we are. (An older grant
            # than the newest one still ahead does not count as that one's marker: the loop would
            # then run to it without yielding and never send it.)
            self.vehicle.send_markers()
            if self.grant_us < now_us + self.dt_us:
                self.marker_for = self.grant_us
        elif self.parked and self.grant_us == t_us:
            # The loop waits for exactly this: run the frame as soon as the chunk is dispatched
            # (run_due_frame), which saves waking the loop's task once per frame.
            self.state = LockstepState.DUE
            return
        assert self._event is not None
        self._event.set()

    def run_due_frame(self, pending_chunks: int) -> None:
        """Serve a grant that arrived while parked, from the reader, after the whole chunk that
        carried it was handled — what the loop would do next, one task wake-up earlier. With
        *pending_chunks* more input already queued (which the loop would handle before it ran), or
        a frame that does not end at the grant in one batch, the loop is woken instead."""
        ev = self._event
        assert ev is not None
        if self.state is not LockstepState.DUE:
            ev.set()
            return
        self.state = LockstepState.PARKED  # the loop's task still waits
        grant = self.grant_us
        if pending_chunks or grant is None:
            ev.set()
            return
        try:
            self.vehicle.advance(grant, grant)
        except BaseException as exc:  # end the loop with it, as if it had run the frame itself
            self.error = exc
            ev.set()
            return
        if self.marker_for != grant:
            # Batch limit (or a clock sleeper): the loop yields, as after any batch, and carries on.
            self.resume = Resume.YIELD
            ev.set()
        else:
            self.vehicle.forget_datagrams()

    # -------------------------------------------------------------- the loop's side
    async def wait(self, timeout_s: float | None = None) -> None:
        """Wait for a grant, at most *timeout_s*; any wake-up may be early: the caller re-checks."""
        ev = self._event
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
        if self._event is not None:
            self._event.set()

    async def run_engaged(self) -> bool:
        """One pass of the vehicle's loop while engaged (False, doing nothing, when not engaged):
        run towards the grant, or send its marker and park, or disengage after a stall."""
        if not self.engaged:
            return False
        veh, grant = self.vehicle, self.grant_us
        assert grant is not None
        if veh.t_us + self.dt_us <= grant:
            veh.advance(grant, grant)
            if self.marker_for != grant:
                await veh.yield_to_loop()
            else:
                # The marker is out and the loop now waits for the controller, which serves the
                # sockets as well as the yields would: skip them.
                veh.forget_datagrams()
            return True
        if self.marker_for != grant:
            veh.send_markers()
            self.marker_for = grant
        timeout = self.cfg.lockstep_timeout_wall_s
        remaining = timeout - (time.monotonic() - self.grant_wall)
        if remaining <= 0 and self.controller_alive is not None and self.controller_alive():
            remaining = timeout  # a stalled process, not a lost controller
        if remaining > 0:
            self._arm_watchdog(remaining)
            self.state = LockstepState.PARKED
            try:
                await self.wait()
            finally:
                if self.parked:
                    self.state = LockstepState.RUNNING
            if self.error is not None:
                raise self.error
            if self.resume is Resume.YIELD:
                self.resume = Resume.CONTINUE
                await veh.yield_to_loop()
            return True
        self.state = LockstepState.FREE
        veh.on_stall()
        veh.reanchor()
        return True

    @property
    def holding(self) -> bool:
        """Before the first grant with ``hold_until_first_grant``: stay at t = 0."""
        return self.state is LockstepState.HOLDING
