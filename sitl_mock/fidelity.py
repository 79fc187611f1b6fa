"""Fidelity of the mock against real SITL flights: named observables, real vs mock, with tolerances.

``sitl-mock fidelity [--recordings DIR]`` (default ``../shared/sitl``) reads the recordings of the
daemon flying a real PX4 SIH SITL and a real ArduCopter SITL (MCAP: every MAVLink frame in and out)
and compares each with the mock flying the same vehicle (``config/mock/<personality>.yaml``'s vehicle),
in lockstep simulated time, on named observables; it prints one table row per observable and
recording (observable, real, mock, tolerance, pass) and exits 1 if any row fails. Why each
tolerance is what it is: docs/mock-fidelity.md.

Observables (per recording unless noted):

``hover_thrust``
    mean normalized thrust the daemon sent over the recording's hover window (a steady height:
    |v_z| < 0.3 m/s for its central part), hover recordings only, vs the thrust the mock's own Hold
    commands to hold its vehicle (:func:`mock_hover_thrust`).
``rate_lag_<axis>_ms``
    the body-rate response: τ + delay of a first-order-plus-delay ARX model ω[k+1] = a ω[k] + b ω_sp[k − d]
    fitted (least squares, 10 ms grid) to the recorded body-rate setpoints and the vehicle's rates
    (PX4: SIH's truth from the ULog beside the MCAP; ArduPilot: ATTITUDE) over 8 s of hover, vs the
    same fit to the mock flying the recorded setpoints open loop from the recorded initial state.
``est_<position|velocity|attitude>_<std|mean|corr_time>``
    estimate − truth (PX4: the ULog's EKF2 output vs SIH truth, the README's 40 s hover windows;
    ArduPilot: DataFlash XKF1 / ATT vs SIM2 / SIM, 12 s before each take-off flight's LAND), per axis,
    with the estimator's own :func:`~sitl_mock.estimator.error_statistics`, vs the same statistic
    of the mock's estimator measured the same way over :data:`EST_SEEDS` seeds.
``telemetry_<MSG>_hz``, ``messages_missing_beyond_documented``, ``messages_extra``
    what the vehicle streams while flying (median over the recordings; ids, so frames outside the
    daemon's dialect count), vs the mock on a fresh link after the daemon's SET_MESSAGE_INTERVAL
    requests; messages only one side streams.
``heartbeat_after_land_disarm`` (PX4)
    HEARTBEAT custom_mode, base_mode and system_status after NAV_LAND and the landing disarm.
``climb_2s_at_0.75_m``, ``mavsdk_climb_m``, ``mavsdk_turn_deg`` (PX4; the spec's figures)
    open-loop thrust / rate sequences from the ground on the mock's physics.

Rows listed in :data:`KNOWN_DEVIATIONS` are reported as known (they do not fail the check; one that
comes within tolerance does, so the list is kept true).
"""

from __future__ import annotations

import base64
import itertools
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.frames import euler_from_quat, quat_from_euler
from offboard.mavlink.codec import MavCodec, split_frames, x25crc
from offboard.recording.reader import McapRecording
from sitl_mock.ac_attitude import BodyRateInput
from sitl_mock.ardupilot import body_rate_input
from sitl_mock.config import MockConfig, load_mock_config
from sitl_mock.estimator import Estimator, error_statistics
from sitl_mock.guidance import Guidance
from sitl_mock.multirotor import Multirotor, MultirotorState

MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_HEARTBEAT = 0
MAV_CMD_NAV_LAND = 21
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_AUTOPILOT_PX4 = 12
Vec3 = tuple[float, float, float]


@dataclass
class FlightRecord:
    """What one recording holds that the observables need (times: the vehicle's boot clock, s)."""

    path: Path
    autopilot: str  #: "px4" or "ardupilot" (from the HEARTBEAT)
    #: (t_s, p, q, r FRD rad/s, thrust 0..1) of every setpoint the daemon sent.
    setpoints: np.ndarray
    #: (t_s, roll, pitch, yaw rad, p, q, r rad/s) of every ATTITUDE the vehicle sent.
    attitude: np.ndarray
    #: (t_s, x, y, z m NED, vx, vy, vz m/s) of every LOCAL_POSITION_NED.
    position: np.ndarray
    #: (t_s, custom_mode, base_mode, system_status) of every HEARTBEAT.
    heartbeats: list[tuple[float, int, int, int]]
    #: Receive times of the frames of every message id (decodable or not), s.
    times: dict[int, list[float]]
    #: (t_s, kind, text) of the daemon's events (mode changes, mission segments …).
    events: list[tuple[float, str, str]] = field(default_factory=list)

    def hold_window(self, after_s: float = 6.0, length_s: float = 40.0) -> tuple[float, float] | None:
        """The 40 s window starting 6 s after the first mission hover segment was reached — the
        windows of the estimator figures in ../shared/sitl/README.md (30-70 s, 155-195 s) — or None
        if the first segment holds less than 20 s (a figure-eight's short first hover)."""
        reached = [t for t, kind, text in self.events if kind == "mission" and text.startswith("segment 0 reached")]
        done = [t for t, kind, text in self.events if kind == "mission" and text.startswith("segment 0 done")]
        if not reached or not done or done[0] - reached[0] < 20.0:
            return None
        return reached[0] + after_s, reached[0] + after_s + length_s

    def rate_hz(self, msg_id: int, t0: float, t1: float) -> float:
        """Rate of *msg_id* over [t0, t1): (frames − 1) / (last − first), 0 with fewer than 2 frames."""
        return stream_rate_hz(self.times.get(msg_id, []), t0, t1)


def stream_rate_hz(times: Sequence[float], t0: float, t1: float) -> float:
    """(n − 1) / (last − first) of the *times* in [t0, t1): the rate from the intervals, which a
    window's edges do not bias (a 0.33 Hz stream counted in a 16 s window would be ±6 % off)."""
    i, j = int(np.searchsorted(times, t0)), int(np.searchsorted(times, t1))
    if j - i < 2 or times[j - 1] <= times[i]:
        return 0.0
    return (j - i - 1) / (times[j - 1] - times[i])


#: The three messages the observables decode: id → (payload layout, CRC_EXTRA) — pymavlink's.
_DECODED = {MSG_ATTITUDE: (struct.Struct("<Iffffff"), mavlink.MAVLink_attitude_message.crc_extra),
            MSG_LOCAL_POSITION_NED: (struct.Struct("<Iffffff"), mavlink.MAVLink_local_position_ned_message.crc_extra),
            MSG_HEARTBEAT: (struct.Struct("<IBBBBB"), mavlink.MAVLink_heartbeat_message.crc_extra)}


