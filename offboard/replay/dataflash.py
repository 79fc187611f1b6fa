"""ArduPilot DataFlash logs (``.bin``, text ``.log``): what ``offboard info`` shows, and the open-loop replay.

Read with pymavlink's DFReader, guarded (:mod:`offboard.replay.dfread`: damage, truncation). Time is
each message's ``TimeUS`` (µs since boot, the vehicle clock). Units are the log's own (its FMTU
messages) where it names them, else ArduPilot's documented ones (:data:`DEFAULT_UNITS`), converted
by :func:`offboard.frames.unit_scale`; frames by :mod:`offboard.frames` (ArduPilot logs NED / FRD).

**State** (the law's input), at each EKF3 ``XKF1`` (EKF2: ``NKF1``) of the primary core (``XKF4.PI``):
position ``PN, PE, PD`` (m, NED from the EKF origin) and velocity ``VN, VE, VD`` (m/s, NED); attitude
from ``XKQ`` of the same core (``Q1..Q4`` = w, x, y, z, FRD → NED), else ``XKF1.Roll/Pitch/Yaw`` (deg,
ZYX, 0.01° steps); body rates from ``RATE.R/P/Y`` (deg/s, FRD: the gyro the rate loop used), else
``IMU[0].GyrX/Y/Z`` (rad/s). Each step takes the latest sample of each at or before the ``XKF1``
time: messages are taken in file order and a step waits for the first message with a later
``TimeUS``, so every message of the same logging loop counts. Rates more than ``gap_s`` older than
the position are stale (the step is skipped, counted).

**Segments** are (mode, armed) as in :mod:`offboard.replay.openloop`: ``MODE.ModeNum`` named by
pymavlink's table for the vehicle type (VER / firmware MSG), ``ARM.ArmState`` (``EV`` ARMED /
DISARMED when the log has no ARM); before the first arming transition the vehicle is in the
opposite state (a log that starts at arming holds no ARM for it). A gap of more than ``gap_s``
between estimates, or ``TimeUS`` going back (a reboot), starts a new segment too.

**Reference**: ArduPilot's own position-controller target ``PSCN/PSCE/PSCD`` (``TPN, TPE, TPD`` m,
``TVN, TVE, TVD`` m/s, NED from the EKF origin) when all three are at most ``gap_s`` old (GUIDED
position, LAND, LOITER...), with the vehicle's own yaw; else hold the segment's start.

**Beside it** (each at its own time): ``RATE`` → ``/vehicle/rates`` (R, P, Y) and ``/vehicle/setpoint``
(RDes, PDes, YDes; thrust = ``AOut``, the motors' throttle 0..1); ``ATT`` DesRoll/DesPitch/DesYaw →
``/vehicle/attitude_setpoint`` (ENU/FLU); ``RCOU`` → ``/vehicle/servo_output``; ``GUIA`` (the
SET_ATTITUDE_TARGET the vehicle accepted in GUIDED: body rates FRD, thrust — an offboard
controller's, ours when this daemon flew) → ``/vehicle/guided_target``, and the latest within
``gap_s`` is what ``max_abs_setpoint_diff`` compares our setpoint with; MODE, ARM, EV, MSG, ERR and
the parameters of :data:`LAW_PARAMS` → ``/events``.

**SITL truth**: ``SIM2`` (position from SITL's home, m, NED; velocity m/s, NED; logged every loop)
and ``SIM`` (attitude quaternion) at each step → ``/sim/truth``, in the EKF origin's frame: the
home → origin offset is the mean over the log of ``SIM``'s geodetic position relative to the
``ORGN`` origin minus ``SIM2``'s at the same ``TimeUS`` — independent of the estimate. replay.json's
``sim_truth`` gives estimate − truth per axis (mean, RMS, max).
"""

from __future__ import annotations

import collections
import itertools
import math
import statistics
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from offboard import frames
from offboard.control.types import Reference
from offboard.daemon.config import DaemonSettings
from offboard.daemon.setpoint import RateSetpoint
from offboard.recording.reader import LogError
from offboard.recording.writer import Recorder
from offboard.replay.dfread import DataflashLog, open_dataflash
from offboard.replay.openloop import OpenLoop, state_from_ned_frd

