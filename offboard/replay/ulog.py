"""PX4 ULog (``.ulg``) through pyulog: scanning, vehicle states, and the open-loop replay.

Topics used (instance 0): ``vehicle_attitude`` (q = (w, x, y, z), FRD → NED),
``vehicle_local_position`` (x, y, z, vx, vy, vz, NED), ``vehicle_angular_velocity`` (xyz, FRD,
rad/s; older logs: ``vehicle_attitude.rollspeed/pitchspeed/yawspeed``), ``vehicle_status``
(nav_state, arming_state) for segments, ``vehicle_local_position_setpoint`` or
``trajectory_setpoint`` (x, y, z, yaw; NaN = not controlled) as the reference when present.
What the vehicle did: ``vehicle_rates_setpoint`` (roll, pitch, yaw FRD rad/s, thrust_body[2] =
−normalized thrust) → ``/vehicle/setpoint``, ``vehicle_attitude_setpoint`` → ``/vehicle/attitude_setpoint``,
``actuator_outputs`` → ``/vehicle/actuator_outputs``, at their own timestamps.

**Time base.** The law is stepped on a fixed grid at ``rate_hz`` (default 100 Hz, the daemon's
default loop rate) over the span where attitude, position and rates all exist. At each grid time
every topic contributes its latest sample at or before it (zero-order hold, causal — what a
controller running then would have had; no interpolation). A grid time at which any of the three
is older than ``gap_s`` is skipped (counted by topic) and the next step after skipped grid times
starts a new segment (a gap: reset, new hold). Conversions are those of :mod:`offboard.frames`,
as in the daemon's StateAssembler.

**Damage.** pyulog reads what it can; its ``file_corruption`` flag and an unknown message type
found by a walk of the message framing are problems (exit code 2); a partial message at the end
(truncation: PX4's logger was not stopped cleanly, or the copy was cut) is a warning (exit code 0,
2 with ``--strict``), the rule of the tlog reader. pyulog's own prints are captured and reported
as problems instead of being shown.
"""

from __future__ import annotations

import contextlib
import io
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

from offboard import frames
from offboard.control.types import Reference, VehicleState
from offboard.daemon.config import DaemonSettings
from offboard.recording.reader import LogError
from offboard.recording.writer import Recorder
from offboard.replay.openloop import OpenLoop

ULOG_MAGIC = b"ULog\x01\x12\x35"
ULOG_MSG_TYPES = frozenset(b"BFIMPQADLCOSR")
#: PX4 vehicle_status.nav_state names (``msg/VehicleStatus.msg``).
NAV_STATES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO.MISSION", 4: "AUTO.LOITER", 5: "AUTO.RTL",
              10: "ACRO", 12: "DESCEND", 13: "TERMINATION", 14: "OFFBOARD", 15: "STAB", 17: "AUTO.TAKEOFF",
              18: "AUTO.LAND", 19: "AUTO.FOLLOW_TARGET", 20: "AUTO.PRECLAND", 21: "ORBIT"}
ARMING_STATE_ARMED = 2
TOPICS = ["vehicle_attitude", "vehicle_local_position", "vehicle_angular_velocity", "vehicle_status",
          "vehicle_rates_setpoint", "vehicle_attitude_setpoint", "vehicle_local_position_setpoint",
          "trajectory_setpoint", "actuator_outputs"]


def check_framing(path: str | Path) -> tuple[list[str], list[str]]:
    """Walk the ULog message framing: (problems, warnings).

    An unknown message type is corruption (a problem); a partial message at the end means a
    truncated file (a warning, see the module docstring).
    """
    data = Path(path).read_bytes()
    i, n = 16, len(data)
    tail = "truncated — every complete message before it was used"
    while i + 3 <= n:
        size, kind = struct.unpack_from("<HB", data, i)
        if kind not in ULOG_MSG_TYPES:
            return [f"unknown message type {kind:#x} at byte {i} (corrupt): pyulog reads on from the next "
                    "sync marker, if the log has one after it"], []
        if i + 3 + size > n:
            return [], [f"partial message at byte {i} ({n - i} of {size + 3} bytes): {tail}"]
        i += 3 + size
    if i != n:
        return [], [f"{n - i} stray bytes at the end: {tail}"]
    return [], []


class _NoProgress(Exception):  # not a ValueError: pyulog catches those and reads on
    pass