def load_flight(path: str | Path) -> FlightRecord:
    """Read a daemon recording (``offboard run`` / ``offboard hil run`` MCAP): the frames received
    (every id's times; ATTITUDE, LOCAL_POSITION_NED and HEARTBEAT unpacked straight from their
    checked MAVLink 2 frames — the rest is not needed), the setpoints sent and the events."""
    rec = McapRecording(path)
    sp: list[tuple[float, ...]] = []
    att: list[tuple[float, ...]] = []
    pos: list[tuple[float, ...]] = []
    hbs: list[tuple[float, int, int, int]] = []
    times: dict[int, list[float]] = {}
    autopilot = "px4"
    events: list[tuple[float, str, str]] = []
    for m in rec.messages(["/mavlink/in", "/setpoint", "/events"]):
        d = m.data
        if m.topic == "/events":
            events.append((float(d.get("t_s", m.log_time_ns * 1e-9)), str(d.get("kind", "")), str(d.get("text", ""))))
            continue
        if m.topic == "/setpoint":
            r = d["body_rates_frd_rad_s"]
            sp.append((d["t_s"], r["p"], r["q"], r["r"], d["thrust_norm"]))
            continue
        t = d["t_rx_s"]
        for frame in split_frames(base64.b64decode(d["data"])) or []:
            if frame[0] == 0xFD and len(frame) >= 12:
                mid, n = frame[7] | frame[8] << 8 | frame[9] << 16, frame[1]
            elif frame[0] == 0xFE and len(frame) >= 8:
                times.setdefault(frame[5], []).append(t)
                continue
            else:
                continue
            times.setdefault(mid, []).append(t)
            layout = _DECODED.get(mid)
            if layout is None or x25crc(frame[1:10 + n], layout[1]) != frame[10 + n] | frame[11 + n] << 8:
                continue
            body = frame[10:10 + n]
            v = layout[0].unpack(body + bytes(layout[0].size - len(body)))  # MAVLink 2 trims trailing zeros
            if mid == MSG_ATTITUDE:
                att.append((v[0] * 1e-3, *v[1:]))
            elif mid == MSG_LOCAL_POSITION_NED:
                pos.append((v[0] * 1e-3, *v[1:]))
            elif frame[6] == 1:  # HEARTBEAT of the autopilot component
                hbs.append((t, v[0], v[3], v[4]))
                autopilot = "px4" if v[2] == MAV_AUTOPILOT_PX4 else "ardupilot"
    return FlightRecord(Path(path), autopilot, np.array(sp), np.array(att), np.array(pos), hbs, times, events)


# ------------------------------------------------------------------------------------------ rate loop
@dataclass(frozen=True)
class RateFit:
    """First-order-plus-delay fit of a body-rate response: ω[k+1] = a ω[k] + b ω_sp[k − d]."""

    tau_s: float  #: time constant −dt / ln a
    gain: float  #: b / (1 − a)
    delay_s: float
    r2: float  #: fraction of the response's variance the fit explains


def fit_rate_response(t_meas: np.ndarray, w: np.ndarray, t_sp: np.ndarray, w_sp: np.ndarray,
                      t0: float, t1: float, dt: float = 0.01, max_delay_s: float = 0.15) -> RateFit:
    """Least-squares ARX fit on a uniform *dt* grid over [t0, t1): the measured rate linearly
    interpolated, the setpoint held (zero-order) from its send times; the delay that explains most."""
    grid = np.arange(t0, t1, dt)
    wg = np.interp(grid, t_meas, w)
    idx = np.clip(np.searchsorted(t_sp, grid, side="right") - 1, 0, len(t_sp) - 1)
    sg = w_sp[idx]
    best: RateFit | None = None
    for d in range(round(max_delay_s / dt) + 1):
        y = wg[d + 1:]
        x = np.column_stack([wg[d:-1], sg[:len(sg) - d - 1]])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        a, b = float(coef[0]), float(coef[1])
        var = float(y.var())
        r2 = 1.0 - float((y - x @ coef).var()) / var if var > 0 else 0.0
        if best is None or r2 > best.r2:
            tau = -dt / math.log(a) if 0.0 < a < 1.0 else math.inf
            best = RateFit(tau, b / (1.0 - a) if a != 1.0 else math.inf, d * dt, r2)
    assert best is not None
    return best


def hover_window(flight: FlightRecord, min_s: float = 8.0) -> tuple[float, float]:
    """The longest stretch of the armed flight at a steady height (|v_z| < 0.3 m/s, thrust > 0.1),
    its first and last 2 s dropped; ValueError if none lasts *min_s*."""
    pos, sp = flight.position, flight.setpoints
    if len(pos) < 10 or len(sp) < 10:
        raise ValueError(f"{flight.path.name}: no position or setpoints recorded")
    thrust = np.interp(pos[:, 0], sp[:, 0], sp[:, 4])
    steady = (np.abs(pos[:, 6]) < 0.3) & (thrust > 0.1) & (pos[:, 0] >= sp[0, 0]) & (pos[:, 0] <= sp[-1, 0])
    best = (0.0, 0.0)
    start = None
    for i, ok in enumerate(np.append(steady, False)):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            t0, t1 = pos[start, 0], pos[i - 1, 0]
            if t1 - t0 > best[1] - best[0]:
                best = (t0, t1)
            start = None
    t0, t1 = best[0] + 2.0, best[1] - 2.0
    if t1 - t0 < min_s:
        raise ValueError(f"{flight.path.name}: no steady hover of {min_s} s")
    return t0, t1


