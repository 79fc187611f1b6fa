"""Missions: hover points and smooth trajectories, turned into references r, ṙ, r̈ for the law.

A mission file (``config/missions/*.yaml``) is a list of segments flown in order, then the
vehicle lands. Positions are given either in NED (``position_ned_m``, PX4's LOCAL_POSITION_NED
frame) or in ENU (``position_enu_m``, the paper's frame), and yaw as ``yaw_ned_rad`` (heading from
north, clockwise) or ``yaw_enu_rad`` (from east, counter-clockwise) — exactly one of each pair.

* ``hover``: go to the point and hold it for ``hold_s`` once within ``acceptance_m`` (or after
  ``timeout_s``, whichever first). The step is shaped by the controller's prefilter.
* ``figure8``: x = A sin(ω τ), y = (A/2) sin(2 ω τ) about a centre (ENU), altitude constant, for
  ``cycles`` periods, with analytic ṙ, r̈ fed forward; yaw held. Peak speed A ω √(1 + 1) ... see
  :func:`figure8_peak_speed_m_s`.
* ``goto``, ``circle``, ``waypoints``, ``trajectory`` (a CSV file, its path relative to the mission
  file): planned :class:`~offboard.trajectory.Trajectory` objects (docs/trajectories.md), each starting
  at rest from the previous segment's end reference (the first: where the vehicle is when the take-off
  is done) and planned within the daemon's limits (``daemon.limits``, the geofence, the tilt limit).
  :func:`check_mission` plans them all before anything flies; the runner plans each again from its
  actual start when it begins (cheap: the files are read once, when the runner is built).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from offboard import frames
from offboard.conf import ConfigError, Layers, bounds, build, config_file, to_plain
from offboard.control.types import Reference, Vec3, VehicleState, wrap_pi
from offboard.trajectory.csvfile import CsvPath, check_csv, read_csv
from offboard.trajectory.limits import Limits, sample_arrays
from offboard.trajectory.trajectory import Trajectory, yaw_choice


def _position(ned: Vec3 | None, enu: Vec3 | None, what: str) -> Vec3:
    if (ned is None) == (enu is None):
        raise ValueError(f"{what}: give exactly one of position_ned_m or position_enu_m")
    return enu if enu is not None else frames.ned_to_enu(ned)  # type: ignore[arg-type, return-value]


def _yaw(ned: float | None, enu: float | None, what: str) -> float:
    if (ned is None) == (enu is None):
        raise ValueError(f"{what}: give exactly one of yaw_ned_rad or yaw_enu_rad")
    return enu if enu is not None else wrap_pi(math.pi / 2 - ned)  # type: ignore[operator, return-value]


@dataclass(frozen=True)
class Hover:
    kind: Literal["hover"]
    hold_s: float = field(metadata=bounds(ge=0))
    position_ned_m: Vec3 | None = None
    position_enu_m: Vec3 | None = None
    yaw_ned_rad: float | None = None
    yaw_enu_rad: float | None = None
    acceptance_m: float = field(default=0.1, metadata=bounds(gt=0))
    timeout_s: float = field(default=60.0, metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        _position(self.position_ned_m, self.position_enu_m, "hover")
        _yaw(self.yaw_ned_rad, self.yaw_enu_rad, "hover")

    @property
    def target_enu_m(self) -> Vec3:
        return _position(self.position_ned_m, self.position_enu_m, "hover")

    @property
    def yaw_rad(self) -> float:
        return _yaw(self.yaw_ned_rad, self.yaw_enu_rad, "hover")


@dataclass(frozen=True)
class Figure8:
    kind: Literal["figure8"]
    amplitude_m: float = field(metadata=bounds(gt=0))
    period_s: float = field(metadata=bounds(gt=0))
    cycles: float = field(metadata=bounds(gt=0))
    center_ned_m: Vec3 | None = None
    center_enu_m: Vec3 | None = None
    yaw_ned_rad: float | None = None
    yaw_enu_rad: float | None = None

    def __post_init__(self) -> None:
        _position(self.center_ned_m, self.center_enu_m, "figure8")
        _yaw(self.yaw_ned_rad, self.yaw_enu_rad, "figure8")

    @property
    def center(self) -> Vec3:
        return _position(self.center_ned_m, self.center_enu_m, "figure8")

    def reference(self, tau_s: float) -> Reference:
        w = 2 * math.pi / self.period_s
        a = self.amplitude_m
        cx, cy, cz = self.center
        s1, c1, s2, c2 = math.sin(w * tau_s), math.cos(w * tau_s), math.sin(2 * w * tau_s), math.cos(2 * w * tau_s)
        return Reference(pos_enu_m=(cx + a * s1, cy + 0.5 * a * s2, cz),
                         vel_enu_m_s=(a * w * c1, a * w * c2, 0.0),
                         acc_enu_m_s2=(-a * w * w * s1, -2 * a * w * w * s2, 0.0),
                         yaw_rad=_yaw(self.yaw_ned_rad, self.yaw_enu_rad, "figure8"))


def figure8_peak_speed_m_s(seg: Figure8) -> float:
    """max |ṙ| = A ω max √(cos² ωτ + cos² 2ωτ) = A ω √2 (at τ = 0)."""
    return seg.amplitude_m * 2 * math.pi / seg.period_s * math.sqrt(2)


def _one_yaw(yaw: str | None, ned: float | None, enu: float | None, what: str,
             allowed: tuple[str, ...] = ("hold", "velocity")) -> None:
    try:
        yaw_choice(yaw, ned, enu, allowed)
    except ValueError as exc:
        raise ValueError(f"{what}: {exc}") from None


@dataclass(frozen=True)
class Goto:
    """A straight leg to the point, at rest at both ends (S-curve: cruises at ``speed_m_s``, horizontal)."""

    kind: Literal["goto"]
    speed_m_s: float = field(metadata=bounds(gt=0))
    position_ned_m: Vec3 | None = None
    position_enu_m: Vec3 | None = None
    acc_m_s2: float | None = field(default=None, metadata=bounds(gt=0))
    speed_up_m_s: float | None = field(default=None, metadata=bounds(gt=0))
    speed_down_m_s: float | None = field(default=None, metadata=bounds(gt=0))
    yaw: Literal["hold", "velocity"] | None = None
    yaw_ned_rad: float | None = None
    yaw_enu_rad: float | None = None

    def __post_init__(self) -> None:
        _position(self.position_ned_m, self.position_enu_m, "goto")
        _one_yaw(self.yaw, self.yaw_ned_rad, self.yaw_enu_rad, "goto")

    def plan(self, start: Reference, limits: Limits) -> Trajectory:
        return Trajectory.goto(start, speed_m_s=self.speed_m_s, position_ned_m=self.position_ned_m,
                               position_enu_m=self.position_enu_m, acc_m_s2=self.acc_m_s2,
                               speed_up_m_s=self.speed_up_m_s, speed_down_m_s=self.speed_down_m_s, yaw=self.yaw,
                               yaw_ned_rad=self.yaw_ned_rad, yaw_enu_rad=self.yaw_enu_rad, limits=limits)


@dataclass(frozen=True)
class Circle:
    """``turns`` of a circle (or ``duration_s``) about the centre, rest to rest; a helix with ``climb_rate_m_s``."""

    kind: Literal["circle"]
    radius_m: float = field(metadata=bounds(gt=0))
    speed_m_s: float = field(metadata=bounds(gt=0))
    direction: Literal["clockwise", "counter-clockwise"]
    center_ned_m: Vec3 | None = None
    center_enu_m: Vec3 | None = None
    turns: float | None = field(default=None, metadata=bounds(gt=0))
    duration_s: float | None = field(default=None, metadata=bounds(gt=0))
    #: m/s, up positive (a helix), reached at the cruise speed.
    climb_rate_m_s: float = 0.0
    acc_m_s2: float | None = field(default=None, metadata=bounds(gt=0))
    yaw: Literal["hold", "velocity"] | None = None
    yaw_ned_rad: float | None = None
    yaw_enu_rad: float | None = None

    def __post_init__(self) -> None:
        _position(self.center_ned_m, self.center_enu_m, "circle")
        if (self.turns is None) == (self.duration_s is None):
            raise ValueError("circle: give exactly one of turns or duration_s")
        _one_yaw(self.yaw, self.yaw_ned_rad, self.yaw_enu_rad, "circle")

    def plan(self, start: Reference, limits: Limits) -> Trajectory:
        return Trajectory.circle(radius_m=self.radius_m, speed_m_s=self.speed_m_s, center_ned_m=self.center_ned_m,
                                 center_enu_m=self.center_enu_m, direction=self.direction, turns=self.turns,
                                 duration_s=self.duration_s, climb_rate_m_s=self.climb_rate_m_s, start=start,
                                 yaw=self.yaw, yaw_ned_rad=self.yaw_ned_rad, yaw_enu_rad=self.yaw_enu_rad,
                                 acc_m_s2=self.acc_m_s2, limits=limits)


@dataclass(frozen=True)
class Waypoints:
    """The minimum-snap path through the points, rest to rest, times allocated within the limits."""

    kind: Literal["waypoints"]
    speed_m_s: float = field(metadata=bounds(gt=0))
    points_ned_m: list[Vec3] | None = None
    points_enu_m: list[Vec3] | None = None
    acc_m_s2: float | None = field(default=None, metadata=bounds(gt=0))
    speed_up_m_s: float | None = field(default=None, metadata=bounds(gt=0))
    speed_down_m_s: float | None = field(default=None, metadata=bounds(gt=0))
    yaw: Literal["hold", "velocity"] | None = None
    yaw_ned_rad: float | None = None
    yaw_enu_rad: float | None = None

    def __post_init__(self) -> None:
        if (self.points_ned_m is None) == (self.points_enu_m is None):
            raise ValueError("waypoints: give exactly one of points_ned_m or points_enu_m")
        if not (self.points_ned_m or self.points_enu_m):
            raise ValueError("waypoints: the list of points is empty")
        _one_yaw(self.yaw, self.yaw_ned_rad, self.yaw_enu_rad, "waypoints")

    def plan(self, start: Reference, limits: Limits) -> Trajectory:
        return Trajectory.waypoints(start, speed_m_s=self.speed_m_s, points_ned_m=self.points_ned_m,
                                    points_enu_m=self.points_enu_m, acc_m_s2=self.acc_m_s2,
                                    speed_up_m_s=self.speed_up_m_s, speed_down_m_s=self.speed_down_m_s,
                                    yaw=self.yaw, yaw_ned_rad=self.yaw_ned_rad, yaw_enu_rad=self.yaw_enu_rad,
                                    limits=limits)


@dataclass(frozen=True)
class TrajectoryFile:
    """A CSV trajectory (offboard/trajectory/csvfile.py), ``file`` relative to the mission file; entered with a
    goto lead-in when it starts elsewhere."""

    kind: Literal["trajectory"]
    file: str
    yaw: Literal["hold", "velocity", "file"] | None = None
    yaw_ned_rad: float | None = None
    yaw_enu_rad: float | None = None
    lead_in_speed_m_s: float | None = field(default=None, metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        _one_yaw(self.yaw, self.yaw_ned_rad, self.yaw_enu_rad, "trajectory", ("hold", "velocity", "file"))

    def read(self, limits: Limits) -> CsvPath:
        """The file read and checked against *limits* (:class:`~offboard.trajectory.TrajectoryError` naming the
        file, line and column)."""
        data = read_csv(self.file)
        check_csv(data, limits)
        return data

    def plan(self, start: Reference, limits: Limits, data: CsvPath | None = None) -> Trajectory:
        return Trajectory.from_csv_data(data if data is not None else self.read(limits), start=start, yaw=self.yaw,
                                        yaw_ned_rad=self.yaw_ned_rad, yaw_enu_rad=self.yaw_enu_rad,
                                        lead_in_speed_m_s=self.lead_in_speed_m_s, limits=limits)


#: The kinds planned as a :class:`~offboard.trajectory.Trajectory`.
Planned = Goto | Circle | Waypoints | TrajectoryFile
PLANNED = (Goto, Circle, Waypoints, TrajectoryFile)
Segment = Hover | Figure8 | Goto | Circle | Waypoints | TrajectoryFile


@dataclass(frozen=True)
class Mission:
    name: str
    segments: list[Segment]
    #: Land (autopilot's land mode) after the last segment; otherwise hand over to hold.
    land_at_end: bool = True

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("a mission needs at least one segment")


def mission_file(name_or_path: str) -> Path:
    return config_file("missions", name_or_path, "mission")


def load_mission(name_or_path: str, sets: list[str] | tuple[str, ...] = ()) -> Mission:
    path = mission_file(name_or_path)
    layers = Layers().add_file(path).add_sets(sets)
    return resolve_files(build(Mission, layers.data, layers), path.parent)


def resolve_files(mission: Mission, base: Path) -> Mission:
    """*mission* with every trajectory file's path made relative to *base* (the mission file's folder)."""
    segs = [dataclasses.replace(s, file=str(base / s.file)) if isinstance(s, TrajectoryFile)
            and not Path(s.file).is_absolute() else s for s in mission.segments]
    return dataclasses.replace(mission, segments=segs)


def _end_reference(seg: Hover | Figure8) -> Reference:
    """Where a hover or figure-eight segment ends, at rest."""
    end = seg.reference(seg.cycles * seg.period_s) if isinstance(seg, Figure8) else \
        Reference(pos_enu_m=seg.target_enu_m, yaw_rad=seg.yaw_rad)
    return Reference(pos_enu_m=end.pos_enu_m, yaw_rad=end.yaw_rad)


def check_mission(mission: Mission, settings: Any, source: str | None = None) -> list[Trajectory | None]:
    """Plan and check every segment of *mission* against the daemon *settings*' limits and geofence before
    anything flies: the planned trajectories (None for hover and figure-eight segments, whose points and
    figure are checked against the geofence and, the figure-eight, the speed and acceleration limits). The
    first segment is planned from the end of the take-off above the local origin (the real start is only
    known in flight). A :class:`~offboard.conf.ConfigError` names *source* (default: the mission's name),
    the segment and what is wrong."""
    limits = Limits.from_settings(settings)
    where = source or f"mission {mission.name!r}"
    start = Reference(pos_enu_m=(0.0, 0.0, settings.daemon.takeoff_altitude_m), yaw_rad=0.0)
    out: list[Trajectory | None] = []
    for i, seg in enumerate(mission.segments):
        try:
            if isinstance(seg, PLANNED):
                traj = plan_segment(seg, start, limits)
                out.append(traj)
                start = traj.end
                continue
            if isinstance(seg, Figure8):
                n = min(max(int(seg.cycles * seg.period_s / 0.01), 2), 100_000)
                taus = np.linspace(0.0, seg.cycles * seg.period_s, n)
                refs = [seg.reference(float(t)) for t in taus]
                zeros = np.zeros(len(taus))
                _, bad = sample_arrays(taus, np.array([r.pos_enu_m for r in refs]).T,
                                       np.array([r.vel_enu_m_s for r in refs]).T,
                                       np.array([r.acc_enu_m_s2 for r in refs]).T, zeros, zeros, limits)
                if bad is not None:
                    raise ValueError(bad.describe())
            elif not limits.inside(seg.target_enu_m):
                raise ValueError(f"the point {seg.target_enu_m} (ENU) is outside the geofence "
                                 f"{limits.geofence_min_enu_m} .. {limits.geofence_max_enu_m} (ENU)")
            out.append(None)
            start = _end_reference(seg)
        except (ValueError, ArithmeticError) as exc:
            raise ConfigError(f"{where}: segments[{i}] ({seg.kind}): {exc}") from None
    return out


def plan_segment(seg: Planned, start: Reference, limits: Limits, data: CsvPath | None = None) -> Trajectory:
    """The trajectory of *seg* from *start* (a reference at rest) within *limits*; *data*: its file, read."""
    if isinstance(seg, TrajectoryFile):
        return seg.plan(start, limits, data)
    return seg.plan(start, limits)


def mission_to_json(mission: Mission) -> str:
    """*mission* as JSON (a recording's ``mission_json`` metadata: it is judged by the mission it flew)."""
    return json.dumps(to_plain(mission), sort_keys=True)


def mission_from_json(text: str, source: str) -> Mission:
    """The mission of :func:`mission_to_json` (errors name *source*)."""
    data = json.loads(text)
    if isinstance(data, dict) and isinstance(data.get("segments"), list):
        # to_plain writes both spellings of each position / yaw (one of them None); the loader takes one.
        data["segments"] = [{k: v for k, v in seg.items() if v is not None} for seg in data["segments"]]
    return build(Mission, data, Layers().add(data, source))


class MissionRunner:
    """Steps through a mission in vehicle time; ``reference(t, state)`` gives the current reference (a
    :class:`~offboard.trajectory.source.ReferenceSource`).

    Planned segments (goto, circle, waypoints, trajectory files) are planned within *limits* (default: the
    daemon's defaults) when they begin, from the previous segment's end reference (the first segment: the
    state it begins in); their files are read and checked when the runner is built, so a bad file raises
    here, before the flight. A segment that cannot be planned from where it begins (a waypoints path from an
    unforeseen start may leave the geofence) is not flown: the runner logs why, keeps ``error``, holds the
    start at rest and is done."""

    def __init__(self, mission: Mission, limits: Limits | None = None) -> None:
        self.mission = mission
        self.index = 0
        self._seg_start_s: float | None = None
        self._arrived_s: float | None = None
        self.done = False
        self.log: list[tuple[float, str]] = []
        self._hold: Reference | None = None
        self._limits = limits
        #: Why a segment was not flown (None: every segment begun was flown).
        self.error: str | None = None
        self._traj: Trajectory | None = None
        self._prev_end: Reference | None = None
        self._files = {i: seg.read(self.limits) for i, seg in enumerate(mission.segments)
                       if isinstance(seg, TrajectoryFile)}

    @property
    def limits(self) -> Limits:
        if self._limits is None:
            self._limits = Limits.defaults()
        return self._limits

    @property
    def trajectory(self) -> Trajectory | None:
        """The trajectory of the current planned segment (None: a hover or figure-eight, or not begun)."""
        return self._traj

    @property
    def segment(self) -> Segment:
        return self.mission.segments[min(self.index, len(self.mission.segments) - 1)]

    def _next(self, t_s: float) -> None:
        self.log.append((t_s, f"segment {self.index} done"))
        seg = self.segment
        # Where this segment ends, at rest: the next one starts there.
        if isinstance(seg, PLANNED):
            assert self._traj is not None
            self._prev_end = self._traj.end
        else:
            self._prev_end = _end_reference(seg)
        if self.index + 1 >= len(self.mission.segments):
            # The last segment is done: from now on hold its end point, at rest (a trajectory must
            # not start over, nor keep feeding its end velocity forward, while the hand-over runs).
            self._hold = self._prev_end
            self.done = True
            return
        self.index += 1
        self._seg_start_s = None
        self._arrived_s = None
        self._traj = None

    def _plan(self, t_s: float, state: VehicleState) -> bool:
        """Plan the current (planned-kind) segment from its start; False (and done) if it cannot be flown."""
        seg = self.segment
        assert isinstance(seg, PLANNED)
        start = self._prev_end or Reference(pos_enu_m=state.pos_enu_m, yaw_rad=state.euler_rad[2])
        try:
            self._traj = plan_segment(seg, start, self.limits, self._files.get(self.index))
        except (ValueError, ArithmeticError) as exc:
            self.error = f"segment {self.index} ({seg.kind}): {exc}"
            self.log.append((t_s, f"segment {self.index} ({seg.kind}) cannot be flown from here: {exc}; holding"))
            self._hold = Reference(pos_enu_m=start.pos_enu_m, yaw_rad=start.yaw_rad)
            self.done = True
            return False
        p = self._traj.peaks
        self.log.append((t_s, f"segment {self.index} planned: {self._traj.duration_s:.3f} s, peak speed "
                              f"{p.speed_m_s:.3f} m/s, peak acceleration {p.acc_m_s2:.3f} m/s²"))
        return True

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        """The reference at *t_s* (ENU/FLU); advances through the segments, logging each start,
        arrival and end; after the last one, its end point held at rest."""
        if self.done and self._hold is not None:
            return self._hold
        if self._seg_start_s is None:
            self._seg_start_s = t_s
            self.log.append((t_s, f"segment {self.index} ({self.segment.kind}) started"))
            if isinstance(self.segment, PLANNED) and not self._plan(t_s, state):
                assert self._hold is not None
                return self._hold
        seg = self.segment
        if isinstance(seg, Hover):
            target = seg.target_enu_m
            if not self.done:
                dist = math.dist(target, state.pos_enu_m)
                if self._arrived_s is None and (dist <= seg.acceptance_m or t_s - self._seg_start_s >= seg.timeout_s):
                    self._arrived_s = t_s
                    self.log.append((t_s, f"segment {self.index} reached ({dist:.3f} m)"))
                if self._arrived_s is not None and t_s - self._arrived_s >= seg.hold_s:
                    self._next(t_s)
            return Reference(pos_enu_m=target, yaw_rad=seg.yaw_rad)
        tau = t_s - self._seg_start_s
        if isinstance(seg, PLANNED):
            traj = self._traj
            assert traj is not None
            if not self.done and tau >= traj.duration_s:
                self._next(t_s)
                if self.done and self._hold is not None:
                    return self._hold
                return traj.end
            return traj.sample(tau)
        if not self.done and tau >= seg.cycles * seg.period_s:
            self._next(t_s)
            if self.done and self._hold is not None:
                return self._hold
            return seg.reference(seg.cycles * seg.period_s)
        return seg.reference(min(tau, seg.cycles * seg.period_s))