class _ProgressReader(io.BufferedReader):
    """The file as pyulog reads it, stopping a parse that no longer moves forward: on an oversized
    message at the end of a corrupt file pyulog seeks back further than it read and loops forever
    (found by fuzzing, pyulog 1.3). Skipping a corrupt message legitimately re-reads up to 64 KiB
    byte by byte (two reads a byte), far below the limit."""

    MAX_READS_WITHOUT_PROGRESS = 200_000

    def __init__(self, raw: io.FileIO) -> None:
        super().__init__(raw)
        self._furthest = 0
        self._stalled = 0

    def read(self, size: int | None = -1) -> bytes:
        data = super().read(size)
        pos = self.tell()
        if pos > self._furthest:
            self._furthest, self._stalled = pos, 0
        else:
            self._stalled += 1
            if self._stalled > self.MAX_READS_WITHOUT_PROGRESS:
                raise _NoProgress(f"the parser stopped advancing at byte {pos} (corrupt message framing)")
        return data


def load_ulog(path: str | Path, topics: list[str] | None = None) -> tuple[Any, list[str], list[str]]:
    """(pyulog.ULog, problems, warnings); a file pyulog cannot open at all is a :class:`LogError`."""
    from pyulog import ULog

    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise LogError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if size == 0:
        raise LogError(f"{p}: empty file")
    with open(p, "rb") as fh:
        if fh.read(7) != ULOG_MAGIC:
            raise LogError(f"{p}: not a ULog file (bad magic)")
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed), _ProgressReader(io.FileIO(p)) as fh:
            ulog = ULog(fh, topics)
    except Exception as exc:
        raise LogError(f"{p}: pyulog cannot read it: {type(exc).__name__}: {exc}") from None
    problems, warnings = check_framing(p)
    if getattr(ulog, "file_corruption", False):
        problems.append("pyulog detected file corruption and skipped the damaged part")
    problems += [f"pyulog: {line.strip()}" for line in printed.getvalue().splitlines() if line.strip()]
    return ulog, problems, warnings


def scan_ulog(path: str | Path) -> dict[str, Any]:
    """What ``offboard info`` shows for a ULog: topics, counts, duration, system, messages."""
    ulog, problems, warnings = load_ulog(path)
    topics: dict[str, int] = {}
    t_lo, t_hi = math.inf, -math.inf
    for d in ulog.data_list:
        t = d.data["timestamp"]
        name = d.name if d.multi_id == 0 else f"{d.name}[{d.multi_id}]"
        topics[name] = len(t)
        if len(t):
            t_lo, t_hi = min(t_lo, float(t[0])), max(t_hi, float(t[-1]))
    info = dict(ulog.msg_info_dict)
    att = _dataset(ulog, "vehicle_attitude")
    state_span = (float(att["timestamp"][-1]) - float(att["timestamp"][0])) * 1e-6 if att is not None else 0.0
    span = (t_hi - t_lo) * 1e-6 if t_hi >= t_lo else 0.0
    return {"format": "ulog", "path": str(path), "size_bytes": Path(path).stat().st_size,
            "duration_s": (ulog.last_timestamp - ulog.start_timestamp) * 1e-6,
            "data_span_s": span, "attitude_span_s": state_span, "topics": dict(sorted(topics.items())),
            "system": {k: str(info[k]) for k in ("sys_name", "ver_hw", "ver_sw", "sys_uuid") if k in info},
            "logged_messages": [f"{m.timestamp * 1e-6:.3f} s {m.log_level_str()}: {m.message}"
                                for m in ulog.logged_messages][:50],
            "dropouts": len(ulog.dropouts), "dropout_ms": int(sum(d.duration for d in ulog.dropouts)),
            "problems": problems, "warnings": warnings,
            "damaged": bool(problems or warnings)}


def _dataset(ulog: Any, name: str) -> dict[str, np.ndarray] | None:
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0 and len(d.data["timestamp"]):
            return d.data
    return None


class _Held:
    """Zero-order hold of one topic: the latest sample at or before t."""

    def __init__(self, data: dict[str, np.ndarray], fields: list[str]) -> None:
        self.t = data["timestamp"].astype(np.int64)
        self.cols: list[list[float]] = [np.asarray(data[f], dtype=float).tolist() for f in fields]
        self.n = len(self.t)

    def index(self, grid_us: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.t, grid_us, side="right") - 1