def replay_rates(flight: FlightRecord, plant: Any, t0: float, t1: float, dt_s: float = 0.001,
                 rate_input: BodyRateInput | None = None, setpoints: np.ndarray | None = None) -> np.ndarray:
    """Fly the recorded setpoints in [t0, t1) open loop on the mock's physics for *plant*, from the
    recorded attitude, rates and velocity at t0 (rotors at hover speed); returns (t, p, q, r) of
    the gyro the autopilot reports (:attr:`Multirotor.gyro_frd_rad_s`) at the recorded ATTITUDE times.

    *rate_input*: the autopilot's own stage between the body-rate setpoint and its rate loop —
    ArduCopter's (:func:`sitl_mock.ardupilot.body_rate_input`: the command integrated into an
    attitude target flown with ATC_ANG_*_P, on the true attitude); None: the setpoint goes straight
    to the rate loop (PX4). *setpoints* (t, p, q, r, thrust) replace the recorded ones: what the
    vehicle received, on its clock (ArduPilot's GUIA log, :func:`ardupilot_guided_targets`)."""
    att, pos = flight.attitude, flight.position
    sp = flight.setpoints if setpoints is None else setpoints
    phys = Multirotor(plant, dt_s=dt_s)
    a0 = att[np.searchsorted(att[:, 0], t0)]
    v0 = pos[np.searchsorted(pos[:, 0], t0)]
    hover = phys.hover_state((0.0, 0.0, -50.0), float(a0[3]))
    phys.reset(MultirotorState(pos_ned_m=(0.0, 0.0, -50.0), vel_ned_m_s=(float(v0[4]), float(v0[5]), float(v0[6])),
                               q_ned_frd=quat_from_euler(float(a0[1]), float(a0[2]), float(a0[3])),
                               omega_frd_rad_s=(float(a0[4]), float(a0[5]), float(a0[6])),
                               rotor_rad_s=hover.rotor_rad_s))
    if rate_input is not None:
        rate_input.reset(phys.q_ned_frd, phys.omega_frd_rad_s)
    times = att[(att[:, 0] >= t0) & (att[:, 0] < t1), 0]
    out = np.empty((len(times), 4))
    t = t0
    j = max(0, int(np.searchsorted(sp[:, 0], t0, side="right")) - 1)
    for k, tm in enumerate(times):
        while t < tm:
            while j + 1 < len(sp) and sp[j + 1, 0] <= t:
                j += 1
            s = sp[j]
            rates = (float(s[1]), float(s[2]), float(s[3]))
            if rate_input is not None:
                rates = rate_input.update(rates, phys.q_ned_frd, phys.gyro_frd_rad_s, dt_s)
            phys.step(float(s[4]), rates)
            t += dt_s
        out[k] = (tm, *phys.gyro_frd_rad_s)
    return out


# ------------------------------------------------------------------------------------------ the table
#: Rows that are outside their tolerance today, and why (docs/mock-fidelity.md, "Known differences").
#: They print as "known" and do not fail the check; a listed row that comes within tolerance prints
#: "FIXED" and fails it, so the list only ever shrinks with a better model.
KNOWN_DEVIATIONS: dict[tuple[str, str], str] = {
    ("px4-sih-hover-2p5-30-pid", "est_attitude_mean_deg"):
        "PX4's EKF tilt offset differs between flights (pitch -2.1 deg here, 0.0 in the robust hover): slower than "
        "the estimator model's 3-6 s processes",
    ("ardupilot-hil-session@50-62s", "est_velocity_std_m_s"):
        "EKF3's down-velocity error in this window is half the model's (0.8 vs 1.6 ± 0.3 mm/s)",
    ("ardupilot-hil-session@50-62s", "est_attitude_mean_deg"):
        "EKF3's yaw offset in this window (0.6 deg) is beyond the model's; the roll offset differs by 0.02 deg",
    ("ardupilot-hil-session@50-62s", "est_attitude_corr_time_s"):
        "EKF3's attitude error decorrelates in 1.7-2.7 s; the model, measured on 12 s, in 1.0-1.2 s",
    ("ardupilot-hil-session@81-93s", "est_attitude_corr_time_s"):
        "as in the first ArduPilot hover",
}


@dataclass(frozen=True)
class Row:
    recording: str
    observable: str
    real: float | str
    mock: float | str
    #: Tolerance as text ("±1.0 m", "±20 %", "==").
    tolerance: str
    #: Within tolerance.
    within: bool
    #: Why the row is a known deviation (:data:`KNOWN_DEVIATIONS`), or None.
    known: str | None = None

    @property
    def passed(self) -> bool:
        """Within tolerance and not listed as known, or out of tolerance and listed."""
        return self.within != (self.known is not None)

    @property
    def verdict(self) -> str:
        if self.known is not None:
            return "FIXED" if self.within else "known"
        return "yes" if self.within else "NO"


@dataclass
class Table:
    rows: list[Row] = field(default_factory=list)

    def add(self, recording: str, observable: str, real: float | str, mock: float | str, tolerance: str,
            passed: bool, known_deviations: Mapping[tuple[str, str], str] | None = None) -> None:
        """One row; *known_deviations* (default :data:`KNOWN_DEVIATIONS`) says which rows are known to be out."""
        known = (KNOWN_DEVIATIONS if known_deviations is None else known_deviations).get((recording, observable))
        self.rows.append(Row(recording, observable, real, mock, tolerance, bool(passed), known))

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    def format(self) -> str:
        def cell(v: float | str) -> str:
            return f"{v:.4g}" if isinstance(v, float) else str(v)
        head = ("recording", "observable", "real", "mock", "tolerance", "pass")
        body = [(r.recording, r.observable, cell(r.real), cell(r.mock), r.tolerance, r.verdict) for r in self.rows]
        widths = [max(len(x[i]) for x in [head, *body]) for i in range(6)]
        lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [head, *body]]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)


def report(table: Table, notes: Sequence[str], prog: str) -> int:
    """Print *table*, the *notes* and the known deviations; the exit code: 0 when every row passed, else 1."""
    print(table.format())
    for note in notes:
        print(f"note: {note}")
    for row in table.rows:
        if row.known is not None:
            print(f"{'known' if not row.within else 'FIXED (remove from KNOWN_DEVIATIONS)'}: {row.recording} "
                  f"{row.observable}: {row.known}")
    within = sum(r.within for r in table.rows)
    known = sum(r.known is not None and not r.within for r in table.rows)
    failed = sum(not r.passed for r in table.rows)
    print(f"{prog}: {within}/{len(table.rows)} rows within tolerance, {known} known deviations, "
          f"{failed} failed (why each tolerance: docs/mock-fidelity.md)")
    return 0 if failed == 0 else 1


def within_abs(real: float, mock: float, tol: float) -> bool:
    return math.isfinite(mock) and abs(mock - real) <= tol


def within_rel(real: float, mock: float, rel: float) -> bool:
    return math.isfinite(mock) and abs(mock - real) <= rel * abs(real)