#: ArduPilot's units for the fields used, when the log's FMTU names none (AP_NavEKF3/LogStructure.h,
#: AC_AttitudeControl/LogStructure.h, AP_AHRS/LogStructure.h, SITL/SIM_Aircraft.cpp, ArduCopter/Log.cpp).
DEFAULT_UNITS: dict[tuple[str, str], str] = {
    **{(k, f): "deg" for k in ("XKF1", "NKF1") for f in ("Roll", "Pitch", "Yaw")},
    **{(k, f): "m/s" for k in ("XKF1", "NKF1") for f in ("VN", "VE", "VD")},
    **{(k, f): "m" for k in ("XKF1", "NKF1") for f in ("PN", "PE", "PD")},
    **{("RATE", f): "deg/s" for f in ("R", "P", "Y", "RDes", "PDes", "YDes")},
    **{("IMU", f): "rad/s" for f in ("GyrX", "GyrY", "GyrZ")},
    **{("ATT", f): "deg" for f in ("DesRoll", "DesPitch", "DesYaw")},
    **{("GUIA", f): "deg/s" for f in ("RollRt", "PitchRt", "YawRt")},
    **{("SIM2", f): "m" for f in ("PN", "PE", "PD")}, **{("SIM2", f): "m/s" for f in ("VN", "VE", "VD")},
    **{(k, f): "m" for k, f in (("PSCN", "TPN"), ("PSCE", "TPE"), ("PSCD", "TPD"))},
    **{(k, f): "m/s" for k, f in (("PSCN", "TVN"), ("PSCE", "TVE"), ("PSCD", "TVD"))},
}
#: The parameters that matter to the law (``offboard info`` and ``/events``), with their units.
LAW_PARAMS: dict[str, str] = {
    "MOT_THST_HOVER": "throttle 0..1 (learned in flight when MOT_HOVER_LEARN = 2)", "MOT_HOVER_LEARN": "",
    "MOT_THST_EXPO": "thrust curve 0..1", "MOT_SPIN_MIN": "throttle 0..1", "MOT_SPIN_MAX": "throttle 0..1",
    "ATC_RATE_R_MAX": "deg/s (0: no limit)", "ATC_RATE_P_MAX": "deg/s (0: no limit)",
    "ATC_RATE_Y_MAX": "deg/s (0: no limit)", "ATC_ACCEL_R_MAX": "cdeg/s/s (0: no limit)",
    "ATC_ACCEL_P_MAX": "cdeg/s/s (0: no limit)", "ATC_ACCEL_Y_MAX": "cdeg/s/s (0: no limit)",
    "ATC_INPUT_TC": "s", "ATC_RATE_FF_ENAB": "", "ATC_SLEW_YAW": "cdeg/s", "ANGLE_MAX": "cdeg",
    "GUID_OPTIONS": "bitmask; bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, not climb rate",
    "GUID_TIMEOUT": "s", "FRAME_CLASS": "", "FRAME_TYPE": "",
}
#: ``EV`` ids (``LogEvent``, AP_Logger/AP_Logger.h) worth naming.
EVENTS = {10: "ARMED", 11: "DISARMED", 15: "AUTO_ARMED", 17: "LAND_COMPLETE_MAYBE", 18: "LAND_COMPLETE",
          19: "LOST_GPS", 21: "FLIP_START", 22: "FLIP_END", 25: "SET_HOME", 28: "NOT_LANDED",
          54: "MOTORS_EMERGENCY_STOPPED", 55: "MOTORS_EMERGENCY_STOP_CLEARED", 56: "MOTORS_INTERLOCK_DISABLED",
          57: "MOTORS_INTERLOCK_ENABLED", 60: "EKF_ALT_RESET", 61: "LAND_CANCELLED_BY_PILOT", 62: "EKF_YAW_RESET",
          67: "GPS_PRIMARY_CHANGED", 73: "LAND_REPO_ACTIVE", 85: "EK3_SOURCES_SET_TO_PRIMARY",
          86: "EK3_SOURCES_SET_TO_SECONDARY", 87: "EK3_SOURCES_SET_TO_TERTIARY"}
EV_ARMED, EV_DISARMED = 10, 11
#: ``MODE.Rsn`` (``ModeReason``, AP_Vehicle/ModeReason.h), the first 34.
MODE_REASONS = ("UNKNOWN", "RC_COMMAND", "GCS_COMMAND", "RADIO_FAILSAFE", "BATTERY_FAILSAFE", "GCS_FAILSAFE",
                "EKF_FAILSAFE", "GPS_GLITCH", "MISSION_END", "THROTTLE_LAND_ESCAPE", "FENCE_BREACHED",
                "TERRAIN_FAILSAFE", "BRAKE_TIMEOUT", "FLIP_COMPLETE", "AVOIDANCE", "AVOIDANCE_RECOVERY",
                "THROW_COMPLETE", "TERMINATE", "TOY_MODE", "CRASH_FAILSAFE", "SOARING_FBW_B_WITH_MOTOR_RUNNING",
                "SOARING_THERMAL_DETECTED", "SOARING_THERMAL_ESTIMATE_DETERIORATED", "VTOL_FAILED_TRANSITION",
                "VTOL_FAILED_TAKEOFF", "FAILSAFE", "INITIALISED", "SURFACE_COMPLETE", "BAD_DEPTH", "LEAK_FAILSAFE",
                "SERVOTEST", "STARTUP", "SCRIPTING", "UNAVAILABLE")
ORIGIN_EKF = 0  # ORGN.Type: AP_AHRS::LogOriginType::ekf_origin
DAY_US = 86_400 * 1_000_000
REBOOT_US = 1_000_000  # TimeUS going back by more than this is a reboot, not reordering within a loop
TRUTH_MATCH_S = 0.02  # SIM / SIM2 used for a step only this close to it (they are logged every loop)
MAX_LISTED = 50
#: A DataFlash message has no checksum: one whose bytes were overwritten may still parse. An estimate
#: beyond these (position from the EKF origin, m; velocity m/s; body rates rad/s) is taken as corrupt.
MAX_POS_M = 1.0e6
MAX_VEL_M_S = 1.0e3
#: What reading a field of a damaged message can raise (text logs parse numbers only when read).
_FIELD_ERRORS = (ValueError, TypeError, AttributeError, IndexError, KeyError, OverflowError)
#: Messages every reading uses (modes, arming, events, parameters, the vehicle, the origin).
TIMELINE = frozenset({"MODE", "ARM", "EV", "MSG", "ERR", "PARM", "VER", "ORGN"})


