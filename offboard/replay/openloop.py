"""Run the law open-loop on a sequence of states from a log: what it *would have* commanded.

The vehicle in the log flew under its own controller; we only feed its measured states to ours
and record the setpoints it would have sent, beside what the vehicle did. Rules (the same for
every log format):

* **Segments.** A segment is a stretch with the same (mode, armed) and no gap. At the start of
  each segment the controller is reset and, unless the log has a position setpoint for that
  moment, the reference is to **hold the segment's first position and yaw** (zero velocity and
  acceleration) — what our law would have been asked to do had it taken over there.
* **Gaps.** Two consecutive states more than ``gap_s`` apart (vehicle time) start a new segment
  (reset, new hold); vehicle time going backwards (a reboot) does too. Both are reported.
* The controller is ``make_controller(settings.controller, output="rates")``: its thrust output
  is relative to its model vehicle (``settings.vehicle``, quad-x by default), not the logged one —
  fine for open-loop comparison of shapes and rates, not for absolute thrust.
* Setpoints go through :func:`offboard.daemon.setpoint.rate_setpoint`, as the daemon sends them.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field, replace
from typing import Any

from offboard import frames
from offboard.control import make_controller, make_velocity_filter
from offboard.control.types import NonFiniteInputError, Reference, Vec3, VehicleState
from offboard.daemon.config import DaemonSettings
from offboard.daemon.setpoint import RateSetpoint, UnsafeSetpoint, rate_setpoint
from offboard.recording.writer import Recorder

MAX_LISTED = 20


def state_from_ned_frd(q_ned_frd: frames.Quat, rates_frd_rad_s: Vec3, pos_ned_m: Vec3,
                       vel_ned_m_s: Vec3) -> VehicleState:
    """The law's state (ENU/FLU) from an estimate in the wire's frames: attitude q = (w, x, y, z)
    rotating FRD into NED, body rates FRD (rad/s), position and velocity NED (m, m/s); the
    conversions of :mod:`offboard.frames`, as in the daemon's StateAssembler. A ``ValueError`` if
    *q* cannot be normalized."""
    euler = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(frames.quat_normalize(q_ned_frd)))
    rates_flu = frames.frd_to_flu(rates_frd_rad_s)
    return VehicleState(pos_enu_m=frames.ned_to_enu(pos_ned_m), vel_enu_m_s=frames.ned_to_enu(vel_ned_m_s),
                        euler_rad=euler,
                        euler_rate_rad_s=frames.body_rates_to_euler_rates(euler[0], euler[1], *rates_flu))


def setpoint_diff(a: RateSetpoint, b: RateSetpoint) -> float:
    """Largest absolute difference over thrust and the three body rates."""
    return max(abs(a.thrust_norm - b.thrust_norm),
               *(abs(x - y) for x, y in zip(a.body_rates_frd_rad_s, b.body_rates_frd_rad_s)))


@dataclass
class OpenLoopStats:
    states: int = 0
    setpoints: int = 0
    resets: int = 0
    gaps: int = 0
    time_went_back: int = 0
    skipped: collections.Counter[str] = field(default_factory=collections.Counter)
    segments: list[dict[str, Any]] = field(default_factory=list)
    segment_count: int = 0
    compared: int = 0
    max_abs_diff: float | None = None
    t_first: float | None = None
    t_last: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"states": self.states, "setpoints": self.setpoints, "resets": self.resets, "gaps": self.gaps,
                "time_went_back": self.time_went_back, "segment_count": self.segment_count,
                "segments": self.segments, "skipped_steps": dict(self.skipped)}


class OpenLoop:
    """Steps one controller over states handed in time order (see the module docstring)."""

    def __init__(self, settings: DaemonSettings, recorder: Recorder | None = None, gap_s: float = 0.5) -> None:
        self.settings = settings
        self.ctrl = make_controller(settings.controller, output="rates")
        self.vfilter = make_velocity_filter(settings.controller)
        lim = settings.controller.limits
        self.max_rates = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
        self.rec = recorder
        self.gap_s = gap_s
        self.stats = OpenLoopStats()
        self._t_prev: float | None = None
        self._segment: Any = object()
        self._hold: Reference | None = None

    def _event(self, t_s: float, kind: str, text: str) -> None:
        if self.rec is not None:
            self.rec.event(t_s, kind, text)

    def _new_segment(self, t_s: float, key: Any, st: VehicleState, why: str) -> None:
        self.ctrl.reset()
        if self.vfilter is not None:
            self.vfilter.reset()
        self.stats.resets += 1
        self._segment = key
        self._hold = Reference(pos_enu_m=st.pos_enu_m, yaw_rad=st.euler_rad[2])
        self.stats.segment_count += 1
        if len(self.stats.segments) < MAX_LISTED:
            self.stats.segments.append({"t_s": t_s, "segment": str(key), "why": why,
                                        "hold_enu_m": list(st.pos_enu_m), "hold_yaw_rad": st.euler_rad[2]})
        self._event(t_s, "segment", f"{why}: {key}; hold {tuple(round(v, 2) for v in st.pos_enu_m)}")

    def step(self, t_s: float, st: VehicleState, segment: Any, target: Reference | None = None,
             compare: RateSetpoint | None = None, gap: str | None = None) -> RateSetpoint | None:
        """One state at vehicle time *t_s*. *target*: a logged reference for this moment (else hold);
        *compare*: a logged setpoint of ours to compare with; *gap*: the caller saw a gap in the data
        before this state (its description) — a new segment. Returns the setpoint, or None."""
        s = self.stats
        if not all(math.isfinite(v) for v in (*st.pos_enu_m, *st.vel_enu_m_s, *st.euler_rad, *st.euler_rate_rad_s)):
            s.skipped["non-finite state"] += 1
            return None
        if self._t_prev is None:
            self._new_segment(t_s, segment, st, "start")
        elif t_s < self._t_prev:
            s.time_went_back += 1
            self._new_segment(t_s, segment, st, f"time went back by {self._t_prev - t_s:.3f} s")
        elif t_s - self._t_prev > self.gap_s or gap is not None:
            s.gaps += 1
            self._new_segment(t_s, segment, st, gap or f"gap of {t_s - self._t_prev:.3f} s")
        elif segment != self._segment:
            self._new_segment(t_s, segment, st, "mode change")
        self._t_prev = t_s
        assert self._hold is not None
        ref = target if target is not None else self._hold
        # The law sees the velocity made consistent with the position; the recording keeps the log's.
        law_st = st if self.vfilter is None else replace(
            st, vel_enu_m_s=self.vfilter.update(t_s, st.pos_enu_m, st.vel_enu_m_s))
        try:
            out = self.ctrl.step(t_s, law_st, ref)
            sp = rate_setpoint(out, self.max_rates)
        except NonFiniteInputError as exc:
            s.skipped[f"controller rejected input: {str(exc).split(' is ')[0]}"] += 1
            return None
        except UnsafeSetpoint as exc:
            s.skipped[f"unsafe setpoint: {str(exc)[:40]}"] += 1
            return None
        s.states += 1
        s.setpoints += 1
        s.t_first = t_s if s.t_first is None else s.t_first
        s.t_last = t_s
        if compare is not None:
            d = setpoint_diff(sp, compare)
            s.compared += 1
            s.max_abs_diff = d if s.max_abs_diff is None else max(s.max_abs_diff, d)
        if self.rec is not None:
            self.rec.state(t_s, st)
            self.rec.control(t_s, out, ref)
            self.rec.setpoint(t_s, sp.thrust_norm, sp.body_rates_frd_rad_s, round(t_s * 1e3))
        return sp