# ------------------------------------------------------------------------------------------ the mock side
#: What the spec and the issue report of the real PX4 SIH SITL driven from a client (not recordings):
#: ../shared/spec/autopilot-mavlink.md, "Observed" — open-loop thrust/rate sequences from the ground.
SPEC_PX4 = {"climb_2s_at_0.75_m": 5.9, "mavsdk_climb_m": 10.1, "mavsdk_turn_deg": 46.0}
#: Messages a real SITL sends that the mock does not model (docs/mock-fidelity.md says why); the
#: ``messages_missing`` row fails on any other.
NOT_MODELLED = {
    "px4": frozenset({"PING", "GPS_RAW_INT", "SERVO_OUTPUT_RAW", "MISSION_CURRENT", "VFR_HUD", "DISTANCE_SENSOR",
                      "SCALED_PRESSURE", "ALTITUDE", "ESTIMATOR_STATUS", "VIBRATION", "OPEN_DRONE_ID_LOCATION",
                      "OPEN_DRONE_ID_SYSTEM"}),
    "ardupilot": frozenset(),
}


def open_loop(plant: Any, segments: Sequence[tuple[float, float, Vec3]]) -> tuple[float, float]:
    """Fly (duration s, thrust, body rates FRD rad/s) segments from rest on the ground on the mock's
    physics; returns (height gained m, heading turned rad, unwrapped)."""
    phys = Multirotor(plant)
    turned, prev = 0.0, euler_from_quat(phys.q_ned_frd)[2]
    for duration_s, thrust, rates in segments:
        for _ in range(round(duration_s / phys.dt_s)):
            phys.step(thrust, rates)
            yaw = euler_from_quat(phys.q_ned_frd)[2]
            turned += math.remainder(yaw - prev, math.tau)
            prev = yaw
    return -phys.pos_ned_m[2], turned


def mock_hover_thrust(cfg: MockConfig, settle_s: float = 4.0, average_s: float = 2.0) -> float:
    """Mean thrust the mock autopilot's own position control (Hold) commands to hold its vehicle at
    5 m, after *settle_s*, over *average_s* (its integrator finds the hover thrust whatever
    MPC_THR_HOVER / MOT_THST_HOVER say)."""
    phys = Multirotor(cfg.plant)
    phys.reset(phys.hover_state((0.0, 0.0, -5.0)))
    section = cfg.px4 if cfg.personality == "px4" else cfg.ardupilot
    assert section is not None
    hover = section.params.MPC_THR_HOVER if cfg.personality == "px4" else section.params.MOT_THST_HOVER  # type: ignore[union-attr]
    g = Guidance(cfg.position_control, hover)
    total, n = 0.0, 0
    steps = round((settle_s + average_s) / phys.dt_s)
    for k in range(steps):
        thrust, rates = g.track(round(k * phys.dt_s * 1e6), phys, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), 0.0)
        phys.step(thrust, rates)
        if k * phys.dt_s >= settle_s:
            total += thrust
            n += 1
    return total / n