class _Units:
    """Scale factors to SI per (message, field), from the log's units or :data:`DEFAULT_UNITS`."""

    def __init__(self) -> None:
        self._scales: dict[tuple[str, str, str], float] = {}
        self.problems: list[str] = []

    def scale(self, m: Any, field: str, si: str) -> float:
        key = (m.fmt.name, field, si)
        f = self._scales.get(key)
        if f is None:
            try:
                logged = m.fmt.get_unit(field)
            except Exception:
                logged = ""
            unit = logged if logged and logged not in ("UNKNOWN", "instance") else \
                DEFAULT_UNITS.get((m.fmt.name, field), si)
            try:
                f = frames.unit_scale(unit, si)
            except ValueError as exc:
                f = math.nan  # never used as some other quantity
                self.problems.append(f"{m.fmt.name}.{field}: {exc}: not used")
            self._scales[key] = f
        return f

    def vec(self, m: Any, fields: tuple[str, str, str], si: str) -> tuple[float, float, float]:
        return (float(getattr(m, fields[0])) * self.scale(m, fields[0], si),
                float(getattr(m, fields[1])) * self.scale(m, fields[1], si),
                float(getattr(m, fields[2])) * self.scale(m, fields[2], si))


def _core(m: Any) -> int:
    return int(m.C) if "C" in m.fmt.colhash else 0


def _mode_name(m: Any, mapping: dict[int, str]) -> str:
    num = getattr(m, "ModeNum", None) if "ModeNum" in m.fmt.colhash else getattr(m, "Mode", None)
    if isinstance(num, str) and not num.strip().lstrip("-").isdigit():
        return num.strip().upper()  # a text log may name it
    n = int(num) if num is not None else -1
    return mapping.get(n, f"mode {n}")


def _reason(m: Any) -> str:
    if "Rsn" not in m.fmt.colhash:
        return ""
    r = int(m.Rsn)
    return MODE_REASONS[r] if 0 <= r < len(MODE_REASONS) else f"reason {r}"


def _armed_transitions(msgs: list[Any]) -> tuple[str, list[tuple[int, bool]]]:
    """(source, [(TimeUS, armed)]) from ARM, else from EV ARMED / DISARMED (unreadable ones left out)."""
    arm: list[tuple[int, bool]] = []
    ev: list[tuple[int, bool]] = []
    for m in msgs:
        try:
            if m.fmt.name == "ARM":
                arm.append((int(m.TimeUS), bool(int(m.ArmState))))
            elif m.fmt.name == "EV" and int(m.Id) in (EV_ARMED, EV_DISARMED):
                ev.append((int(m.TimeUS), int(m.Id) == EV_ARMED))
        except _FIELD_ERRORS:
            continue
    return ("ARM", arm) if arm else ("EV", ev)


