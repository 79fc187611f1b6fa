"""The one protocol every reference the law flies comes through (a mission, a trajectory, the API, a
live stream): asked once per control tick, in vehicle time, with the state the law is stepped on.

Frames: the reference is ENU/FLU like everything inside the law (:mod:`offboard.control.types`);
conversions from NED (MAVLink, MAVSDK-style names) happen where a source is built, in
:mod:`offboard.frames`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

from offboard.control.types import Reference, VehicleState

if TYPE_CHECKING:
    from offboard.trajectory.trajectory import Trajectory


@runtime_checkable
class ReferenceSource(Protocol):
    """Where the reference comes from while the law flies.

    ``reference(t_s, state)`` is called once per tick with the tick's vehicle time (s, never going
    back) and the state the law is stepped on; it returns r, ṙ, r̈ and yaw (ENU). Once ``done`` is
    true the source has nothing more to fly and keeps returning its end point at rest (a trajectory
    must neither start over nor keep feeding its end velocity forward while a hand-over runs).
    ``log`` collects (vehicle time s, text) progress lines (segment started / reached / done), which
    the daemon writes as ``mission`` events.
    """

    log: list[tuple[float, str]]

    @property
    def done(self) -> bool: ...

    def reference(self, t_s: float, state: VehicleState) -> Reference: ...


class TrajectorySource:
    """Flies a :class:`~offboard.trajectory.trajectory.Trajectory` from its first tick: τ = t − t₀ with t₀
    the vehicle time of the first :meth:`reference` call. Done once τ ≥ the duration; from then on (and
    for ever after) the end point at rest. Logs ``"<name> started"`` and ``"<name> done"``."""

    def __init__(self, trajectory: Trajectory, name: str | None = None) -> None:
        self.trajectory = trajectory
        self.name = name or trajectory.kind
        self.log: list[tuple[float, str]] = []
        self._t0_s: float | None = None
        self._done = False

    @property
    def done(self) -> bool:
        return self._done

    @property
    def t0_s(self) -> float | None:
        """The vehicle time the trajectory started at (None before the first tick)."""
        return self._t0_s

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        if self._t0_s is None:
            self._t0_s = t_s
            self.log.append((t_s, f"{self.name} started ({self.trajectory.duration_s:.3f} s)"))
        if self._done:
            return self.trajectory.end
        tau = t_s - self._t0_s
        if tau >= self.trajectory.duration_s:
            self._done = True
            self.log.append((t_s, f"{self.name} done"))
            return self.trajectory.end
        return self.trajectory.sample(tau)