class _Tap:
    """The recorder interface the vehicle writes to, keeping only the outbound frames' ids and times."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, int]] = []

    def outbound_frame(self, t_s: float, data: bytes) -> None:
        for f in split_frames(data) or []:
            if f[0] == 0xFD and len(f) >= 10:
                self.frames.append((t_s, f[7] | f[8] << 8 | f[9] << 16))

    def inbound_frame(self, *_: Any) -> None: ...

    def event(self, *_: Any) -> None: ...

    def state(self, *_: Any, **__: Any) -> None: ...

    def series(self, *_: Any) -> None: ...


async def mock_stream_rates(personality: str, requests: Sequence[tuple[int, float]], duration_s: float = 30.0
                            ) -> dict[int, float]:
    """Frames per second of every message id the mock's *personality* sends on a fresh link over
    [duration_s / 3, duration_s) of simulated time, after the client made the SET_MESSAGE_INTERVAL
    *requests* (message id, Hz) the daemon makes — as fast as the CPU allows, on loopback."""
    from sitl_mock.testing import GCS_COMPID, GCS_SYSID, free_port  # the mock's own test helpers
    from sitl_mock.vehicle import MockVehicle

    port = free_port()
    cfg = load_mock_config(personality, overrides=[({"link": {"udp_listen": f"127.0.0.1:{port}", "udp_send": None,
                                                               "tcp": None}, "time": {"speedup": 1e9}}, "fidelity")])
    tap = _Tap()
    codec = MavCodec(GCS_SYSID, GCS_COMPID)
    veh = MockVehicle(cfg, recorder=tap)  # type: ignore[arg-type]
    await veh.start()
    try:
        ready = cfg.ardupilot.ekf_ready_s + 0.1 if cfg.ardupilot is not None and personality == "ardupilot" else 0.1
        await veh.clock.sleep_until(ready)
        for msg_id, hz in requests:
            veh.inject(codec.encode(codec.mav.command_long_encode(
                cfg.link.system_id, cfg.link.component_id, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz,
                0, 0, 0, 0, 0)))
        t0 = ready + duration_s / 3
        await veh.clock.sleep_until(ready + duration_s)
    finally:
        await veh.stop()
    times: dict[int, list[float]] = {}
    for t, mid in tap.frames:
        times.setdefault(mid, []).append(t)
    return {mid: stream_rate_hz(ts, t0, ready + duration_s) for mid, ts in times.items()}


async def mock_land_disarm_heartbeats(personality: str = "px4") -> list[tuple[int, int, int]]:
    """(custom_mode, base_mode, system_status) of every HEARTBEAT the mock sent through the daemon's
    sequence: setpoint stream, the offboard mode (PX4 OFFBOARD / ArduCopter GUIDED, once the EKF is
    ready), arm, 2 s climb at 0.6, MAV_CMD_NAV_LAND, the landing disarm and 2 s more."""
    from sitl_mock.testing import GCS_COMPID, GCS_SYSID, free_port
    from sitl_mock.vehicle import MockVehicle

    port = free_port()
    cfg = load_mock_config(personality, overrides=[({"link": {"udp_listen": f"127.0.0.1:{port}", "udp_send": None,
                                                               "tcp": None}, "time": {"speedup": 1e9}}, "fidelity")])
    codec = MavCodec(GCS_SYSID, GCS_COMPID)
    ids = (cfg.link.system_id, cfg.link.component_id)
    heartbeats: list[tuple[int, int, int]] = []

    class HeartbeatTap(_Tap):
        def outbound_frame(self, t_s: float, data: bytes) -> None:
            for f in split_frames(data) or []:
                if f[0] == 0xFD and f[7] == f[8] == f[9] == 0:
                    p = f[10:10 + f[1]] + bytes(9 - f[1])
                    heartbeats.append((int.from_bytes(p[0:4], "little"), p[6], p[7]))

    def command(cmd: int, *params: float) -> None:
        p = [*params, *[0.0] * (7 - len(params))]
        veh.inject(codec.encode(codec.mav.command_long_encode(*ids, cmd, 0, *p)))

    def setpoint(thrust: float) -> None:
        veh.inject(codec.encode(codec.mav.set_attitude_target_encode(0, *ids, 128, [1.0, 0.0, 0.0, 0.0],
                                                                     0.0, 0.0, 0.0, thrust)))

    veh = MockVehicle(cfg, recorder=HeartbeatTap())  # type: ignore[arg-type]
    await veh.start()
    try:
        if cfg.ardupilot is not None and personality == "ardupilot":
            await veh.clock.sleep_until(cfg.ardupilot.ekf_ready_s + 0.5)
        for k in range(100):  # 5 s of setpoints at 20 Hz: the mode after 1 s, armed 1 s later (as the daemon)
            setpoint(0.6 if k >= 40 else 0.0)
            if k == 20:
                command(MAV_CMD_DO_SET_MODE, 1, 6 if personality == "px4" else 4)
            elif k == 40:
                command(MAV_CMD_COMPONENT_ARM_DISARM, 1)
            await veh.clock.sleep(0.05)
        command(MAV_CMD_NAV_LAND, *[math.nan] * 7)
        end = veh.sim_time_s + 60.0
        while veh.armed and veh.sim_time_s < end:
            await veh.clock.sleep(0.5)
        await veh.clock.sleep(2.0)
    finally:
        await veh.stop()
    if not heartbeats:
        raise RuntimeError("the mock sent no HEARTBEAT")
    return heartbeats


def mode_sequence(heartbeats: Sequence[tuple[int, int, int]], personality: str) -> list[tuple[str, bool]]:
    """The distinct (mode, armed) states of a HEARTBEAT series, from its first offboard mode (PX4
    OFFBOARD, ArduCopter GUIDED) on."""
    if personality == "px4":
        from sitl_mock.px4 import MODES, custom_mode_of

        names, start = {custom_mode_of(name): name for name in MODES}, "OFFBOARD"
    else:
        from sitl_mock.ardupilot import MODE_NAMES

        names, start = dict(MODE_NAMES), "GUIDED"
    seq: list[tuple[str, bool]] = []
    for custom, base, _ in heartbeats:
        state = (names.get(custom, str(custom)), bool(base & 0x80))
        if (seq or state[0] == start) and (not seq or seq[-1] != state):
            seq.append(state)
    return seq


# ------------------------------------------------------------------------------------------ tolerances
#: Why each value: docs/mock-fidelity.md ("Tolerances").
TOL_HOVER_THRUST = 0.01  #: normalized thrust
TOL_CLIMB_M = 1.0  #: the issue's ±1 m on the 2 s climb
TOL_MAVSDK_REL = 0.20  #: the issue's ±20 % on the MAVSDK climb and turn
TOL_RATE_LAG_REL = 0.25  #: the body-rate lag τ + delay, every axis
#: ArduPilot body-rate replay: ‖mock − real‖/‖real‖; two equal sinusoids φ apart differ by 2 sin(φ/2),
#: so 0.2 is a phase error of 11.5° (or a gain error of 20 %) where the response carries its energy.
TOL_REPLAY_ERROR = 0.2
MIN_FIT_R2 = 0.9  #: a real fit explaining less than this is not compared (listed as not identifiable)
#: Setpoints smaller than this (RMS over the window, rad/s) do not excite the axis above the vehicle's
#: own disturbances and estimator noise: the fit then says nothing about the rate loop (not compared).
MIN_EXCITATION_RAD_S = 0.04
TOL_STREAM_REL = 0.10
MIN_STREAM_HZ = 0.2
RATE_WINDOW_S = 8.0
AXES = ("roll", "pitch", "yaw")


def _truth_rates(flight: FlightRecord) -> np.ndarray | None:
    """(t, p, q, r) of SIH's ground truth from the PX4 ULog beside the recording, if there is one."""
    ulg = flight.path.with_suffix(".ulg")
    if not ulg.is_file():
        return None
    from pyulog import ULog

    log = ULog(str(ulg), message_name_filter_list=["vehicle_angular_velocity_groundtruth"])
    for d in log.data_list:
        if d.name == "vehicle_angular_velocity_groundtruth":
            x = d.data
            return np.column_stack([x["timestamp"] * 1e-6, x["xyz[0]"], x["xyz[1]"], x["xyz[2]"]])
    return None


def ardupilot_guided_targets(bin_path: Path) -> np.ndarray:
    """Every attitude target ArduCopter's GUIDED accepted, from its DataFlash log: GUIA records
    (``Log_Write_Guided_Attitude_Target``, written on receipt), as (t_s on the vehicle's clock, p, q, r
    FRD rad/s, thrust); empty without GUIA records."""
    from pymavlink import DFReader

    log = DFReader.DFReader_binary(str(bin_path), zero_time_base=False)
    rows = []
    while (m := log.recv_match(type="GUIA")) is not None:
        rows.append((m.TimeUS * 1e-6, math.radians(m.RollRt), math.radians(m.PitchRt), math.radians(m.YawRt),
                     float(m.Thrust)))
    return np.array(rows).reshape(-1, 5)


def replay_error(t_meas: np.ndarray, w: np.ndarray, t_mock: np.ndarray, w_mock: np.ndarray,
                 t0: float, t1: float) -> float:
    """‖mock − real‖ / ‖real‖ (RMS) of a body-rate response over [t0, t1), at the real samples."""
    m = (t_meas >= t0) & (t_meas < t1)
    real = w[m]
    diff = np.interp(t_meas[m], t_mock, w_mock) - real
    return float(np.sqrt(np.mean(diff * diff)) / np.sqrt(np.mean(real * real)))