class _Timeline:
    """Mode, arming and what happened, message by message (shared by info and the replay)."""

    def __init__(self, log: DataflashLog, msgs: list[Any]) -> None:
        self.mapping = mavutil.mode_mapping_bynumber(log.mav_type) or {}
        self.arm_source, transitions = _armed_transitions(msgs)
        #: Before the first transition the vehicle was in the opposite state; None: no transition.
        self.armed: bool | None = (not transitions[0][1]) if transitions else None
        self.armed_at_start = self.armed
        self.mode = "UNKNOWN"
        self.modes: list[dict[str, Any]] = []
        self.arming: list[dict[str, Any]] = []
        self.events: list[str] = []
        self.event_count = 0
        self.params: dict[str, dict[str, Any]] = {}
        self.param_count = 0
        self._param_names: set[str] = set()
        self.firmware = ""
        self.frame = ""
        self.origin: tuple[float, float, float] | None = None

    def _note(self, t_s: float, kind: str, text: str, rec: Recorder | None) -> None:
        if kind != "param":  # the parameters are listed on their own
            self.event_count += 1
            if len(self.events) < MAX_LISTED:
                self.events.append(f"{t_s:10.3f} s  {kind}: {text}")
        if rec is not None:
            rec.event(t_s, kind, text)

    def update(self, m: Any, t_s: float, rec: Recorder | None) -> bool:
        """Take *m* if it is a timeline message; True when the (mode, armed) segment may have changed."""
        name = m.fmt.name
        if name == "MODE":
            self.mode = _mode_name(m, self.mapping)
            reason = _reason(m)
            self.modes.append({"t_s": t_s, "mode": self.mode, "reason": reason})
            self._note(t_s, "mode", f"{self.mode}" + (f" ({reason})" if reason else ""), rec)
            return True
        if (name == "ARM" and self.arm_source == "ARM") or (
                name == "EV" and self.arm_source == "EV" and int(m.Id) in (EV_ARMED, EV_DISARMED)):
            self.armed = bool(int(m.ArmState)) if name == "ARM" else int(m.Id) == EV_ARMED
            entry: dict[str, Any] = {"t_s": t_s, "armed": self.armed}
            text = "armed" if self.armed else "disarmed"
            if name == "ARM" and "Method" in m.fmt.colhash:
                entry["method"] = int(m.Method)
                entry["forced"] = bool(int(m.Forced)) if "Forced" in m.fmt.colhash else False
                text += f" (method {entry['method']}{', forced' if entry['forced'] else ''})"
            self.arming.append(entry)
            self._note(t_s, "arming", text, rec)
            return True
        if name == "EV":
            ev = int(m.Id)
            self._note(t_s, "event", EVENTS.get(ev, f"event {ev}"), rec)
            return ev in (EV_ARMED, EV_DISARMED)
        if name == "MSG":
            text = str(m.Message).strip()
            if text.startswith("Frame: "):
                self.frame = text[7:]
            if not self.firmware and text.startswith(("ArduCopter", "ArduPlane", "ArduRover", "ArduSub", "Blimp")):
                self.firmware = text
            self._note(t_s, "statustext", text, rec)
        elif name == "ERR":
            self._note(t_s, "error", f"subsystem {int(m.Subsys)} code {int(m.ECode)}", rec)
        elif name == "VER" and "FWS" in m.fmt.colhash:
            self.firmware = str(m.FWS).strip() or self.firmware
        elif name == "PARM":
            pname, value = str(m.Name), float(m.Value)
            if pname not in self._param_names:
                self._param_names.add(pname)
                self.param_count += 1
            if pname in LAW_PARAMS:
                p = self.params.setdefault(pname, {"value": value, "first": value, "unit": LAW_PARAMS[pname],
                                                   "changes": []})
                if value != p["value"] or not p["changes"]:
                    p["changes"].append([t_s, value])
                    self._note(t_s, "param", f"{pname} = {value:g}", rec)
                p["value"] = value
        elif name == "ORGN" and self.origin is None and int(m.Type) == ORIGIN_EKF:
            self.origin = (float(m.Lat), float(m.Lng), float(m.Alt))
        return False

    def as_dict(self) -> dict[str, Any]:
        # The first entry of "changes" is the first value: left out.
        params = {k: {**self.params[k], "changes": self.params[k]["changes"][1:]} for k in LAW_PARAMS
                  if k in self.params}
        spans: list[dict[str, Any]] = []
        for m in self.modes:  # MODE is logged again when a log starts: repeats merged
            if spans and spans[-1]["mode"] == m["mode"]:
                continue
            if spans:
                spans[-1]["to_s"] = m["t_s"]
            spans.append({"mode": m["mode"], "from_s": m["t_s"], "to_s": None, "reason": m["reason"]})
        return {"firmware": self.firmware, "frame": self.frame, "modes": spans[:MAX_LISTED],
                "mode_changes": len(spans), "mode_messages": len(self.modes), "arming": self.arming[:MAX_LISTED],
                "armed_at_start": self.armed_at_start, "arming_from": self.arm_source,
                "parameters": params, "parameter_count": self.param_count,
                "events": self.events, "event_count": self.event_count}


def _ekf(log: DataflashLog, msgs: list[Any] | None = None) -> str:
    if log.counts:
        return "NKF" if not log.counts.get("XKF1") and log.counts.get("NKF1") else "XKF"
    names = {m.fmt.name for m in msgs or ()}
    return "NKF" if "XKF1" not in names and "NKF1" in names else "XKF"


def _ekfs(log: DataflashLog, ekf: str) -> tuple[str, ...]:
    """The EKF message prefixes to read: the one found, or both while the types are not known yet (a
    log read message by message: its counts come with the reading)."""
    return (ekf,) if log.counts else ("XKF", "NKF")


def _quat(ekf: str) -> str:
    """The EKF's attitude quaternion message: XKQ (EKF3), NKQ (EKF2)."""
    return f"{ekf[0]}KQ"


class _TimeFilter:
    """Drops messages whose TimeUS is more than a day from the previous one's (a corrupt header that
    happened to look like a message); after 20 in a row the new time is believed."""

    def __init__(self) -> None:
        self.last: int | None = None
        self.rejected = 0
        self._run = 0

    def ok(self, t_us: int) -> bool:
        if self.last is not None and abs(t_us - self.last) > DAY_US and self._run < 20:
            self.rejected += 1
            self._run += 1
            return False
        self.last, self._run = t_us, 0
        return True


