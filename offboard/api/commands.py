"""The API's commands as a reference source: what the daemon's law flies between ``takeoff`` and ``land``.

:class:`CommandSource` is one :class:`~offboard.trajectory.source.ReferenceSource` (the protocol every
reference reaches the law through, flown as the daemon's leg after its take-off). Sans-IO like the
supervisor: asked once per control tick, in vehicle time, with the state the law is stepped on; it
never waits, sends or reads a clock. Its current :class:`Command` is one of

* a **trajectory** (``goto``, ``follow``: an :class:`~offboard.trajectory.Trajectory` planned from the
  point held, flown from the command's first tick to its end), then optionally an **arrival**: held at the
  end until the vehicle is within ``acceptance_m`` of it and slower than ``rest_speed_m_s`` (at most
  ``timeout_s`` of vehicle time);
* a **hold** of the point for ``hold_s`` (or just the arrival at it: the take-off's).

Between commands the source **holds the last point** at rest (after the take-off, the take-off's
target). A command given while another flies supersedes it from the next tick: the old one ends as
interrupted, and the point held becomes the reference of that moment at rest — the law brakes within
its tilt limit, and the new command is planned from there.

Frames: ENU/FLU inside, as the law (:mod:`offboard.control.types`); the API converts its NED arguments.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from offboard.control.types import Reference, VehicleState
from offboard.trajectory.trajectory import Trajectory


@dataclass(frozen=True, slots=True)
class Arrival:
    """When a command has arrived at its target: within *acceptance_m* of it, slower than *rest_speed_m_s*;
    not by *timeout_s* (vehicle time) after the reference got there: it ends as not arrived."""

    acceptance_m: float
    rest_speed_m_s: float
    timeout_s: float


@dataclass(frozen=True, slots=True)
class LegResult:
    """What a finished command did (vehicle times, s: the daemon's clock, the one its recording keeps)."""

    kind: str  #: takeoff, goto, follow or hold
    t_start_s: float  #: its first tick
    t_done_s: float  #: the tick its reference reached its end (a trajectory's end; a hold's start)
    t_end_s: float  #: the tick it ended (arrived, held long enough, or at t_done_s)
    #: With an arrival check: whether it arrived (False: it timed out); None without one.
    arrived: bool | None
    error_m: float  #: distance from the vehicle to the target at t_end_s, m
    target: Reference  #: where it ended (ENU, at rest)
    trajectory: Trajectory | None = None  #: what was flown (its lead-in included), if a trajectory


class Command:
    """One command for :class:`CommandSource`; *on_end* is called once, from the tick it ends in (see
    :attr:`result`, :attr:`interrupted_by`)."""

    def __init__(self, kind: str, trajectory: Trajectory | None = None, *, arrival: Arrival | None = None,
                 hold_s: float = 0.0, on_end: Callable[[Command], None] | None = None) -> None:
        if not (math.isfinite(hold_s) and hold_s >= 0.0):
            raise ValueError(f"{kind}: hold_s must be finite and >= 0, got {hold_s!r}")
        self.kind = kind
        self.trajectory = trajectory
        self.arrival = arrival
        self.hold_s = hold_s
        self.on_end = on_end
        #: Set once it finished (arrived or not, held, flown).
        self.result: LegResult | None = None
        #: The newer command that superseded it (its kind), if one did.
        self.interrupted_by: str | None = None
        self.t_start_s: float | None = None
        self.t_done_s: float | None = None
        self.target: Reference | None = None

    @property
    def ended(self) -> bool:
        return self.result is not None or self.interrupted_by is not None

    def _end(self) -> None:
        if self.on_end is not None:
            self.on_end(self)

    def interrupt(self, by: str) -> None:
        if not self.ended:
            self.interrupted_by = by
            self._end()

    def begin(self, t_s: float, hold: Reference) -> None:
        """Its first tick, at *t_s*, from the point *hold* (at rest)."""
        self.t_start_s = t_s
        traj = self.trajectory
        self.target = traj.end if traj is not None else hold

    def step(self, t_s: float, state: VehicleState) -> Reference:
        """The reference at *t_s*; ends the command (and calls *on_end*) at the tick it is over."""
        assert self.t_start_s is not None and self.target is not None, "begin() first"
        traj = self.trajectory
        if self.t_done_s is None:
            tau = t_s - self.t_start_s
            if traj is not None and tau < traj.duration_s:
                return traj.sample(tau)
            self.t_done_s = t_s
        target = self.target
        error_m = math.dist(state.pos_enu_m, target.pos_enu_m)
        arrived: bool | None = None
        arr = self.arrival
        if arr is not None:
            if error_m <= arr.acceptance_m and math.hypot(*state.vel_enu_m_s) <= arr.rest_speed_m_s:
                arrived = True
            elif t_s - self.t_done_s >= arr.timeout_s:
                arrived = False
            else:
                return target
        if t_s - self.t_done_s < self.hold_s:
            return target
        self.result = LegResult(self.kind, self.t_start_s, self.t_done_s, t_s, arrived, error_m, target, traj)
        self._end()
        return target


class CommandSource:
    """The commandable reference source (module docstring). *initial*: the point held before the first
    command, from the state of the first tick (default: where the vehicle is then, at its heading)."""

    name = "api"

    def __init__(self, initial: Callable[[VehicleState], Reference] | None = None) -> None:
        self.log: list[tuple[float, str]] = []
        self._initial = initial
        self._hold: Reference | None = None
        self._active: Command | None = None
        self._next: Command | None = None
        #: The reference returned at the newest tick (None before the first).
        self.current: Reference | None = None
        self._t_s = 0.0  # the newest tick's time (log lines written between ticks get it)
        self._done = False

    @property
    def done(self) -> bool:
        """Never by itself: the API's flight ends by a land or a hand-over, not by its reference."""
        return self._done

    @property
    def started(self) -> bool:
        """The first tick came (the take-off before it is over)."""
        return self.current is not None

    @property
    def active(self) -> Command | None:
        """The command flown, or about to be from the next tick."""
        return self._next or self._active

    @property
    def start_reference(self) -> Reference:
        """Where a command given now starts, at rest: the point held, or (while a command flies) the reference
        of the newest tick."""
        ref = self.current if self._active is not None else self._hold
        if ref is None:
            raise RuntimeError("the command source has not been flown yet (the take-off is not over)")
        return Reference(pos_enu_m=ref.pos_enu_m, yaw_rad=ref.yaw_rad)

    def start(self, cmd: Command) -> None:
        """Fly *cmd* from the next tick; the command flying (or waiting) ends as interrupted by it."""
        self.interrupt(cmd.kind)
        self._next = cmd

    def interrupt(self, by: str) -> None:
        """End the command flying (and any waiting) as interrupted by *by*; hold the reference of the newest
        tick at rest."""
        for cmd in (self._next, self._active):
            if cmd is not None and not cmd.ended:
                self.log.append((self._t_s, f"api: {cmd.kind} interrupted by {by}"))
                cmd.interrupt(by)
        if self._active is not None and self.current is not None:
            self._hold = Reference(pos_enu_m=self.current.pos_enu_m, yaw_rad=self.current.yaw_rad)
        self._active = self._next = None

    def finish(self) -> None:
        """Nothing more is flown from the API (the law stopped): from the next tick on, the reference of the
        newest one is held at rest; the command flying stays unfinished (the flight's end settles it)."""
        if not self._done and self.current is not None:
            self._hold = Reference(pos_enu_m=self.current.pos_enu_m, yaw_rad=self.current.yaw_rad)
        self._done = True

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        self._t_s = t_s
        if self._hold is None:
            self._hold = self._initial(state) if self._initial is not None else \
                Reference(pos_enu_m=state.pos_enu_m, yaw_rad=state.euler_rad[2])
            self.log.append((t_s, "api: holding the start point"))
        if self._done:
            self.current = self._hold
            return self._hold
        if self._next is not None:
            new, self._next = self._next, None
            new.begin(t_s, self._hold)
            self._active = new
            dur = f" ({new.trajectory.duration_s:.3f} s)" if new.trajectory is not None else ""
            self.log.append((t_s, f"api: {new.kind} started{dur}"))
        cmd = self._active
        if cmd is None:
            ref = self._hold
        else:
            ref = cmd.step(t_s, state)
            if cmd.result is not None:
                r = cmd.result
                how = "" if r.arrived is None else " (arrived)" if r.arrived else " (NOT arrived)"
                self.log.append((t_s, f"api: {cmd.kind} done{how}, {r.error_m:.3f} m from its target"))
                self._hold = r.target
                self._active = None
        self.current = ref
        return ref