def _rate_rows(table: Table, flight: FlightRecord, cfg: MockConfig, notes: list[str],
               received: np.ndarray | None = None) -> None:
    """PX4: the first-order lag fit, real vs mock (``rate_lag_<axis>_ms``). ArduPilot: the replay error
    of the mock flying what the vehicle received (*received*: GUIA, when the log covers the window)
    through ArduCopter's body-rate path (``rate_replay_error_<axis>``): a first-order fit of that
    attitude-integrating, acceleration-limited response is ill-conditioned (docs/mock-fidelity.md)."""
    t0, t1 = hover_window(flight)
    w0, w1 = t0, min(t1, t0 + RATE_WINDOW_S)
    truth = _truth_rates(flight) if flight.autopilot == "px4" else None
    meas = truth if truth is not None else flight.attitude[:, [0, 4, 5, 6]]
    source = "SIH truth (ULog)" if truth is not None else "ATTITUDE"
    sp = flight.setpoints
    name = flight.path.stem
    if flight.autopilot == "ardupilot":
        covered = received is not None and len(received) > 1 and received[0, 0] <= w0 and received[-1, 0] >= w1
        if covered:
            assert received is not None
            sp = received
        notes.append(f"{name}: body rates from ATTITUDE, input "
                     + ("GUIA (DataFlash: what GUIDED received, on the vehicle's clock)" if covered else
                        "the recorded setpoints (no DataFlash GUIA over the window)"))
        mock = replay_rates(flight, cfg.plant, w0, w1, rate_input=body_rate_input(cfg), setpoints=sp)
    else:
        notes.append(f"{name}: body rates from {source}")
        mock = replay_rates(flight, cfg.plant, w0, w1)
    window = (sp[:, 0] >= w0) & (sp[:, 0] < w1)
    for ax, axis in enumerate(AXES):
        excitation = float(np.std(sp[window, 1 + ax]))
        if excitation < MIN_EXCITATION_RAD_S:
            notes.append(f"{name}: {axis} setpoints too small to excite the rate loop "
                         f"({excitation:.3f} < {MIN_EXCITATION_RAD_S} rad/s RMS); not compared")
            continue
        if flight.autopilot == "ardupilot":
            err = replay_error(meas[:, 0], meas[:, 1 + ax], mock[:, 0], mock[:, 1 + ax], w0 + 0.5, w1)
            table.add(name, f"rate_replay_error_{axis}", "—", err, f"≤ {TOL_REPLAY_ERROR}", err <= TOL_REPLAY_ERROR)
            continue
        real = fit_rate_response(meas[:, 0], meas[:, 1 + ax], sp[:, 0], sp[:, 1 + ax], w0 + 0.5, w1)
        fit = fit_rate_response(mock[:, 0], mock[:, 1 + ax], sp[:, 0], sp[:, 1 + ax], w0 + 0.5, w1)
        if real.r2 < MIN_FIT_R2:
            notes.append(f"{name}: {axis} rate response not identifiable from {source} "
                         f"(first-order fit r2 {real.r2:.2f} < {MIN_FIT_R2}); not compared")
            continue
        real_lag, mock_lag = real.tau_s + real.delay_s, fit.tau_s + fit.delay_s
        table.add(name, f"rate_lag_{axis}_ms", real_lag * 1e3, mock_lag * 1e3,
                  f"±{TOL_RATE_LAG_REL:.0%}", within_rel(real_lag, mock_lag, TOL_RATE_LAG_REL))


def evaluate(recordings: str | Path, notes: list[str] | None = None) -> Table:
    """The fidelity table for every recording in *recordings* (``px4-sih-*.mcap``, ``ardupilot-*.mcap``);
    *notes* collects what could not be compared and why. Runs the mock in lockstep-free simulated
    time as fast as the CPU allows (a few seconds in all); call it outside an event loop."""
    import asyncio

    root = Path(recordings)
    notes = notes if notes is not None else []
    table = Table()
    flights: dict[str, list[FlightRecord]] = {"px4": [], "ardupilot": []}
    for path in sorted(root.glob("*.mcap")):
        if path.name.startswith(("px4-", "ardupilot-")):
            flight = load_flight(path)
            flights[flight.autopilot].append(flight)
    if not any(flights.values()):
        raise FileNotFoundError(f"no px4-*.mcap / ardupilot-*.mcap recordings in {root}")
    received = None  # ArduCopter's GUIA log of the session (what GUIDED received), when present
    for bin_path in sorted(root.glob("ardupilot-*.BIN")):
        targets = ardupilot_guided_targets(bin_path)
        received = targets if received is None else np.vstack([received, targets])
    for personality, group in flights.items():
        if not group:
            continue
        cfg = load_mock_config(personality)
        plant = cfg.plant
        hover = mock_hover_thrust(cfg)
        for flight in group:
            name = flight.path.stem
            t0, t1 = hover_window(flight)
            if "hover" in name:  # figure-eights tilt: their mean thrust is not the hover thrust
                sp = flight.setpoints
                real = float(sp[(sp[:, 0] >= t0) & (sp[:, 0] < t1), 4].mean())
                table.add(name, "hover_thrust", real, hover, f"±{TOL_HOVER_THRUST}",
                          within_abs(real, hover, TOL_HOVER_THRUST))
            _rate_rows(table, flight, cfg, notes, received if personality == "ardupilot" else None)
            hold = flight.hold_window()
            ulg = flight.path.with_suffix(".ulg")
            if personality == "px4" and hold is not None and ulg.is_file():
                estimator_rows(table, name, px4_estimate_errors(ulg, *hold), cfg)
        if personality == "ardupilot":
            for bin_path in sorted(root.glob("ardupilot-*.BIN")):
                for label, errors in ardupilot_estimate_errors(bin_path):
                    # SIM2's origin is not the EKF's (about (-1, 2, 9) cm apart): the position mean says nothing.
                    estimator_rows(table, label, errors, cfg, skip_position_mean=True)
        # Telemetry: what the vehicle streams while flying (median over the recordings), vs the mock
        # on a fresh link after the daemon's SET_MESSAGE_INTERVAL requests.
        rate_hz = float(_config_value(group[0], "daemon.telemetry_rate_hz") or _config_value(group[0], "daemon.rate_hz")
                        or 100.0)
        requests = [(mavlink.MAVLINK_MSG_ID_ATTITUDE, rate_hz), (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, rate_hz),
                    (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5.0)]
        mock_rates = asyncio.run(mock_stream_rates(personality, requests))
        windows = [hover_window(f) for f in group]
        ids = sorted({i for f in group for i in f.times})
        missing = []
        for msg_id in ids:
            real = float(np.median([f.rate_hz(msg_id, *w) for f, w in zip(group, windows)]))
            if real < MIN_STREAM_HZ:
                continue
            label = _msg_name(msg_id)
            mock = mock_rates.get(msg_id, 0.0)
            if mock == 0.0:
                if label not in NOT_MODELLED[personality]:
                    missing.append(label)
                continue
            table.add(f"{personality}-median-of-{len(group)}", f"telemetry_{label}_hz", real, mock,
                      f"±{TOL_STREAM_REL:.0%}", within_rel(real, mock, TOL_STREAM_REL))
        table.add(f"{personality}-median-of-{len(group)}", "messages_missing_beyond_documented",
                  ", ".join(missing) or "none", "—", "none", not missing)
        streamed = {i for i in ids if np.median([f.rate_hz(i, *w) for f, w in zip(group, windows)]) >= MIN_STREAM_HZ}
        extra = sorted(_msg_name(i) for i, hz in mock_rates.items() if hz >= MIN_STREAM_HZ and i not in streamed)
        table.add(f"{personality}-median-of-{len(group)}", "messages_extra", "none", ", ".join(extra) or "none",
                  "none", not extra)
        mock_hbs = asyncio.run(mock_land_disarm_heartbeats(personality))
        mock_seq = mode_sequence(mock_hbs, personality)
        for f in group:
            real_hbs = [hb[1:] for hb in f.heartbeats]
            table.add(f.path.stem, "heartbeat_after_land_disarm", str(real_hbs[-1]), str(mock_hbs[-1]), "==",
                      real_hbs[-1] == mock_hbs[-1])
            real_seq = mode_sequence(real_hbs, personality)
            table.add(f.path.stem, "mode_sequence", " → ".join(f"{m}{'*' if a else ''}" for m, a in real_seq),
                      " → ".join(f"{m}{'*' if a else ''}" for m, a in mock_seq), "== (* armed)",
                      real_seq == mock_seq)
        if personality == "px4":
            climb, _ = open_loop(plant, [(2.0, 0.75, (0.0, 0.0, 0.0))])
            table.add("spec-real-px4-sih", "climb_2s_at_0.75_m", SPEC_PX4["climb_2s_at_0.75_m"], climb,
                      f"±{TOL_CLIMB_M} m", within_abs(SPEC_PX4["climb_2s_at_0.75_m"], climb, TOL_CLIMB_M))
            climb, turned = open_loop(plant, [(2.5, 0.75, (0.0, 0.0, 0.0)), (2.0, 0.5, (0.0, 0.0, math.radians(30.0)))])
            table.add("spec-real-px4-sih", "mavsdk_climb_m", SPEC_PX4["mavsdk_climb_m"], climb,
                      f"±{TOL_MAVSDK_REL:.0%}", within_rel(SPEC_PX4["mavsdk_climb_m"], climb, TOL_MAVSDK_REL))
            table.add("spec-real-px4-sih", "mavsdk_turn_deg", SPEC_PX4["mavsdk_turn_deg"], math.degrees(turned),
                      f"±{TOL_MAVSDK_REL:.0%}",
                      within_rel(SPEC_PX4["mavsdk_turn_deg"], math.degrees(turned), TOL_MAVSDK_REL))
    return table