# ------------------------------------------------------------------------------------------ info
def scan_dataflash(path: str | Path, gap_s: float = 0.5) -> dict[str, Any]:
    """What ``offboard info`` shows for a DataFlash log: duration, message types and counts, vehicle,
    modes over time, arming, the law's parameters, the estimate's gaps, events, damage."""
    with open_dataflash(path) as log:
        ekf = _ekf(log)
        msgs = log.read(TIMELINE | {f"{e}{k}" for e in _ekfs(log, ekf) for k in "14"})
    ekf = _ekf(log, msgs)  # the counts are known now (read message by message: only after reading)
    tl = _Timeline(log, msgs)
    tf = _TimeFilter()
    t_lo = t_hi = None
    primary = 0
    est: list[int] = []
    bad = 0
    for m in msgs:
        try:
            t_us = int(m.TimeUS)
            if not tf.ok(t_us):
                continue
            t_lo = t_us if t_lo is None else min(t_lo, t_us)
            t_hi = t_us if t_hi is None else max(t_hi, t_us)
            name = m.fmt.name
            if name == f"{ekf}4" and "PI" in m.fmt.colhash:
                primary = int(m.PI)
            elif name == f"{ekf}1":
                if _core(m) == primary:
                    est.append(t_us)
            else:
                tl.update(m, t_us * 1e-6, None)
        except _FIELD_ERRORS:
            bad += 1
    pairs = list(itertools.pairwise(est))
    gaps = [{"t_s": a * 1e-6, "gap_s": (b - a) * 1e-6} for a, b in pairs if b - a > gap_s * 1e6]
    back = sum(1 for a, b in pairs if b < a)
    span = (t_hi - t_lo) * 1e-6 if t_lo is not None and t_hi is not None else 0.0
    steps = [(b - a) * 1e-6 for a, b in pairs if b > a]
    rate = 1.0 / statistics.median(steps) if steps else 0.0
    problems = list(log.problems)
    if bad:
        problems.append(f"{bad} messages with unreadable fields (corrupt), skipped")
    if tf.rejected:
        problems.append(f"{tf.rejected} messages with a TimeUS more than a day from their neighbours' (corrupt), "
                        "skipped")
    start = log.time_base_unix_s + t_lo * 1e-6 if log.time_base_unix_s and t_lo is not None else None
    return {"format": "dataflash", "encoding": log.encoding, "path": str(path), "size_bytes": log.size_bytes,
            "duration_s": span, "start_unix_s": start, "messages": sum(log.counts.values()),
            "message_types": dict(log.counts.most_common()), "read_by": log.read_by,
            **tl.as_dict(),
            "estimate": {"message": f"{ekf}1", "primary_core": primary, "samples": len(est), "rate_hz": rate,
                         "span_s": (est[-1] - est[0]) * 1e-6 if len(est) > 1 else 0.0},
            "gaps": gaps[:MAX_LISTED], "gap_count": len(gaps), "gap_s": gap_s, "time_went_back": back,
            "sim_truth": bool(log.counts.get("SIM2") or log.counts.get("SIM")),
            "problems": problems, "warnings": log.warnings, "damaged": bool(problems or log.warnings)}


# ---------------------------------------------------------------------------------------- replay
class _Stats:
    """Mean, RMS and max |x| per axis of a list of 3-vectors."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float]] = []

    def as_dict(self, scale: float = 1.0) -> dict[str, list[float]] | None:
        if not self.rows:
            return None
        n = len(self.rows)
        cols = list(zip(*self.rows))
        return {"mean": [scale * math.fsum(c) / n for c in cols],
                "rms": [scale * math.sqrt(math.fsum(x * x for x in c) / n) for c in cols],
                "max_abs": [scale * max(map(abs, c)) for c in cols]}


def _home_to_origin(msgs: list[Any], origin: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
    """Mean over the log of SIM's geodetic position (NED from the EKF origin) − SIM2's (NED from SITL's
    home) at the same TimeUS: the offset from SITL's home to the EKF origin, m."""
    if origin is None:
        return None
    sims: dict[int, Any] = {}
    for m in msgs:
        if m.fmt.name == "SIM":
            try:
                sims[int(m.TimeUS)] = m
            except _FIELD_ERRORS:
                continue
    acc = [0.0, 0.0, 0.0]
    n = 0
    for m in msgs:
        try:
            if m.fmt.name == "SIM2":
                s = sims.get(int(m.TimeUS))
                if s is None:
                    continue
                d = frames.geodetic_to_ned(float(s.Lat), float(s.Lng), float(s.Alt), *origin)
                v = (d[0] - float(m.PN), d[1] - float(m.PE), d[2] - float(m.PD))
                if all(math.isfinite(x) and abs(x) < 1e4 for x in v):
                    acc = [a + x for a, x in zip(acc, v)]
                    n += 1
        except _FIELD_ERRORS:
            continue
    return (acc[0] / n, acc[1] / n, acc[2] / n) if n else None


Vec = tuple[float, float, float]