def replay_ulog(path: str | Path, settings: DaemonSettings, recorder: Recorder | None, *, gap_s: float = 0.5,
                rate_hz: float = 100.0, clock: list[float] | None = None) -> dict[str, Any]:
    """Open-loop replay of a ULog (module docstring); returns the report (``replay.json``)."""
    ulog, problems, warnings = load_ulog(path, TOPICS)
    att = _dataset(ulog, "vehicle_attitude")
    pos = _dataset(ulog, "vehicle_local_position")
    if att is None:
        raise LogError(f"{path}: no vehicle_attitude in the log: nothing to replay"
                       + (f" ({'; '.join(problems)})" if problems else ""))
    if pos is None:
        raise LogError(f"{path}: no vehicle_local_position in the log: nothing to replay")
    rates = _dataset(ulog, "vehicle_angular_velocity")
    if rates is not None:
        h_rate = _Held(rates, ["xyz[0]", "xyz[1]", "xyz[2]"])
    elif "rollspeed" in att:
        h_rate = _Held(att, ["rollspeed", "pitchspeed", "yawspeed"])
    else:
        raise LogError(f"{path}: no body rates (vehicle_angular_velocity or vehicle_attitude.rollspeed)")
    h_att = _Held(att, ["q[0]", "q[1]", "q[2]", "q[3]"])
    h_pos = _Held(pos, ["x", "y", "z", "vx", "vy", "vz"])
    status = _dataset(ulog, "vehicle_status")
    h_status = _Held(status, ["nav_state", "arming_state"]) if status is not None else None
    sp_data = _dataset(ulog, "vehicle_local_position_setpoint") or _dataset(ulog, "trajectory_setpoint")
    h_sp = None
    if sp_data is not None and all(k in sp_data for k in ("x", "y", "z", "yaw")):
        h_sp = _Held(sp_data, ["x", "y", "z", "yaw"])

    loop = OpenLoop(settings, recorder, gap_s)
    now = clock if clock is not None else [0.0]
    vehicle_sp = _record_vehicle(ulog, recorder, now)

    t0 = max(int(h_att.t[0]), int(h_pos.t[0]), int(h_rate.t[0]))
    t1 = min(int(h_att.t[-1]), int(h_pos.t[-1]), int(h_rate.t[-1]))
    step_us = 1e6 / rate_hz
    grid = (t0 + np.arange(max(0, int((t1 - t0) // step_us) + 1)) * step_us).astype(np.int64) if t1 >= t0 \
        else np.zeros(0, dtype=np.int64)
    gap_us = gap_s * 1e6
    skipped_grid: dict[str, int] = {}
    idx = {name: h.index(grid) for name, h in (("vehicle_attitude", h_att), ("vehicle_local_position", h_pos),
                                                ("body rates", h_rate))}
    fresh = np.ones(len(grid), dtype=bool)
    for name, h in (("vehicle_attitude", h_att), ("vehicle_local_position", h_pos), ("body rates", h_rate)):
        age = grid - h.t[np.clip(idx[name], 0, h.n - 1)]
        stale = (idx[name] < 0) | (age > gap_us)
        skipped_grid[f"{name} older than {gap_s:g} s"] = int(stale.sum())
        fresh &= ~stale
    i_st = h_status.index(grid) if h_status is not None else None
    i_sp = h_sp.index(grid) if h_sp is not None else None
    xy_valid = pos.get("xy_valid")
    invalid_xy = 0
    qa, pa, ra = h_att.cols, h_pos.cols, h_rate.cols
    prev_k: int | None = None
    for k in np.nonzero(fresh)[0].tolist():
        gap_note = None
        if prev_k is not None and k != prev_k + 1:
            gap_note = f"data gap: {k - prev_k - 1} grid points without fresh samples"
        prev_k = k
        t_us = int(grid[k])
        t_s = t_us * 1e-6
        now[0] = t_s
        ia, ip, ir = idx["vehicle_attitude"][k], idx["vehicle_local_position"][k], idx["body rates"][k]
        q = (qa[0][ia], qa[1][ia], qa[2][ia], qa[3][ia])
        try:
            euler = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(frames.quat_normalize(q)))
        except ValueError:
            loop.stats.skipped["attitude quaternion not normalizable"] += 1
            continue
        rates_flu = frames.frd_to_flu((ra[0][ir], ra[1][ir], ra[2][ir]))
        p_enu = frames.ned_to_enu((pa[0][ip], pa[1][ip], pa[2][ip]))
        v_enu = frames.ned_to_enu((pa[3][ip], pa[4][ip], pa[5][ip]))
        if xy_valid is not None and not xy_valid[ip]:
            invalid_xy += 1
        st = VehicleState(pos_enu_m=p_enu, vel_enu_m_s=v_enu, euler_rad=euler,
                          euler_rate_rad_s=frames.body_rates_to_euler_rates(euler[0], euler[1], *rates_flu))
        segment: Any = "no vehicle_status"
        if i_st is not None and h_status is not None:
            j = i_st[k]
            if j >= 0:
                nav = int(h_status.cols[0][j])
                segment = (NAV_STATES.get(nav, f"nav_state {nav}"), int(h_status.cols[1][j]) == ARMING_STATE_ARMED)
        ref = None
        if i_sp is not None and h_sp is not None and i_sp[k] >= 0 and t_us - h_sp.t[i_sp[k]] <= gap_us:
            j = i_sp[k]
            x, y, z, yaw = (c[j] for c in h_sp.cols)
            if all(math.isfinite(v) for v in (x, y, z)):
                yaw_enu = frames.euler_ned_frd_to_enu_flu(0.0, 0.0, yaw)[2] if math.isfinite(yaw) else euler[2]
                ref = Reference(pos_enu_m=frames.ned_to_enu((x, y, z)), yaw_rad=yaw_enu)
        loop.step(t_s, st, segment, ref, gap=gap_note)
    s = loop.stats
    samples = sum(len(d.data["timestamp"]) for d in ulog.data_list)
    report: dict[str, Any] = {
        "format": "ulog", "log": str(path), "frames_read": samples,
        "frames_skipped": int(len(grid) - int(fresh.sum())),
        "states": s.states, "setpoints": s.setpoints, "max_abs_setpoint_diff": None, "compared_setpoints": 0,
        "duration_s": (t1 - t0) * 1e-6 if t1 >= t0 else 0.0,
        "file_duration_s": (ulog.last_timestamp - ulog.start_timestamp) * 1e-6,
        "rate_hz": rate_hz, "grid_points": len(grid),
        "skipped": {k: v for k, v in skipped_grid.items() if v},
        "topics_used": {name: len(d["timestamp"]) for name, d in (("vehicle_attitude", att),
                                                                  ("vehicle_local_position", pos)) if d is not None},
        "body_rates_from": "vehicle_angular_velocity" if rates is not None else "vehicle_attitude",
        "reference_from": ("position setpoint topic" if h_sp is not None else "hold segment start"),
        "position_xy_invalid_steps": invalid_xy, "vehicle_setpoints": vehicle_sp,
        "problems": problems, "warnings": warnings,
        "damaged": bool(problems or warnings), **s.as_dict(),
    }
    report["frames_skipped_meaning"] = "grid points without fresh attitude/position/rates"
    if s.states == 0:
        report["problems"].append("no time where attitude, position and rates all exist: nothing replayed")
    report["usable"] = s.states > 0
    return report


def _record_vehicle(ulog: Any, rec: Recorder | None, now: list[float]) -> int:
    """What the vehicle did, at its own timestamps; returns the number of rate setpoints."""
    rsp = _dataset(ulog, "vehicle_rates_setpoint")
    n = 0 if rsp is None else len(rsp["timestamp"])
    if rec is None:
        return n
    if rsp is not None:
        thrust = rsp.get("thrust_body[2]")
        for i, t in enumerate(rsp["timestamp"]):
            now[0] = float(t) * 1e-6
            tn = -float(thrust[i]) if thrust is not None else math.nan
            rec.setpoint(now[0], tn, (float(rsp["roll"][i]), float(rsp["pitch"][i]), float(rsp["yaw"][i])),
                         int(t // 1000), topic="/vehicle/setpoint")
    asp = _dataset(ulog, "vehicle_attitude_setpoint")
    if asp is not None and all(k in asp for k in ("roll_body", "pitch_body", "yaw_body")):
        for i, t in enumerate(asp["timestamp"]):
            now[0] = float(t) * 1e-6
            e = frames.euler_ned_frd_to_enu_flu(float(asp["roll_body"][i]), float(asp["pitch_body"][i]),
                                                float(asp["yaw_body"][i]))
            row = {"roll_des_enu_flu_rad": e[0], "pitch_des_enu_flu_rad": e[1], "yaw_des_enu_rad": e[2]}
            if "thrust_body[2]" in asp:
                row["thrust_norm"] = -float(asp["thrust_body[2]"][i])
            rec.series(now[0], "/vehicle/attitude_setpoint", row)
    act = _dataset(ulog, "actuator_outputs")
    if act is not None:
        cols = [c for c in (f"output[{k}]" for k in range(8)) if c in act]
        for i, t in enumerate(act["timestamp"]):
            now[0] = float(t) * 1e-6
            rec.series(now[0], "/vehicle/actuator_outputs", {c.replace("[", "_").rstrip("]"): float(act[c][i])
                                                             for c in cols})
    return n
