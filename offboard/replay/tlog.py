"""MAVLink telemetry logs (``.tlog``): framing, scanning, and the open-loop replay.

Format (QGroundControl, MAVProxy): each MAVLink 1 or 2 frame is preceded by an 8-byte big-endian
timestamp, µs since the Unix epoch. Frames are cut by their own length field and decoded one by
one with :class:`~offboard.mavlink.codec.MavCodec` (bad CRC, unknown id: counted, skipped). When
the framing is lost (no MAVLink magic where a frame must start, or a timestamp more than a day
away from the previous one) the reader searches forward for the next plausible frame and reports
the bytes it skipped (``resync``); a partial frame at the end is reported as a truncated tail.

Replay, on top of :mod:`offboard.replay.openloop`:

* **Which system.** The vehicle is the first autopilot HEARTBEAT (autopilot ≠ INVALID, type ≠
  GCS), or ``sysid``; like the daemon, every message whose source system is not the vehicle's is
  skipped and counted per system (GCS 255, a SiK radio, a second vehicle...). Messages before the
  vehicle's first HEARTBEAT are skipped too (we do not know yet whose they are).
* **State.** The vehicle's messages go through :class:`offboard.daemon.state.StateAssembler`
  (ATTITUDE / ATTITUDE_QUATERNION, LOCAL_POSITION_NED / ODOMETRY, HEARTBEAT for mode and arming).
* **When to step.** On every position update once an attitude is known, at the position sample's
  vehicle time (``time_boot_ms``): the observer differentiates velocity, which changes only there.
  A position whose attitude sample is more than ``gap_s`` away is skipped (``attitude stale``).
* **Reference.** The vehicle's own POSITION_TARGET_LOCAL_NED when one came in within ``gap_s``
  (position and yaw fields it does not ignore), else hold the segment's first position and yaw.
* **Beside it.** What the vehicle did: its body rates (``/vehicle/rates``, FRD), its ATTITUDE_TARGET
  if logged (``/vehicle/setpoint``), SERVO_OUTPUT_RAW (``/vehicle/servo_output``); mode changes and
  STATUSTEXT as events. A SET_ATTITUDE_TARGET addressed to the vehicle (our daemon's, if the log
  has it) is what ``max_abs_setpoint_diff`` compares with (the most recent one); none → null.
"""

from __future__ import annotations

import collections
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from offboard import frames
from offboard.control.types import Reference
from offboard.daemon.autopilot import kind_from_heartbeat
from offboard.daemon.config import DaemonSettings
from offboard.daemon.setpoint import ATTITUDE_IGNORE, RateSetpoint
from offboard.daemon.state import StateAssembler
from offboard.mavlink.codec import MavCodec
from offboard.recording.reader import LogError
from offboard.recording.writer import Recorder
from offboard.replay.openloop import OpenLoop

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
MIN_FRAME = 8  # MAVLink 1 with an empty payload
DAY_US = 86_400 * 1_000_000
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_TYPES = {1: "fixed wing", 2: "quadrotor", 3: "coaxial", 4: "helicopter", 6: "GCS", 13: "hexarotor",
             14: "octorotor", 15: "tricopter", 18: "onboard controller", 26: "gimbal", 27: "ADS-B"}


@dataclass
class FrameStats:
    frames: int = 0
    bytes: int = 0
    resyncs: int = 0
    resync_bytes: int = 0
    truncated_tail_bytes: int = 0
    first_us: int | None = None
    last_us: int | None = None

    @property
    def damaged(self) -> bool:
        return self.resyncs > 0 or self.truncated_tail_bytes > 0

    def problems(self) -> list[str]:
        """Damage that makes the exit code 2: lost framing inside the log."""
        if self.resyncs:
            return [f"framing lost {self.resyncs} time(s): {self.resync_bytes} bytes skipped (corrupt)"]
        return []

    def warnings(self) -> list[str]:
        """A partial frame at the very end: reported, exit code 0 (2 with ``--strict``).

        A tlog has no end marker and its recorders (QGroundControl, MAVProxy) write it through a
        buffer, so a log whose recorder was not closed cleanly (power off, kill) ends inside a frame;
        the bundled real ArduCopter log does. That cannot be told apart from a truncated copy, so it
        is a warning, not a failure; every complete frame before it is used either way.
        """
        if self.truncated_tail_bytes:
            return [f"partial frame at the end ({self.truncated_tail_bytes} bytes): truncated — the recorder "
                    "stopped mid-write or the file was cut; every complete frame before it was used"]
        return []