class _Replay:
    """The replay's state: the latest sample of each kind, as (TimeUS, values converted to SI)."""

    def __init__(self, log: DataflashLog, msgs: list[Any], ekf: str, settings: DaemonSettings,
                 recorder: Recorder | None, gap_s: float, now: list[float]) -> None:
        self.log, self.ekf, self.rec, self.gap_s, self.now = log, ekf, recorder, gap_s, now
        self.loop = OpenLoop(settings, recorder, gap_s)
        self.tl = _Timeline(log, msgs)
        self.units = _Units()
        self.latest: dict[str, tuple[int, Any]] = {}
        self.primary = 0
        self.skipped: collections.Counter[str] = collections.Counter()
        self.used: collections.Counter[str] = collections.Counter()
        self.vehicle_sp = 0
        self.ref_from: collections.Counter[str] = collections.Counter()
        self.offset: Vec | None = None
        self.err_pos, self.err_vel, self.err_att = _Stats(), _Stats(), _Stats()
        self.truth_steps = 0
        self.rate_src = "RATE"
        self.att_src: collections.Counter[str] = collections.Counter()

    # -- values of one message (raise on a field that does not read: the message is skipped) ---
    def estimate(self, m: Any) -> tuple[int, Vec, Vec, Vec]:
        """XKF1 / NKF1: (core, position NED m, velocity NED m/s, ZYX Euler FRD→NED rad)."""
        u = self.units
        return (_core(m), u.vec(m, ("PN", "PE", "PD"), "m"), u.vec(m, ("VN", "VE", "VD"), "m/s"),
                u.vec(m, ("Roll", "Pitch", "Yaw"), "rad"))

    def absorb(self, m: Any, name: str, t_us: int) -> None:
        """Keep the values of an auxiliary message as the latest of its kind; record what the vehicle did."""
        u = self.units
        if name == _quat(self.ekf) or name == "SIM":
            q = (float(m.Q1), float(m.Q2), float(m.Q3), float(m.Q4))
            self.latest[f"{name}{_core(m)}" if name != "SIM" else name] = (t_us, q)
        elif name == "RATE":
            rates = u.vec(m, ("R", "P", "Y"), "rad/s")
            des = u.vec(m, ("RDes", "PDes", "YDes"), "rad/s")
            thrust = float(m.AOut) if "AOut" in m.fmt.colhash else math.nan
            self.latest[name] = (t_us, rates)
            self.vehicle_sp += 1
            if self.rec is not None:
                t = self.now[0] = t_us * 1e-6
                self.rec.series(t, "/vehicle/rates", {"p_frd_rad_s": rates[0], "q_frd_rad_s": rates[1],
                                                      "r_frd_rad_s": rates[2]})
                self.rec.setpoint(t, thrust, des, t_us // 1000, topic="/vehicle/setpoint")
        elif name == "IMU":
            if _core_i(m) == 0:
                self.latest[name] = (t_us, u.vec(m, ("GyrX", "GyrY", "GyrZ"), "rad/s"))
        elif name == "GUIA":
            rates = u.vec(m, ("RollRt", "PitchRt", "YawRt"), "rad/s")
            thrust = float(m.Thrust)
            self.latest[name] = (t_us, (thrust, rates))
            if self.rec is not None:
                self.now[0] = t_us * 1e-6
                self.rec.series(t_us * 1e-6, "/vehicle/guided_target", {
                    "thrust_norm": thrust, "p_frd_rad_s": rates[0], "q_frd_rad_s": rates[1], "r_frd_rad_s": rates[2]})
        elif name in ("PSCN", "PSCE", "PSCD"):
            a = name[3]
            self.latest[name] = (t_us, (float(getattr(m, f"TP{a}")) * u.scale(m, f"TP{a}", "m"),
                                        float(getattr(m, f"TV{a}")) * u.scale(m, f"TV{a}", "m/s")))
        elif name == "SIM2":
            self.latest[name] = (t_us, (u.vec(m, ("PN", "PE", "PD"), "m"), u.vec(m, ("VN", "VE", "VD"), "m/s")))
        elif name == "ATT" and self.rec is not None:
            e = frames.euler_ned_frd_to_enu_flu(*u.vec(m, ("DesRoll", "DesPitch", "DesYaw"), "rad"))
            self.now[0] = t_us * 1e-6
            self.rec.series(t_us * 1e-6, "/vehicle/attitude_setpoint",
                            {"roll_des_enu_flu_rad": e[0], "pitch_des_enu_flu_rad": e[1], "yaw_des_enu_rad": e[2]})
        elif name == "RCOU" and self.rec is not None:
            self.now[0] = t_us * 1e-6
            self.rec.series(t_us * 1e-6, "/vehicle/servo_output", {f"servo{k}_raw_us": float(getattr(m, f"C{k}"))
                                                                   for k in range(1, 9) if f"C{k}" in m.fmt.colhash})

    def _fresh(self, key: str, t_us: int, within_s: float) -> Any:
        got = self.latest.get(key)
        return got[1] if got is not None and abs(t_us - got[0]) <= within_s * 1e6 else None

    # -- one step -----------------------------------------------------------------------------
    def step(self, est: tuple[int, Vec, Vec, Vec], t_us: int) -> None:
        core, pos, vel, euler = est
        q = self._fresh(f"{_quat(self.ekf)}{core}", t_us, self.gap_s)
        if q is not None:
            self.att_src[_quat(self.ekf)] += 1
        else:
            q = frames.quat_from_euler(*euler)
            self.att_src[f"{self.ekf}1 Euler"] += 1
        rates = self._fresh("RATE", t_us, self.gap_s)
        if rates is None:
            rates = self._fresh("IMU", t_us, self.gap_s)
            if rates is None:
                self.loop.stats.skipped["body rates (RATE, IMU) missing or stale"] += 1
                return
            self.rate_src = "IMU"
        if any(abs(v) > MAX_POS_M for v in pos) or any(abs(v) > MAX_VEL_M_S for v in (*vel, *rates)):
            self.loop.stats.skipped["estimate out of range (corrupt)"] += 1  # a message with garbage fields
            return
        try:
            st = state_from_ned_frd(q, rates, pos, vel)
        except ValueError:
            self.loop.stats.skipped["attitude quaternion not normalizable"] += 1
            return
        ref = self._psc_reference(t_us, st.euler_rad[2])
        self.ref_from["PSCN/PSCE/PSCD target" if ref is not None else "hold segment start"] += 1
        g = self._fresh("GUIA", t_us, self.gap_s)
        cmp = RateSetpoint(g[0], g[1]) if g is not None and all(map(math.isfinite, (g[0], *g[1]))) else None
        t = self.now[0] = t_us * 1e-6
        if self.loop.step(t, st, (self.tl.mode, self.tl.armed), ref, cmp) is not None:
            self._truth(t_us, st)

    def _psc_reference(self, t_us: int, own_yaw_enu: float) -> Reference | None:
        axes = [self._fresh(k, t_us, self.gap_s) for k in ("PSCN", "PSCE", "PSCD")]
        if any(a is None for a in axes):
            return None
        pos, vel = (axes[0][0], axes[1][0], axes[2][0]), (axes[0][1], axes[1][1], axes[2][1])
        if not all(math.isfinite(v) for v in (*pos, *vel)):
            return None
        return Reference(pos_enu_m=frames.ned_to_enu(pos), yaw_rad=own_yaw_enu, vel_enu_m_s=frames.ned_to_enu(vel))

    def _truth(self, t_us: int, st: Any) -> None:
        s2 = self._fresh("SIM2", t_us, TRUTH_MATCH_S)
        if s2 is None:
            return
        (pn, pe, pd), vel_ned = s2
        off = self.offset or (0.0, 0.0, 0.0)
        pos = frames.ned_to_enu((pn + off[0], pe + off[1], pd + off[2]))
        vel = frames.ned_to_enu(vel_ned)
        if not all(math.isfinite(v) for v in (*pos, *vel)):
            return
        q = self._fresh("SIM", t_us, TRUTH_MATCH_S)
        euler = (math.nan, math.nan, math.nan)
        if q is not None:
            try:
                euler = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(frames.quat_normalize(q)))
            except ValueError:
                pass
        self.truth_steps += 1
        self.err_pos.rows.append((st.pos_enu_m[0] - pos[0], st.pos_enu_m[1] - pos[1], st.pos_enu_m[2] - pos[2]))
        self.err_vel.rows.append((st.vel_enu_m_s[0] - vel[0], st.vel_enu_m_s[1] - vel[1],
                                  st.vel_enu_m_s[2] - vel[2]))
        if all(math.isfinite(v) for v in euler):
            self.err_att.rows.append((st.euler_rad[0] - euler[0], st.euler_rad[1] - euler[1],
                                      frames.wrap_pi(st.euler_rad[2] - euler[2])))
        if self.rec is not None:
            self.rec.series(t_us * 1e-6, "/sim/truth", {
                "x_enu_m": pos[0], "y_enu_m": pos[1], "z_enu_m": pos[2], "vx_enu_m_s": vel[0],
                "vy_enu_m_s": vel[1], "vz_enu_m_s": vel[2], "roll_enu_flu_rad": euler[0],
                "pitch_enu_flu_rad": euler[1], "yaw_enu_rad": euler[2]})