def _config_value(flight: FlightRecord, dotted: str) -> Any:
    cfg = McapRecording(flight.path).config() or {}
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict):
            return None
        node = node.get(part)
    return node


def _msg_name(msg_id: int) -> str:
    from sitl_mock import extra_messages

    cls = mavlink.mavlink_map.get(msg_id) or extra_messages.BY_ID.get(msg_id)
    return cls.msgname if cls is not None else f"id{msg_id}"  # type: ignore[attr-defined]


# ------------------------------------------------------------------------------------------ the estimate
#: A real window's statistic must be a plausible draw of the model's: within this many standard
#: deviations of the same statistic over :data:`EST_SEEDS` mock windows of the same length and
#: sampling (a 40 s window of a 10 s process has only 2-4 independent stretches: the statistic of one
#: window spreads by tens of percent, and this tolerance is that spread, measured).
TOL_EST_SD = 2.5
EST_SEEDS = 8


def _euler(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) of unit quaternions (N × 4, w x y z), rad (as
    :func:`offboard.frames.euler_from_quat`, vectorized)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.column_stack([np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
                            np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0)),
                            np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))])


def _euler_error(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """ZYX Euler angles of *q_est* minus those of *q_true* (N × 4, w x y z), yaw wrapped, rad."""
    err = _euler(q_est) - _euler(q_true)
    err[:, 2] = np.remainder(err[:, 2] + math.pi, math.tau) - math.pi
    return err


def px4_estimate_errors(ulg: Path, t0: float, t1: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Estimate − SIH truth from PX4's ULog over [t0, t1): position and velocity (NED m, m/s, on
    truth's 50 Hz grid) and attitude (Euler rad, on truth's 125 Hz grid)."""
    from pyulog import ULog

    log = ULog(str(ulg), message_name_filter_list=["vehicle_local_position", "vehicle_local_position_groundtruth",
                                                    "vehicle_attitude", "vehicle_attitude_groundtruth"])
    d = {x.name: x.data for x in log.data_list}
    est, gt = d["vehicle_local_position"], d["vehicle_local_position_groundtruth"]
    tg, te = gt["timestamp"] * 1e-6, est["timestamp"] * 1e-6
    m = (tg >= t0) & (tg < t1)
    out = {
        "position_m": (tg[m], np.column_stack([np.interp(tg[m], te, est[k]) - gt[k][m] for k in ("x", "y", "z")])),
        "velocity_m_s": (tg[m], np.column_stack([np.interp(tg[m], te, est[k]) - gt[k][m] for k in ("vx", "vy", "vz")])),
    }
    att, agt = d["vehicle_attitude"], d["vehicle_attitude_groundtruth"]
    ta, tag = att["timestamp"] * 1e-6, agt["timestamp"] * 1e-6
    ma = (tag >= t0) & (tag < t1)
    idx = np.clip(np.searchsorted(ta, tag[ma]), 0, len(ta) - 1)
    q_est = np.column_stack([att[f"q[{i}]"][idx] for i in range(4)])
    q_true = np.column_stack([agt[f"q[{i}]"][ma] for i in range(4)])
    out["attitude_rad"] = (tag[ma], _euler_error(q_est, q_true))
    return out


def ardupilot_estimate_errors(bin_path: Path) -> list[tuple[str, dict[str, tuple[np.ndarray, np.ndarray]]]]:
    """EKF3 − SITL truth from the DataFlash log, in the hover of every short GUIDED flight (the
    take-off-and-hover flights): the 12 s before each switch to LAND. Position and velocity: XKF1
    (core 0) − SIM2; attitude: ATT − SIM, at their 10 Hz."""
    from pymavlink import DFReader

    log = DFReader.DFReader_binary(str(bin_path), zero_time_base=False)
    rows: dict[str, list[tuple[float, ...]]] = {"XKF1": [], "SIM2": [], "ATT": [], "SIM": [], "MODE": []}
    while (m := log.recv_match(type=list(rows))) is not None:
        kind, t = m.get_type(), m.TimeUS * 1e-6
        if kind == "XKF1" and m.C == 0:
            rows[kind].append((t, m.PN, m.PE, m.PD, m.VN, m.VE, m.VD))
        elif kind == "SIM2":
            rows[kind].append((t, m.PN, m.PE, m.PD, m.VN, m.VE, m.VD))
        elif kind in ("ATT", "SIM"):
            rows[kind].append((t, math.radians(m.Roll), math.radians(m.Pitch), math.radians(m.Yaw)))
        elif kind == "MODE":
            rows[kind].append((t, float(m.Mode)))
    ekf, sim2, att, sim = (np.array(rows[k]) for k in ("XKF1", "SIM2", "ATT", "SIM"))
    modes = rows["MODE"]
    out = []
    for (t_a, mode_a), (t_b, mode_b) in itertools.pairwise(modes):
        if mode_a == 4 and mode_b == 9 and t_b - t_a < 30.0:  # GUIDED → LAND, a take-off-and-hover flight
            t0, t1 = t_b - 13.0, t_b - 1.0
            m = (ekf[:, 0] >= t0) & (ekf[:, 0] < t1)
            t = ekf[m, 0]
            truth = np.column_stack([np.interp(t, sim2[:, 0], sim2[:, i]) for i in range(1, 7)])
            ma = (att[:, 0] >= t0) & (att[:, 0] < t1)
            ta = att[ma, 0]
            att_err = np.column_stack([att[ma, i] - np.interp(ta, sim[:, 0], sim[:, i]) for i in (1, 2, 3)])
            att_err[:, 2] = np.remainder(att_err[:, 2] + math.pi, math.tau) - math.pi
            out.append((f"{bin_path.stem}@{t0:.0f}-{t1:.0f}s", {
                "position_m": (t, ekf[m, 1:4] - truth[:, 0:3]), "velocity_m_s": (t, ekf[m, 4:7] - truth[:, 3:6]),
                "attitude_rad": (ta, att_err)}))
    return out


def mock_estimate_errors(cfg: MockConfig, duration_s: float, sample_dt: dict[str, float], seed: int
                         ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The mock's estimate − truth over *duration_s* of hover, sampled at *sample_dt* per quantity
    (the real recording's intervals), with the estimator's *seed*."""
    import dataclasses

    phys = Multirotor(cfg.plant)
    phys.reset(phys.hover_state((0.0, 0.0, -2.5)))
    est = Estimator(dataclasses.replace(cfg.estimator, seed=seed), phys, cfg.physics_dt_us)
    est.reset(0)
    truth_pos, truth_vel, truth_att = np.array(phys.pos_ned_m), np.array(phys.vel_ned_m_s), phys.q_ned_frd
    # The truth is constant, so stepping at the publication periods' common divisor publishes
    # exactly what stepping every physics step would.
    pos_us, att_us = round(1e6 / cfg.estimator.position_rate_hz), round(1e6 / cfg.estimator.attitude_rate_hz)
    dt_us = max(cfg.physics_dt_us, math.gcd(pos_us, att_us))
    next_s = dict.fromkeys(sample_dt, 0.0)
    rows: dict[str, list[tuple[float, ...]]] = {k: [] for k in sample_dt}
    for k in range(1, round(duration_s * 1e6 / dt_us) + 1):
        est.update(k * dt_us)
        t = k * dt_us * 1e-6
        for name, dt in sample_dt.items():
            if t >= next_s[name]:
                next_s[name] += dt
                value = est.pos_ned_m if name == "position_m" else (
                    est.vel_ned_m_s if name == "velocity_m_s" else est.q_ned_frd)
                rows[name].append((t, *value))
    out = {}
    for name, r in rows.items():
        a = np.array(r)
        if name == "attitude_rad":
            err = _euler_error(a[:, 1:5], np.tile(truth_att, (len(a), 1)))
        else:
            err = a[:, 1:4] - (truth_pos if name == "position_m" else truth_vel)
        out[name] = (a[:, 0], err)
    return out


def _fmt3(v: Sequence[float], scale: float = 1.0) -> str:
    return "(" + ", ".join(f"{x * scale:.3g}" for x in v) + ")"


def estimator_rows(table: Table, label: str, real: dict[str, tuple[np.ndarray, np.ndarray]], cfg: MockConfig,
                   skip_position_mean: bool = False) -> None:
    """std, mean and correlation time of estimate − truth per quantity and axis: the real window vs
    the distribution of the same statistic over :data:`EST_SEEDS` mock windows measured the same
    way (same length and sampling); *skip_position_mean* when the truth's origin is not the
    estimate's (ArduPilot's SIM2)."""
    if cfg.estimator.model == "ideal":
        table.add(label, "estimator_model", "ekf", "ideal", "ekf", False)
        return
    duration = max(float(t[-1] - t[0]) for t, _ in real.values())
    dts = {name: float(np.median(np.diff(t))) for name, (t, _) in real.items()}
    mocks = [mock_estimate_errors(cfg, duration, dts, seed) for seed in range(EST_SEEDS)]
    for name, (t, err) in real.items():
        r = error_statistics(t, err)
        ms = [error_statistics(*m[name]) for m in mocks]
        scale, unit = (math.degrees(1.0), "deg") if name == "attitude_rad" else (1.0, name.split("_", 1)[1])
        quantity = name.split("_")[0]
        for stat, real_v, values, k in (("std", r.std, [x.std for x in ms], scale),
                                        ("mean", r.mean, [x.mean for x in ms], scale),
                                        ("corr_time", r.correlation_time_s, [x.correlation_time_s for x in ms], 1.0)):
            if stat == "mean" and quantity == "position" and skip_position_mean:
                continue
            mu, sd = np.mean(values, axis=0), np.std(values, axis=0)
            ok = all(abs(rv - m) <= TOL_EST_SD * s + 1e-12 for rv, m, s in zip(real_v, mu, sd))
            table.add(label, f"est_{quantity}_{stat}_{unit if stat != 'corr_time' else 's'}", _fmt3(real_v, k),
                      _fmt3(mu, k) + " ±" + _fmt3(sd, k), f"{TOL_EST_SD:g} sd (N,E,D / r,p,y)", ok)
