"""Synthetic logs with known content, for the tests and the replay benchmark.

* :func:`write_synthetic_tlog`: a ``.tlog`` of a hovering vehicle (system 1, PX4) with ATTITUDE and
  LOCAL_POSITION_NED at uneven rates, one telemetry gap, a mode change, a GCS (255, MAVLink 1
  heartbeats), a second vehicle (system 2) and a few frames before the vehicle's first HEARTBEAT;
  returns the counts the replay must report.
* :func:`record_synthetic_flight`: an MCAP recording made by the daemon's procedure (the contract
  in :mod:`offboard.replay.mcap_replay`): fake telemetry bytes → recorder + MavCodec +
  StateAssembler, a tick per loop period, the law stepped and its setpoint recorded.
"""

from __future__ import annotations

import math
import random
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v10 import ardupilotmega as mavlink1

from offboard import frames
from offboard.conf import to_plain
from offboard.control import make_controller, make_velocity_filter
from offboard.control.types import Reference
from offboard.daemon.config import DaemonSettings
from offboard.daemon.lawstep import law_inputs
from offboard.daemon.setpoint import IDLE, rate_setpoint
from offboard.daemon.state import StateAssembler
from offboard.mavlink.codec import MavCodec
from offboard.recording.writer import Recorder

PX4_OFFBOARD = 6 << 16
PX4_POSCTL = 3 << 16
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
ARMED = 128 | 1


def _truth(t: float) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float],
                              tuple[float, float, float]]:
    """NED position, NED velocity, FRD Euler (roll, pitch, yaw) and FRD body rates at time *t*."""
    pos = (1.0 + 0.3 * math.sin(0.5 * t), 2.0 + 0.2 * math.cos(0.4 * t), -3.0 - 0.1 * math.sin(0.3 * t))
    vel = (0.15 * math.cos(0.5 * t), -0.08 * math.sin(0.4 * t), -0.03 * math.cos(0.3 * t))
    eul = (0.05 * math.sin(1.1 * t), -0.04 * math.cos(0.9 * t), 0.3 + 0.1 * math.sin(0.2 * t))
    rates = (0.055 * math.cos(1.1 * t), 0.036 * math.sin(0.9 * t), 0.02 * math.cos(0.2 * t))
    return pos, vel, eul, rates