def replay_dataflash(path: str | Path, settings: DaemonSettings, recorder: Recorder | None, *,
                     gap_s: float = 0.5, clock: list[float] | None = None) -> dict[str, Any]:
    """Open-loop replay of a DataFlash log (module docstring); returns the report (``replay.json``)."""
    with open_dataflash(path) as log:
        ekf = _ekf(log)
        types = TIMELINE | {"RATE", "ATT", "GUIA", "PSCN", "PSCE", "PSCD", "RCOU", "SIM"}
        types |= {t for e in _ekfs(log, ekf) for t in (f"{e}1", _quat(e), f"{e}4")}
        if not log.counts or not log.counts.get("RATE"):
            types |= {"IMU"}  # only needed without RATE
        msgs = log.read(types, sample={"SIM2"}, at={f"{ekf}1"})
    ekf = _ekf(log, msgs)  # the counts are known now (read message by message: only after reading)
    now = clock if clock is not None else [0.0]
    rp = _Replay(log, msgs, ekf, settings, recorder, gap_s, now)
    rp.offset = _home_to_origin(msgs, _origin(msgs))
    tf = _TimeFilter()
    est1, est4 = f"{ekf}1", f"{ekf}4"
    aux = {_quat(ekf), "SIM", "SIM2", "RATE", "IMU", "GUIA", "PSCN", "PSCE", "PSCD", "ATT", "RCOU"}
    pending: tuple[int, Vec, Vec, Vec] | None = None
    pending_t = 0
    t_lo = t_hi = None
    for m in msgs:
        name = m.fmt.name
        try:
            t_us = int(m.TimeUS)
            if not tf.ok(t_us):
                continue
            if pending is not None and (t_us > pending_t or pending_t - t_us > REBOOT_US):
                rp.step(pending, pending_t)
                pending = None
            t_lo = t_us if t_lo is None else min(t_lo, t_us)
            t_hi = t_us if t_hi is None else max(t_hi, t_us)
            if name == est1:
                est = rp.estimate(m)
                if est[0] == rp.primary:
                    pending, pending_t = est, t_us
                else:
                    rp.skipped[f"{est1} of core {est[0]} (not the primary)"] += 1
            elif name in aux:
                rp.absorb(m, name, t_us)
            elif name == est4:
                if "PI" in m.fmt.colhash and int(m.PI) >= 0 and int(m.PI) != rp.primary:
                    old, rp.primary = rp.primary, int(m.PI)
                    if recorder is not None:
                        recorder.event(t_us * 1e-6, "event", f"EKF primary core {old} → {rp.primary}")
            else:
                now[0] = t_us * 1e-6
                rp.tl.update(m, t_us * 1e-6, recorder)
            rp.used[name] += 1
        except _FIELD_ERRORS:
            rp.skipped[f"unreadable fields in {name} (corrupt)"] += 1
    if pending is not None:
        rp.step(pending, pending_t)
    return _report(path, log, rp, msgs, tf, t_lo, t_hi)