def _frame_len(data: bytes, j: int) -> int:
    """Length of the MAVLink frame starting at *j* (magic checked by the caller)."""
    if data[j] == MAGIC_V1:
        return data[j + 1] + 8
    return data[j + 1] + 12 + (13 if data[j + 2] & 0x01 else 0)


def read_tlog(path: str | Path) -> bytes:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise LogError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if not data:
        raise LogError(f"{p}: empty file")
    return data


def iter_frames(data: bytes, stats: FrameStats) -> Iterator[tuple[int, bytes]]:
    """(timestamp µs, frame bytes) for each frame; framing problems are counted in *stats*."""
    n = len(data)
    i = 0
    prev: int | None = None

    def plausible(j: int) -> bool:
        if j + 8 + MIN_FRAME > n or data[j + 8] not in (MAGIC_V1, MAGIC_V2):
            return False
        if prev is not None:
            ts = int.from_bytes(data[j:j + 8], "big")
            return abs(ts - prev) <= DAY_US
        return True

    while i < n:
        if n - i < 8 + MIN_FRAME:
            stats.truncated_tail_bytes += n - i
            return
        if not plausible(i):
            # Lost the framing: find the next frame start that is followed by another (or the end).
            j = i + 1
            found = -1
            while j + 8 < n:
                a, b = data.find(b"\xfe", j + 8), data.find(b"\xfd", j + 8)
                cands = [c for c in (a, b) if c >= 0]
                if not cands:
                    break
                j = min(cands) - 8
                if plausible(j):
                    end = j + 8 + _frame_len(data, j + 8)
                    if end == n or (end <= n and plausible(end)):
                        found = j
                        break
                j += 1
            if found < 0:
                stats.resyncs += 1
                stats.resync_bytes += n - i
                return
            stats.resyncs += 1
            stats.resync_bytes += found - i
            i = found
            continue
        length = _frame_len(data, i + 8)
        if i + 8 + length > n:
            stats.truncated_tail_bytes += n - i
            return
        ts = int.from_bytes(data[i:i + 8], "big")
        prev = ts
        if stats.first_us is None:
            stats.first_us = ts
        stats.last_us = ts
        stats.frames += 1
        stats.bytes += length
        yield ts, data[i + 8:i + 8 + length]
        i += 8 + length


def _is_autopilot_heartbeat(m: Any) -> bool:
    return m.get_type() == "HEARTBEAT" and m.autopilot != MAV_AUTOPILOT_INVALID and m.type != MAV_TYPE_GCS


@dataclass
class SystemInfo:
    messages: int = 0
    components: set[int] = field(default_factory=set)
    heartbeat: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"messages": self.messages, "components": sorted(self.components), "heartbeat": self.heartbeat}


def _describe_heartbeat(m: Any) -> str:
    kind = kind_from_heartbeat(int(m.autopilot)) or f"autopilot {m.autopilot}"
    return f"{MAV_TYPES.get(int(m.type), f'type {m.type}')}, {kind}"


def scan_tlog(path: str | Path) -> dict[str, Any]:
    """What ``offboard info`` shows for a tlog: frames, message types, systems, duration."""
    data = read_tlog(path)
    stats = FrameStats()
    codec = MavCodec(255, 0)
    types: collections.Counter[str] = collections.Counter()
    systems: dict[int, SystemInfo] = collections.defaultdict(SystemInfo)
    for _, frame in iter_frames(data, stats):
        for m in codec.decode(frame, datagram=True):
            types[m.get_type()] += 1
            si = systems[m.get_srcSystem()]
            si.messages += 1
            si.components.add(m.get_srcComponent())
            if m.get_type() == "HEARTBEAT" and not si.heartbeat:
                si.heartbeat = _describe_heartbeat(m)
    duration = (stats.last_us - stats.first_us) * 1e-6 if stats.first_us is not None else 0.0
    return {"format": "tlog", "path": str(path), "size_bytes": len(data), "frames": stats.frames,
            "frames_bad": codec.stats.frames_bad, "bad_reasons": dict(codec.stats.bad_reasons),
            "frames_unknown_id": codec.stats.frames_unknown, "unknown_ids": dict(codec.stats.unknown_ids),
            "duration_s": duration, "start_unix_s": stats.first_us * 1e-6 if stats.first_us else None,
            "message_types": dict(types.most_common()),
            "systems": {str(k): v.as_dict() for k, v in sorted(systems.items())},
            "problems": stats.problems(), "warnings": stats.warnings(),
            "damaged": stats.damaged}