@dataclass
class TlogCounts:
    frames: int = 0
    vehicle_frames: int = 0
    gcs_frames: int = 0
    other_vehicle_frames: int = 0
    before_heartbeat: int = 0
    attitude: int = 0
    position: int = 0
    #: position updates with an attitude at most gap_s away: the states the replay must step.
    steppable: int = 0
    gaps: int = 0
    mode_changes: int = 0
    v1_frames: int = 0
    duration_s: float = 0.0
    t0_us: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def write_synthetic_tlog(path: str | Path, *, duration_s: float = 12.0, att_hz: float = 50.0, pos_hz: float = 20.0,
                         gap: tuple[float, float] = (5.0, 6.2), mode_change_s: float = 8.0, seed: int = 1,
                         t0_us: int = 1_700_000_000_000_000, with_setpoints: bool = False,
                         position_target: tuple[int, int, float, float, float, float] | None = None,
                         position_target_from_s: float = 2.0) -> TlogCounts:
    """Write the synthetic tlog (module docstring) to *path*; return what it contains. With
    *with_setpoints*, also the vehicle's ATTITUDE_TARGET (10 Hz) and an onboard computer's
    SET_ATTITUDE_TARGET (system 1, component 191, 20 Hz), as a tlog of a flight of ours has them.
    With *position_target* = (coordinate_frame, type_mask, x_m, y_m, z_m, yaw_rad) (NED), also the
    vehicle's POSITION_TARGET_LOCAL_NED at 10 Hz from *position_target_from_s* on."""
    rng = random.Random(seed)
    veh = MavCodec(1, 1)
    other = MavCodec(2, 1)
    gcs = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
    c = TlogCounts(t0_us=t0_us)
    events: list[tuple[float, int, bytes]] = []  # (vehicle time s, order, frame)
    order = 0

    def add(t: float, frame: bytes) -> None:
        nonlocal order
        events.append((t, order, frame))
        order += 1

    # Before the vehicle's first HEARTBEAT: two frames from the second vehicle (ATTITUDE) and none else.
    for k in range(2):
        add(-0.2 + 0.05 * k, other.encode(other.mav.attitude_encode(100 + k, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
        c.before_heartbeat += 1
    # Timestamps of attitude and position: uneven (jittered) and a gap with no telemetry at all.
    def times(hz: float) -> list[float]:
        out, t = [], 0.0
        while t < duration_s:
            if not gap[0] <= t < gap[1]:
                out.append(t)
            t += (1.0 / hz) * rng.uniform(0.6, 1.4)
        return out

    att_t, pos_t = times(att_hz), times(pos_hz)
    for t in att_t:
        _, _, e, r = _truth(t)
        add(t, veh.encode(veh.mav.attitude_encode(int(t * 1e3) + 1000, *e, *r)))
    for t in pos_t:
        p, v, _, _ = _truth(t)
        add(t, veh.encode(veh.mav.local_position_ned_encode(int(t * 1e3) + 1000, *p, *v)))
    # Vehicle heartbeats at 1 Hz (first at t = -0.1): OFFBOARD, then POSCTL from mode_change_s.
    t = -0.1
    while t < duration_s:
        mode = PX4_OFFBOARD if t < mode_change_s else PX4_POSCTL
        add(t, veh.encode(veh.mav.heartbeat_encode(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, ARMED, mode, 4, 3)))
        t += 1.0
    if with_setpoints:
        comp = MavCodec(1, 191)
        n_at = n_sat = 0
        t = 0.01
        while t < duration_s:
            if not gap[0] <= t < gap[1]:
                add(t, veh.encode(veh.mav.attitude_target_encode(int(t * 1e3) + 1000, 128, (1.0, 0.0, 0.0, 0.0),
                                                                 0.01, 0.02, 0.0, 0.5)))
                n_at += 1
            t += 0.1
        t = 0.015
        while t < duration_s:
            add(t, comp.encode(comp.mav.set_attitude_target_encode(int(t * 1e3) + 1000, 1, 1, 128,
                                                                   (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.45)))
            n_sat += 1
            t += 0.05
        c.extra.update(attitude_target=n_at, set_attitude_target=n_sat)
    if position_target is not None:
        frame, mask, x, y, z, yaw = position_target
        n_pt = 0
        t = position_target_from_s
        while t < duration_s:
            if not gap[0] <= t < gap[1]:
                add(t, veh.encode(veh.mav.position_target_local_ned_encode(
                    int(t * 1e3) + 1000, frame, mask, x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0)))
                n_pt += 1
            t += 0.1
        c.extra["position_target"] = n_pt
    # GCS heartbeats (MAVLink 1), and the second vehicle's attitude at 10 Hz.
    t = 0.05
    while t < duration_s:
        add(t, bytes(gcs.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(gcs)))
        c.gcs_frames += 1
        c.v1_frames += 1
        t += 1.0
    t = 0.02
    while t < duration_s:
        add(t, other.encode(other.mav.attitude_encode(int(t * 1e3) + 5000, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)))
        c.other_vehicle_frames += 1
        t += 0.1
    events.sort()
    data = bytearray()
    for t, _, frame in events:
        data += (t0_us + round((t + 0.2) * 1e6)).to_bytes(8, "big")
        data += frame
    Path(path).write_bytes(bytes(data))
    c.frames = len(events)
    c.attitude, c.position = len(att_t), len(pos_t)
    c.vehicle_frames = c.frames - c.gcs_frames - c.other_vehicle_frames - c.before_heartbeat
    c.gaps = 1
    c.mode_changes = 1
    c.duration_s = (events[-1][0] - events[0][0])
    # Which position updates the replay steps: attitude known and within 0.5 s.
    last_att: float | None = None
    merged = sorted([(t, 0) for t in att_t] + [(t, 1) for t in pos_t])
    for t, kind in merged:
        if kind == 0:
            last_att = t
        elif last_att is not None and abs(int(t * 1e3) - int(last_att * 1e3)) <= 500:
            c.steppable += 1
    return c


@dataclass
class FlightCounts:
    ticks: int = 0
    stepped: int = 0
    setpoints: int = 0
    chunks: int = 0
    frames: int = 0
    other_frames: int = 0


def record_synthetic_flight(path: str | Path, settings: DaemonSettings, *, ticks: int = 400, rate_hz: float = 100.0,
                            telemetry_hz: float | None = None, preroll_ticks: int = 20, seed: int = 3,
                            stream: bool = True) -> FlightCounts:
    """Record a flight by the daemon's procedure (see :mod:`offboard.replay.mcap_replay`).

    Telemetry (ATTITUDE every tick, LOCAL_POSITION_NED every tick at ``telemetry_hz`` = rate by
    default, HEARTBEAT at 1 Hz, and another system's ATTITUDE) is packed by a vehicle-side codec;
    with *stream* the bytes are cut at random points into chunks (a serial/TCP link: frames split
    across chunks), else one datagram per frame. The reference moves (a slow circle with its
    feed-forward), so every signal is exercised.
    """
    rng = random.Random(seed)
    veh = MavCodec(1, 1)
    other = MavCodec(7, 1)
    codec = MavCodec(1, 191)
    asm = StateAssembler()
    ctrl = make_controller(settings.controller, output="rates")
    vfilter = make_velocity_filter(settings.controller)
    lim = settings.controller.limits
    max_rates = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
    period = 1.0 / rate_hz
    tel_every = max(1, round(rate_hz / (telemetry_hz or rate_hz)))
    n = FlightCounts()
    target: int | None = None
    rx = 1000.0
    flying = False
    meta = {"autopilot": "px4", "target_system": "1", "synthetic": "record_synthetic_flight"}
    with Recorder(path, metadata=meta, config=to_plain(settings)) as rec:
        pending = b""
        for k in range(ticks):
            t = 10.0 + k * period
            frames_out = []
            if k % tel_every == 0:
                p, v, e, r = _truth(t)
                jitter = rng.randint(0, 3)
                frames_out.append(veh.encode(veh.mav.attitude_encode(int(t * 1e3) - jitter, *e, *r)))
                frames_out.append(veh.encode(veh.mav.local_position_ned_encode(int(t * 1e3) - 2 * jitter, *p, *v)))
            if k % int(rate_hz) == 0:
                frames_out.append(veh.encode(veh.mav.heartbeat_encode(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, ARMED,
                                                                      PX4_OFFBOARD, 4, 3)))
            if k % 7 == 0:
                frames_out.append(other.encode(other.mav.attitude_encode(int(t * 1e3), 0.2, 0.1, 0.0, 0.0, 0.0, 0.0)))
                n.other_frames += 1
            n.frames += len(frames_out)
            chunks: list[tuple[bytes, bool]] = []
            if stream:
                data = pending + b"".join(frames_out)
                cut = rng.randint(0, len(data)) if data else 0
                chunks = [(data[:cut], False)] if cut else []
                pending = data[cut:]
            else:
                chunks = [(f, True) for f in frames_out]
            for chunk, datagram in chunks:
                rx += rng.uniform(0.0001, 0.002)
                rec.inbound_frame(rx, chunk, datagram)
                n.chunks += 1
                for msg in codec.decode(chunk, datagram):
                    src = msg.get_srcSystem()
                    if target is None and msg.get_type() == "HEARTBEAT" and msg.autopilot != 8 and msg.type != 6:
                        target = src
                    if target is None or src == target:
                        asm.update(msg, rx)
            phase = "flying" if k >= preroll_ticks else "preroll"
            rec.tick(t, asm.state_time_s, phase)
            n.ticks += 1
            if phase == "flying" and not flying:
                ctrl.reset()  # as the daemon does at the switch into offboard: before the first step
                if vfilter is not None:
                    vfilter.reset()
                flying = True
            inputs = law_inputs(asm, t, settings.daemon.predict_latency, vfilter)  # as the daemon does
            sp = IDLE
            if phase == "flying" and inputs is not None:
                st = inputs.state
                tau = t - 10.0
                w = 0.3
                ref = Reference(pos_enu_m=(2.0 + math.cos(w * tau), 1.0 + math.sin(w * tau), 3.2),
                                yaw_rad=frames.euler_ned_frd_to_enu_flu(0.0, 0.0, 0.3)[2] + 0.1 * tau,
                                vel_enu_m_s=(-w * math.sin(w * tau), w * math.cos(w * tau), 0.0),
                                acc_enu_m_s2=(-w * w * math.cos(w * tau), -w * w * math.sin(w * tau), 0.0),
                                yaw_rate_rad_s=0.1)
                out = ctrl.step(inputs.t_law_s, st, ref, state_time_s=inputs.state_time_s)
                sp = rate_setpoint(out, max_rates)
                rec.state(inputs.t_law_s, st)
                rec.control(inputs.t_law_s, out, ref)
                n.stepped += 1
            rec.setpoint(t, sp.thrust_norm, sp.body_rates_frd_rad_s, round(t * 1e3))
            n.setpoints += 1
            rx += period
    return n


# -- a minimal ULog writer (format: https://docs.px4.io/main/en/dev_log/ulog_file_format.html) -------
_ULOG_TYPES = {"uint64_t": "Q", "float": "f", "uint8_t": "B", "bool": "?"}
ULOG_TOPICS: dict[str, list[tuple[str, str, int]]] = {
    "vehicle_attitude": [("uint64_t", "timestamp", 1), ("float", "q", 4)],
    "vehicle_local_position": [("uint64_t", "timestamp", 1), ("float", "x", 1), ("float", "y", 1), ("float", "z", 1),
                               ("float", "vx", 1), ("float", "vy", 1), ("float", "vz", 1), ("bool", "xy_valid", 1)],
    "vehicle_angular_velocity": [("uint64_t", "timestamp", 1), ("float", "xyz", 3)],
    "vehicle_status": [("uint64_t", "timestamp", 1), ("uint8_t", "nav_state", 1), ("uint8_t", "arming_state", 1)],
    "vehicle_rates_setpoint": [("uint64_t", "timestamp", 1), ("float", "roll", 1), ("float", "pitch", 1),
                               ("float", "yaw", 1), ("float", "thrust_body", 3)],
    "trajectory_setpoint": [("uint64_t", "timestamp", 1), ("float", "x", 1), ("float", "y", 1), ("float", "z", 1),
                            ("float", "yaw", 1)],
}


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


@dataclass
class UlogCounts:
    attitude: int = 0
    position: int = 0
    rates: int = 0
    rates_setpoint: int = 0
    status: int = 0
    trajectory_setpoint: int = 0
    duration_s: float = 0.0
    gap: tuple[float, float] = (0.0, 0.0)


def write_synthetic_ulog(path: str | Path, *, duration_s: float = 6.0, t0_s: float = 20.0,
                         gap: tuple[float, float] = (3.0, 3.8), with_attitude: bool = True,
                         trajectory_setpoint: tuple[float, float, float, float] | None = None,
                         trajectory_setpoint_from_s: float = 1.0) -> UlogCounts:
    """A small PX4 ULog of a hovering vehicle: attitude 200 Hz, local position 50 Hz, angular
    velocity 400 Hz, rates setpoint 100 Hz, vehicle_status at 1 Hz (POSCTL → OFFBOARD at half
    time), no data at all in *gap* (seconds from the start). With *trajectory_setpoint* =
    (x_m, y_m, z_m, yaw_rad) (NED; NaN = not controlled), also that topic at 10 Hz from
    *trajectory_setpoint_from_s* on."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", int(t0_s * 1e6)))
    out += _ulog_msg(b"B", bytes(40))
    info_key = b"char[3] sys_name"
    out += _ulog_msg(b"I", bytes([len(info_key)]) + info_key + b"PX4")
    topics = [t for t in ULOG_TOPICS if (with_attitude or t != "vehicle_attitude")
              and (trajectory_setpoint is not None or t != "trajectory_setpoint")]
    for name in topics:
        fmt = ";".join(f"{t}[{n}] {f}" if n > 1 else f"{t} {f}" for t, f, n in ULOG_TOPICS[name]) + ";"
        out += _ulog_msg(b"F", f"{name}:{fmt}".encode())
    for msg_id, name in enumerate(topics):
        out += _ulog_msg(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    packers = {name: struct.Struct("<" + "".join(_ULOG_TYPES[t] * n for t, _, n in ULOG_TOPICS[name]))
               for name in topics}
    ids = {name: i for i, name in enumerate(topics)}
    c = UlogCounts(duration_s=duration_s, gap=gap)
    rows: list[tuple[int, str, tuple[Any, ...]]] = []

    def series(name: str, hz: float, row: Any, t_from: float = 0.0) -> int:
        n, k = 0, 0
        while k / hz < duration_s:
            t = k / hz
            k += 1
            if gap[0] <= t < gap[1] or t < t_from:
                continue
            rows.append((int((t0_s + t) * 1e6), name, row(t)))
            n += 1
        return n

    def q_of(t: float) -> tuple[float, ...]:
        _, _, e, _ = _truth(t)
        return frames.quat_from_euler(*e)

    if with_attitude:
        c.attitude = series("vehicle_attitude", 200.0, q_of)
    c.position = series("vehicle_local_position", 50.0, lambda t: (*_truth(t)[0], *_truth(t)[1], True))
    c.rates = series("vehicle_angular_velocity", 400.0, lambda t: _truth(t)[3])
    c.rates_setpoint = series("vehicle_rates_setpoint", 100.0, lambda t: (0.01, -0.02, 0.0, 0.0, 0.0, -0.55))
    c.status = series("vehicle_status", 1.0, lambda t: (2 if t < duration_s / 2 else 14, 2))
    if trajectory_setpoint is not None:
        c.trajectory_setpoint = series("trajectory_setpoint", 10.0, lambda t: trajectory_setpoint,
                                       t_from=trajectory_setpoint_from_s)
    rows.sort(key=lambda r: r[0])
    for ts, name, row in rows:
        out += _ulog_msg(b"D", struct.pack("<H", ids[name]) + packers[name].pack(ts, *row))
    Path(path).write_bytes(bytes(out))
    return c
