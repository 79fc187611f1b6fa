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
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from offboard import frames
from offboard.conf import Layers, bounds, build, config_file, to_plain
from offboard.control.types import Reference, Vec3, wrap_pi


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


Segment = Hover | Figure8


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
    return build(Mission, layers.data, layers)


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
    """Steps through a mission in vehicle time; ``reference(t, pos)`` gives the current reference."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.index = 0
        self._seg_start_s: float | None = None
        self._arrived_s: float | None = None
        self.done = False
        self.log: list[tuple[float, str]] = []
        self._hold: Reference | None = None

    @property
    def segment(self) -> Segment:
        return self.mission.segments[min(self.index, len(self.mission.segments) - 1)]

    def _next(self, t_s: float) -> None:
        self.log.append((t_s, f"segment {self.index} done"))
        if self.index + 1 >= len(self.mission.segments):
            # The last segment is done: from now on hold its end point, at rest (a trajectory must
            # not start over, nor keep feeding its end velocity forward, while the hand-over runs).
            seg = self.segment
            end = seg.reference(seg.cycles * seg.period_s) if isinstance(seg, Figure8) else \
                Reference(pos_enu_m=seg.target_enu_m, yaw_rad=seg.yaw_rad)
            self._hold = Reference(pos_enu_m=end.pos_enu_m, yaw_rad=end.yaw_rad)
            self.done = True
            return
        self.index += 1
        self._seg_start_s = None
        self._arrived_s = None

    def reference(self, t_s: float, pos_enu_m: Vec3) -> Reference:
        """The reference at *t_s* (ENU/FLU); advances through the segments, logging each start,
        arrival and end; after the last one, its end point held at rest."""
        if self.done and self._hold is not None:
            return self._hold
        if self._seg_start_s is None:
            self._seg_start_s = t_s
            self.log.append((t_s, f"segment {self.index} ({self.segment.kind}) started"))
        seg = self.segment
        if isinstance(seg, Hover):
            target = seg.target_enu_m
            if not self.done:
                dist = math.dist(target, pos_enu_m)
                if self._arrived_s is None and (dist <= seg.acceptance_m or t_s - self._seg_start_s >= seg.timeout_s):
                    self._arrived_s = t_s
                    self.log.append((t_s, f"segment {self.index} reached ({dist:.3f} m)"))
                if self._arrived_s is not None and t_s - self._arrived_s >= seg.hold_s:
                    self._next(t_s)
            return Reference(pos_enu_m=target, yaw_rad=seg.yaw_rad)
        tau = t_s - self._seg_start_s
        if not self.done and tau >= seg.cycles * seg.period_s:
            self._next(t_s)
            if self.done and self._hold is not None:
                return self._hold
            return seg.reference(seg.cycles * seg.period_s)
        return seg.reference(min(tau, seg.cycles * seg.period_s))
