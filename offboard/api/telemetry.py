"""The vehicle's state as the API gives it: :class:`Telemetry` (NED/FRD, MAVSDK's frames and names) and the
feed behind ``vehicle.telemetry()``.

A :class:`Telemetry` is made from the daemon's own view of the vehicle (its
:class:`~offboard.daemon.state.StateAssembler`, the estimate the law flies on) each time a complete new
sample (attitude + position) has arrived: at the telemetry rate the daemon asked for (the loop rate once
the take-off has begun, the autopilot's default rates before).
"""

from __future__ import annotations

import asyncio
import collections
import math
from collections.abc import Callable
from dataclasses import dataclass

from offboard import frames
from offboard.control.types import Vec3
from offboard.daemon.outcome import Phase
from offboard.daemon.state import StateAssembler


@dataclass(frozen=True, slots=True)
class Telemetry:
    """One sample of the vehicle's estimated state.

    Frames: the autopilot's local NED frame (x north, y east, z down, from its local origin: PX4's
    LOCAL_POSITION_NED) and the FRD body (x forward, y right, z down); attitude as ZYX Euler angles of FRD
    in NED, so ``attitude_rad[2]`` is the heading from north, clockwise (MAVSDK's yaw)."""

    time_s: float  #: vehicle time of the sample (the older of its attitude and position), s
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    attitude_rad: Vec3  #: (roll, pitch, yaw), rad
    armed: bool
    mode: str  #: the autopilot's flight mode, as its HEARTBEAT says (PX4 ``OFFBOARD``, ArduPilot ``GUIDED`` …)
    landed: bool  #: EXTENDED_SYS_STATE says on the ground
    phase: Phase  #: the daemon's phase at the sample

    @property
    def yaw_deg(self) -> float:
        """Heading from north, clockwise, degrees in (−180, 180]."""
        return math.degrees(self.attitude_rad[2])

    @property
    def altitude_m(self) -> float:
        """Height above the local origin (−down), m."""
        return -self.position_ned_m[2]


def telemetry_of(vehicle: StateAssembler, phase: Phase) -> Telemetry | None:
    """The :class:`Telemetry` of the daemon's view *vehicle* (None before a complete estimate)."""
    st = vehicle.state()
    if st is None:
        return None
    return Telemetry(vehicle.state_time_s, frames.enu_to_ned(st.pos_enu_m), frames.enu_to_ned(st.vel_enu_m_s),
                     frames.euler_enu_flu_to_ned_frd(*st.euler_rad), vehicle.armed, vehicle.mode, vehicle.landed,
                     phase)


class Subscription:
    """One reader's queue: the newest *buffer* samples (older ones dropped and counted in :attr:`dropped`)."""

    def __init__(self, buffer: int) -> None:
        self._queue: collections.deque[Telemetry] = collections.deque(maxlen=buffer)
        self._waiter: asyncio.Future[None] | None = None
        self.closed = False
        self.dropped = 0

    def put(self, sample: Telemetry) -> None:
        if len(self._queue) == self._queue.maxlen:
            self.dropped += 1
        self._queue.append(sample)
        self._wake()

    def close(self) -> None:
        self.closed = True
        self._wake()

    def _wake(self) -> None:
        w, self._waiter = self._waiter, None
        if w is not None and not w.done():
            w.set_result(None)

    async def get(self) -> Telemetry | None:
        """The next sample; None once the feed is closed and this reader has taken every sample."""
        while not self._queue:
            if self.closed:
                return None
            self._waiter = asyncio.get_running_loop().create_future()
            await self._waiter
        return self._queue.popleft()


class TelemetryFeed:
    """Publishes each complete new sample of *vehicle* to every subscriber (bounded: a slow reader loses its
    oldest samples, never slows the daemon)."""

    def __init__(self, vehicle: StateAssembler, phase: Callable[[], Phase], buffer: int) -> None:
        self.vehicle = vehicle
        self._phase = phase
        self.buffer = buffer
        self.latest: Telemetry | None = None
        self._subs: set[Subscription] = set()
        self._t_s = -math.inf
        self.closed = False

    def on_message(self, _msg: object, _chunk: object) -> None:
        """A connection's message hook (after the daemon's own, so *vehicle* has folded the message in)."""
        t = self.vehicle.state_time_s
        if not t > self._t_s:
            return
        sample = telemetry_of(self.vehicle, self._phase())
        if sample is None:
            return
        self._t_s = t
        self.latest = sample
        for sub in self._subs:
            sub.put(sample)

    def subscribe(self) -> Subscription:
        sub = Subscription(self.buffer)
        if self.closed:
            sub.close()
        else:
            self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        self._subs.discard(sub)

    def close(self) -> None:
        """The flight is over: every reader ends once it has read what it has."""
        self.closed = True
        for sub in self._subs:
            sub.close()
        self._subs.clear()