def _position_target(m: Any) -> tuple[Reference | None, bool]:
    """A hold-free reference from POSITION_TARGET_LOCAL_NED (frame LOCAL_NED, position not ignored)."""
    if m.coordinate_frame != 1 or m.type_mask & 0b111:
        return None, False
    if not all(math.isfinite(v) for v in (m.x, m.y, m.z)):
        return None, False
    pos = frames.ned_to_enu((m.x, m.y, m.z))
    vel = (0.0, 0.0, 0.0)
    if not m.type_mask & 0b111000 and all(math.isfinite(v) for v in (m.vx, m.vy, m.vz)):
        vel = frames.ned_to_enu((m.vx, m.vy, m.vz))
    has_yaw = not m.type_mask & (1 << 10) and math.isfinite(m.yaw)
    yaw = frames.euler_ned_frd_to_enu_flu(0.0, 0.0, m.yaw)[2] if has_yaw else math.nan
    return Reference(pos_enu_m=pos, yaw_rad=yaw, vel_enu_m_s=vel), has_yaw


def replay_tlog(path: str | Path, settings: DaemonSettings, recorder: Recorder | None, *, gap_s: float = 0.5,
                sysid: int | None = None, clock: list[float] | None = None) -> dict[str, Any]:
    """Open-loop replay of a tlog (module docstring); returns the report (``replay.json``)."""
    data = read_tlog(path)
    stats = FrameStats()
    codec = MavCodec(255, 0)
    asm = StateAssembler()
    loop = OpenLoop(settings, recorder, gap_s)
    skipped: collections.Counter[str] = collections.Counter()
    systems: dict[int, SystemInfo] = collections.defaultdict(SystemInfo)
    used: collections.Counter[str] = collections.Counter()
    target = sysid
    pos_target: tuple[float, Reference, bool] | None = None
    ours: tuple[float, RateSetpoint] | None = None
    vehicle_sp = 0
    last_mode: tuple[str, bool] | None = None
    frames_read = 0
    now = clock if clock is not None else [0.0]
    for ts_us, frame in iter_frames(data, stats):
        frames_read += 1
        now[0] = ts_us * 1e-6
        bad_before = dict(codec.stats.bad_reasons)
        unknown_before = codec.stats.frames_unknown
        msgs = codec.decode(frame, datagram=True)
        if not msgs:
            for reason, count in codec.stats.bad_reasons.items():
                if count != bad_before.get(reason, 0):
                    skipped[f"bad frame: {reason}"] += count - bad_before.get(reason, 0)
            if codec.stats.frames_unknown != unknown_before:
                skipped["unknown message id"] += codec.stats.frames_unknown - unknown_before
            continue
        for m in msgs:
            src = m.get_srcSystem()
            kind = m.get_type()
            si = systems[src]
            si.messages += 1
            si.components.add(m.get_srcComponent())
            if kind == "HEARTBEAT" and not si.heartbeat:
                si.heartbeat = _describe_heartbeat(m)
            if target is None and _is_autopilot_heartbeat(m):
                target = src
                ak = kind_from_heartbeat(int(m.autopilot))
                asm.kind = ak or "ardupilot"
                if recorder is not None:
                    vt0 = asm.vehicle_time_s
                    recorder.event(vt0 if math.isfinite(vt0) else 0.0, "vehicle", f"system {src}: {si.heartbeat}")
            if kind == "SET_ATTITUDE_TARGET" and target is not None and m.target_system == target \
                    and m.type_mask & ATTITUDE_IGNORE:
                ours = (now[0], RateSetpoint(float(m.thrust), (m.body_roll_rate, m.body_pitch_rate,
                                                               m.body_yaw_rate)))
            if target is None:
                skipped["before the vehicle's first HEARTBEAT"] += 1
                continue
            if src != target:
                label = "GCS" if "GCS" in si.heartbeat else (si.heartbeat or "no HEARTBEAT")
                skipped[f"other system {src} ({label})"] += 1
                continue
            what = asm.update(m, now[0])
            used[kind] += 1
            vt = asm.vehicle_time_s
            if what == "heartbeat":
                mode = (asm.mode, asm.armed)
                if mode != last_mode and recorder is not None:
                    recorder.event(vt if math.isfinite(vt) else 0.0, "mode",
                                   f"{asm.mode}{' (armed)' if asm.armed else ' (disarmed)'}")
                last_mode = mode
            elif what == "attitude" and recorder is not None and kind == "ATTITUDE":
                recorder.series(m.time_boot_ms * 1e-3, "/vehicle/rates",
                                {"p_frd_rad_s": m.rollspeed, "q_frd_rad_s": m.pitchspeed, "r_frd_rad_s": m.yawspeed})
            elif what == "position":
                st = asm.state()
                if st is None:
                    loop.stats.skipped["position before any attitude"] += 1
                    continue
                t = asm.position.vehicle_time_s
                if abs(t - asm.attitude.vehicle_time_s) > gap_s:
                    loop.stats.skipped["attitude stale"] += 1
                    continue
                ref = None
                if pos_target is not None and abs(t - pos_target[0]) <= gap_s:
                    ref = pos_target[1]
                    if not pos_target[2]:
                        ref = Reference(pos_enu_m=ref.pos_enu_m, yaw_rad=st.euler_rad[2], vel_enu_m_s=ref.vel_enu_m_s)
                cmp = ours[1] if ours is not None and now[0] - ours[0] <= gap_s else None
                loop.step(t, st, (asm.mode, asm.armed), ref, cmp)
            elif kind == "POSITION_TARGET_LOCAL_NED":
                r, has_yaw = _position_target(m)
                if r is not None:
                    pos_target = (m.time_boot_ms * 1e-3, r, has_yaw)
            elif kind == "ATTITUDE_TARGET" and recorder is not None:
                vehicle_sp += 1
                recorder.setpoint(m.time_boot_ms * 1e-3, float(m.thrust),
                                  (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), int(m.time_boot_ms),
                                  topic="/vehicle/setpoint")
            elif kind == "SERVO_OUTPUT_RAW" and recorder is not None:
                recorder.series(m.time_usec * 1e-6, "/vehicle/servo_output",
                                {f"servo{k}_raw_us": getattr(m, f"servo{k}_raw") for k in range(1, 9)})
            elif kind == "STATUSTEXT" and recorder is not None:
                text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
                recorder.event(vt if math.isfinite(vt) else 0.0, "statustext", text.rstrip("\x00"))
    s = loop.stats
    for k, v in asm.stats.non_finite.items():
        skipped[f"non-finite {k}"] += v
    if asm.stats.stale_order:
        skipped["older than the sample held (reordered)"] += asm.stats.stale_order
    frames_skipped = sum(skipped.values())
    duration = (stats.last_us - stats.first_us) * 1e-6 if stats.first_us is not None else 0.0
    report: dict[str, Any] = {
        "format": "tlog", "log": str(path), "frames_read": frames_read, "frames_skipped": frames_skipped,
        "states": s.states, "setpoints": s.setpoints,
        "max_abs_setpoint_diff": s.max_abs_diff, "compared_setpoints": s.compared,
        "duration_s": duration, "flight_time_used_s": (s.t_last - s.t_first) if s.t_first is not None else 0.0,
        "vehicle_system": target, "autopilot": asm.kind if target is not None else None,
        "skipped": dict(skipped.most_common()), "messages_used": dict(used.most_common()),
        "systems": {str(k): v.as_dict() for k, v in sorted(systems.items())},
        "vehicle_setpoints": vehicle_sp, "reboots": asm.reboots,
        "problems": stats.problems(), "warnings": stats.warnings(), "damaged": stats.damaged,
        **s.as_dict(),
    }
    if target is None:
        report["problems"].append("no autopilot HEARTBEAT in the log: no vehicle to replay")
    elif "ATTITUDE" not in used and "ATTITUDE_QUATERNION" not in used:
        report["problems"].append("the vehicle's messages have no attitude (ATTITUDE / ATTITUDE_QUATERNION)")
    elif s.states == 0:
        report["problems"].append("no state with both attitude and position: nothing to replay")
    report["usable"] = s.states > 0
    return report


def looks_like_tlog(path: str | Path) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(9)
    except OSError:
        return False
    return (len(head) == 9 and head[8] in (MAGIC_V1, MAGIC_V2)) or os.fspath(path).endswith(".tlog")
