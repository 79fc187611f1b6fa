"""Legs: the pieces of a flight the supervisor flies in order (the take-off, a mission, the API's goto / follow).

A :class:`Leg` is a :class:`~offboard.trajectory.source.ReferenceSource` (asked once per tick in vehicle
time with the state the law is stepped on; ``done`` once it has nothing more to fly; ``log``: its
progress lines) with a name, the kind its log lines are recorded under, and a ``failure`` — a
:class:`~offboard.daemon.outcome.Stop` the leg itself calls for (the take-off that does not climb in time).
When a leg is done and another is queued, the next one is asked within the same tick
(:class:`offboard.daemon.supervisor.FlightSupervisor`).
"""

from __future__ import annotations

from typing import Protocol

from offboard.control.types import Reference, VehicleState
from offboard.daemon.outcome import Stop, StopCause
from offboard.trajectory.source import ReferenceSource


class Leg(ReferenceSource, Protocol):
    name: str
    #: The recording's event kind of its log lines ("mission" for a mission's segments).
    event_kind: str

    @property
    def failure(self) -> Stop | None: ...


class SourceLeg:
    """Any :class:`~offboard.trajectory.source.ReferenceSource` as a leg (a mission runner, a trajectory)."""

    def __init__(self, source: ReferenceSource, name: str = "mission", event_kind: str = "mission") -> None:
        self.source = source
        self.name = name
        self.event_kind = event_kind
        self.log = source.log  # the source's own list (it only appends)

    @property
    def done(self) -> bool:
        return self.source.done

    @property
    def failure(self) -> Stop | None:
        """A source that says it could not make its reference (``error``: a mission segment that cannot be
        planned from where it really starts) fails the leg: the flight is not "complete", it stops."""
        error = getattr(self.source, "error", None)
        return Stop(StopCause.REFERENCE_FAILED, str(error)) if error else None

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        return self.source.reference(t_s, state)


class TakeoffLeg:
    """Vertical take-off: hold the start position and heading (of the first tick's state) and climb
    *altitude_m*; done once 80 % of the climb is made.

    On the ground the airframe cannot tilt or turn, so chasing a far target's tilt and yaw from there
    only saturates the rate loop: the next leg starts once the climb is 80 % done. After *timeout_s*
    from its first tick without that, it fails (``take-off did not reach …``)."""

    name = "take-off"
    event_kind = "daemon"

    def __init__(self, altitude_m: float, timeout_s: float, then: str = "mission started") -> None:
        self.altitude_m = altitude_m
        self.timeout_s = timeout_s
        self._then = then
        self.log: list[tuple[float, str]] = []
        self.done = False
        self.failure: Stop | None = None
        self.target: Reference | None = None
        self._t0_s: float | None = None

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        alt = self.altitude_m
        if self.target is None:
            x, y, z = state.pos_enu_m
            self.target = Reference(pos_enu_m=(x, y, z + alt), yaw_rad=state.euler_rad[2])
            self.log.append((t_s, f"take-off to {alt:g} m above the start"))
        if self._t0_s is None:
            self._t0_s = t_s
        elif t_s - self._t0_s > self.timeout_s:
            self.failure = Stop(StopCause.TAKEOFF_TIMEOUT, f"{alt:g} m within {self.timeout_s:g} s")
        if not self.done and state.pos_enu_m[2] >= self.target.pos_enu_m[2] - 0.2 * alt:
            self.done = True
            self.log.append((t_s, f"take-off complete; {self._then}" if self._then else "take-off complete"))
        return self.target


class HoldLeg:
    """Hold where the vehicle is at its first tick (position and heading, at rest): what the supervisor
    flies when it has no leg (done at once: any leg queued replaces it)."""

    name = "hold"
    event_kind = "daemon"

    def __init__(self) -> None:
        self.log: list[tuple[float, str]] = []
        self.done = True
        self.failure: Stop | None = None
        self.target: Reference | None = None

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        if self.target is None:
            self.target = Reference(pos_enu_m=state.pos_enu_m, yaw_rad=state.euler_rad[2])
        return self.target