def _core_i(m: Any) -> int:
    return int(m.I) if "I" in m.fmt.colhash else 0


def _origin(msgs: list[Any]) -> tuple[float, float, float] | None:
    for m in msgs:
        try:
            if m.fmt.name == "ORGN" and int(m.Type) == ORIGIN_EKF:
                return float(m.Lat), float(m.Lng), float(m.Alt)
        except _FIELD_ERRORS:
            continue
    return None


def _report(path: str | Path, log: DataflashLog, rp: _Replay, msgs: list[Any], tf: _TimeFilter,
            t_lo: int | None, t_hi: int | None) -> dict[str, Any]:
    s = rp.loop.stats
    problems = list(log.problems) + rp.units.problems
    if tf.rejected:
        problems.append(f"{tf.rejected} messages with a TimeUS more than a day from their neighbours' (corrupt), "
                        "skipped")
    bad = sum(v for k, v in rp.skipped.items() if k.startswith("unreadable"))
    if bad:
        problems.append(f"{bad} messages with unreadable fields (corrupt), skipped")
    truth = None
    if rp.truth_steps:
        truth = {"steps": rp.truth_steps, "frame": "ENU from the EKF origin" if rp.offset else
                 "ENU; truth from SITL's home, estimate from the EKF origin (no ORGN / SIM to relate them)",
                 "home_to_origin_ned_m": list(rp.offset) if rp.offset else None,
                 "pos_err_m": rp.err_pos.as_dict(), "vel_err_m_s": rp.err_vel.as_dict(),
                 "att_err_deg": rp.err_att.as_dict(180.0 / math.pi),
                 "err_meaning": "estimate − truth (ENU, roll / pitch / yaw FLU), per axis, over the replayed steps"}
    est = f"{rp.ekf}1"
    report: dict[str, Any] = {
        "format": "dataflash", "encoding": log.encoding, "log": str(path), "read_by": log.read_by,
        "frames_read": len(msgs), "frames_skipped": sum(rp.skipped.values()) + tf.rejected,
        "frames_meaning": "DataFlash messages of the types used",
        "states": s.states, "setpoints": s.setpoints,
        "max_abs_setpoint_diff": s.max_abs_diff, "compared_setpoints": s.compared,
        "compared_with": "GUIA (the SET_ATTITUDE_TARGET the vehicle accepted in GUIDED)",
        "duration_s": (t_hi - t_lo) * 1e-6 if t_lo is not None and t_hi is not None else 0.0,
        "flight_time_used_s": (s.t_last - s.t_first) if s.t_first is not None and s.t_last is not None else 0.0,
        "estimate_from": f"{est} core {rp.primary} (primary), attitude {dict(rp.att_src)}, body rates {rp.rate_src}",
        "reference_from": dict(rp.ref_from),
        "skipped": dict(rp.skipped.most_common()), "messages_used": dict(rp.used.most_common()),
        "vehicle_setpoints": rp.vehicle_sp, **rp.tl.as_dict(), "sim_truth": truth,
        "problems": problems, "warnings": list(log.warnings), "damaged": bool(problems or log.warnings),
        **s.as_dict(),
    }
    report["reboots"] = s.time_went_back
    if not rp.used.get(est):
        report["problems"].append(f"no EKF estimate ({est}: position, velocity, attitude) in the log: nothing to "
                                  "replay")
    elif s.states == 0:
        report["problems"].append("no state with position, attitude and body rates: nothing to replay")
    report["usable"] = s.states > 0
    return report


__all__ = ["LAW_PARAMS", "LogError", "replay_dataflash", "scan_dataflash"]
