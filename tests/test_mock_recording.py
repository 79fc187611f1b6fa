"""The mock vehicle's MCAP recording (``MockVehicle(recorder=...)``, ``sitl-mock --record``).

A scripted ground station flies the PX4 personality in simulated time (speedup 1e9): offboard
stream at 50 Hz, arm, OFFBOARD, climb, then the stream stops and PX4's offboard-loss failsafe
(COM_OF_LOSS_T = 1 s, COM_OBL_RC_ACT = 0 → POSCTL) takes over. The file is then read back and
checked against what the test did and what the vehicle knows, on the simulated clock.
"""

from __future__ import annotations

import base64
import json
import math
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_checks import validate_recording
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.recording import McapRecording, Recorder
from sitl_mock.recording import DISTURBANCE_KEYS, rotor_gyro_rad_s
from sitl_mock.testing import Gcs, free_port, mock_config
from sitl_mock.vehicle import MockVehicle

TRUTH_HZ = 50.0  #: config/mock/defaults.yaml record.truth_rate_hz
STREAM_PERIOD_S = 0.02  #: the ground station's setpoint period (simulated)
#: A truth sample time at which the test reads the vehicle's own truth (a multiple of the mock's
#: 20-step batch: a simulated-clock sleeper wakes at the end of the batch that reached its deadline).
CHECK_T_US = 3_000_000
END_S = 4.0  #: simulated duration of the flight
#: A disturbance and a wind whose recorded values the test predicts exactly.
DIST_AMP, DIST_OMEGA = 0.3, 2.0
WIND_NED = (1.0, 2.0, 0.0)
SETS = [f"disturbance=[{{kind: cosine, channels: [x], amplitude: {DIST_AMP}, omega_rad_s: {DIST_OMEGA}}}]",
        f"wind_ned_m_s=[{WIND_NED[0]}, {WIND_NED[1]}, {WIND_NED[2]}]"]


def decode(chunks: list[bytes]) -> list[Any]:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    out: list[Any] = []
    for data in chunks:
        out.extend(parser.parse_buffer(data) or [])
    return out


async def fly(path: Path) -> dict[str, Any]:
    """The scripted flight, recorded to *path*; returns what the test observed along the way."""
    cfg, p_vehicle, p_client = mock_config("px4", SETS)
    seen: dict[str, Any] = {}
    with Recorder(path) as rec:
        async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, \
                MockVehicle(cfg, recorder=rec) as veh:
            sent = seen["setpoints_sent"] = []
            send_setpoint = gcs.attitude_rates

            def counted(*args: Any, **kwargs: Any) -> None:
                sent.append(veh.sim_time_s)
                send_setpoint(*args, **kwargs)

            gcs.attitude_rates = counted  # type: ignore[method-assign]
            await gcs.start_stream(veh.clock, STREAM_PERIOD_S, (0.0, 0.0, 0.0), 0.65)
            await veh.clock.sleep(0.1)
            assert await gcs.arm() == 0
            assert await gcs.set_mode(6) == 0  # OFFBOARD
            await veh.clock.sleep(1.5)
            await gcs.stop_stream()
            seen["stream_stop_s"] = veh.sim_time_s
            seen["dropped_input"] = veh.counters.dropped_input
            await veh.clock.sleep_until(CHECK_T_US * 1e-6)
            seen["check_t_us"] = veh.t_us
            seen["truth"] = veh.truth
            seen["rotors"] = veh.physics.rotor_rad_s
            await veh.clock.sleep_until(END_S)
        seen["end_s"] = veh.sim_time_s
        seen["events"] = [(e.t_s, e.kind, e.detail) for e in veh.events]
        seen["counts"] = dict(rec.counts)
    return seen


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> tuple[Path, dict[str, Any]]:
    import asyncio

    path = tmp_path_factory.mktemp("mockrec") / "mock.mcap"
    seen = asyncio.run(fly(path))
    return path, seen


def by_topic(path: Path) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for m in McapRecording(path).messages():
        out.setdefault(m.topic, []).append(m)
    return out


def test_channels_and_every_message_validates(flight) -> None:
    path, seen = flight
    # One clock, the simulated one: log times never go backwards.
    counts, rec = validate_recording(path, monotonic_log_time=True)
    last_log = max(m.log_time_ns for m in rec.messages())
    assert rec.problems == [] and not rec.truncated
    assert set(counts) == {"/mavlink/in", "/mavlink/out", "/truth/state", "/vehicle/pose", "/tf",
                           "/truth/disturbance", "/events"}
    assert dict(counts) == seen["counts"]
    assert last_log <= int(seen["end_s"] * 1e9)


def test_truth_rate_is_50_hz_on_the_simulated_grid(flight) -> None:
    path, seen = flight
    topics = by_topic(path)
    states = topics["/truth/state"]
    # Samples at 0, 20, 40 ms ... up to the end: duration × 50 + the one at t = 0.
    assert len(states) == pytest.approx(seen["end_s"] * TRUTH_HZ + 1, abs=1)
    times_us = [round(m.data["t_s"] * 1e6) for m in states]
    assert times_us == [k * 20_000 for k in range(len(states))]
    assert [m.log_time_ns for m in states] == [int(m.data["t_s"] * 1e9) for m in states]  # the writer truncates
    assert len(topics["/vehicle/pose"]) == len(topics["/tf"]) == len(topics["/truth/disturbance"]) == len(states)


def test_truth_is_the_vehicles_true_state_in_enu_flu(flight) -> None:
    path, seen = flight
    assert seen["check_t_us"] == CHECK_T_US
    truth = seen["truth"]
    (sample,) = [m.data for m in by_topic(path)["/truth/state"] if round(m.data["t_s"] * 1e6) == CHECK_T_US]
    n, e, d = truth.pos_ned_m
    vn, ve, vd = truth.vel_ned_m_s
    assert sample["pos_enu_m"] == {"x": e, "y": n, "z": -d}  # exact: a permutation and a sign
    assert sample["vel_enu_m_s"] == {"x": ve, "y": vn, "z": -vd}
    assert sample["pos_enu_m"]["z"] > 0.5  # it climbed (ENU z up)
    w, x, y, z = truth.q_ned_frd
    roll_frd = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch_frd = math.asin(2 * (w * y - z * x))
    yaw_ned = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    eul = sample["euler_rad"]
    assert eul["roll"] == pytest.approx(roll_frd, abs=1e-12)
    assert eul["pitch"] == pytest.approx(-pitch_frd, abs=1e-12)
    yaw_enu = math.remainder(math.pi / 2 - yaw_ned, math.tau)
    assert math.remainder(eul["yaw"] - yaw_enu, math.tau) == pytest.approx(0.0, abs=1e-12)
    # Euler rates from FLU body rates (p, −q, −r)_FRD: at small tilt they are those body rates.
    p, q, r = truth.omega_frd_rad_s
    rates = sample["euler_rate_rad_s"]
    tilt = abs(roll_frd) + abs(pitch_frd)
    for got, want in zip((rates["roll"], rates["pitch"], rates["yaw"]), (p, -q, -r), strict=True):
        assert got == pytest.approx(want, abs=2 * tilt * (abs(p) + abs(q) + abs(r)) + 1e-12)
    assert sample["rotor_gyro_rad_s"] == rotor_gyro_rad_s(seen["rotors"])
    o1, o2, o3, o4 = seen["rotors"]
    assert sample["rotor_gyro_rad_s"] == pytest.approx(o3 + o4 - o1 - o2)


def test_velocity_is_the_derivative_of_position(flight) -> None:
    """Central differences of the 50 Hz positions match the recorded velocities while climbing."""
    path, _ = flight
    st = [m.data for m in by_topic(path)["/truth/state"]]
    checked = 0
    for a, b, c in zip(st, st[1:], st[2:], strict=False):
        if b["pos_enu_m"]["z"] < 0.2:
            continue
        for axis in "xyz":
            dpos = (c["pos_enu_m"][axis] - a["pos_enu_m"][axis]) / (c["t_s"] - a["t_s"])
            assert dpos == pytest.approx(b["vel_enu_m_s"][axis], abs=0.05)
        checked += 1
    assert checked > 50


def test_disturbance_and_wind_are_the_true_ones(flight) -> None:
    path, _ = flight
    rows = [m.data for m in by_topic(path)["/truth/disturbance"]]
    assert set(rows[0]) == {"t_s", *DISTURBANCE_KEYS}
    assert rows[0]["d_x"] == 0.0  # nothing acted before the first step
    for row in rows[1:]:
        # What acted over the step that ended at t_s: the cosine at that step's start, t_s − 1 ms.
        assert row["d_x"] == pytest.approx(DIST_AMP * math.cos(DIST_OMEGA * (row["t_s"] - 0.001)), abs=1e-12)
        assert row["d_y"] == row["d_z"] == row["d_roll"] == row["d_pitch"] == row["d_yaw"] == 0.0
        assert (row["wind_x_m_s"], row["wind_y_m_s"], row["wind_z_m_s"]) == (WIND_NED[1], WIND_NED[0], -WIND_NED[2])


def test_events_are_those_the_vehicle_had(flight) -> None:
    path, seen = flight
    events = [(m.data["t_s"], m.data["kind"], m.data["text"]) for m in by_topic(path)["/events"]]
    assert events == seen["events"]
    kinds = [(k, text) for _, k, text in events]
    assert kinds[0] == ("mode", "AUTO.LOITER")  # boot
    assert ("mode", "OFFBOARD") in kinds
    assert any(k == "arming" and text.startswith("armed") for k, text in kinds)
    failsafe = [(t, text) for t, k, text in events if k == "failsafe"]
    assert len(failsafe) == 1 and "offboard lost" in failsafe[0][1] and "POSCTL" in failsafe[0][1]
    # PX4 acts once no setpoint came for COM_OF_LOSS_T = 1 s (the last one ≤ 20 ms before the stop).
    assert failsafe[0][0] - seen["stream_stop_s"] == pytest.approx(1.0, abs=0.1)
    assert kinds.index(("mode", "OFFBOARD")) < kinds.index(("mode", "POSCTL"))


def test_inbound_holds_what_the_ground_station_sent(flight) -> None:
    path, seen = flight
    topics = by_topic(path)
    chunks = topics["/mavlink/in"]
    msgs = decode([base64.b64decode(m.data["data"]) for m in chunks])
    assert all(m.data["len"] == len(base64.b64decode(m.data["data"])) and m.data["datagram"] for m in chunks)
    assert all(m.get_srcSystem() == 245 for m in msgs)
    commands = [(m.command, m.param1, m.param2) for m in msgs if m.get_type() == "COMMAND_LONG"]
    assert commands == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0), (mavlink.MAV_CMD_DO_SET_MODE, 1.0, 6.0)]
    setpoints = [m for m in msgs if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert all(m.thrust == pytest.approx(0.65) and m.type_mask == 128 for m in setpoints)
    # Loopback UDP, nothing dropped: every setpoint the ground station sent, at the time it was sent.
    assert seen["dropped_input"] == 0
    assert len(setpoints) == len(seen["setpoints_sent"])
    assert len(setpoints) >= 0.8 * seen["stream_stop_s"] / STREAM_PERIOD_S  # a 50 Hz stream (a few periods late)
    sp_times = [m.data["t_rx_s"] for m in chunks
                if any(x.get_type() == "SET_ATTITUDE_TARGET" for x in decode([base64.b64decode(m.data["data"])]))]
    # Stamped when the mock read them: at full speed it runs on while a datagram crosses the
    # loopback, so a setpoint is read a batch or a few (20 ms each) after it was sent, never before.
    lags = [rx - tx for rx, tx in zip(sp_times, seen["setpoints_sent"], strict=True)]
    assert min(lags) >= 0.0 and max(lags) <= 0.1
    # The arming command was recorded when it was read, and it armed the vehicle at that time.
    arm_t = [m.data["t_rx_s"] for m in chunks
             if any(x.get_type() == "COMMAND_LONG" and x.command == 400
                    for x in decode([base64.b64decode(m.data["data"])]))]
    armed_t = [t for t, k, text in seen["events"] if k == "arming" and text.startswith("armed")]
    assert arm_t == armed_t


def test_outbound_holds_the_telemetry_and_acks(flight) -> None:
    path, seen = flight
    msgs = decode([base64.b64decode(m.data["data"]) for m in by_topic(path)["/mavlink/out"]])
    types = Counter(m.get_type() for m in msgs)
    assert types["BAD_DATA"] == 0
    # PX4 onboard rates (config/mock/px4.yaml) over [0, end]: HEARTBEAT 1 Hz, ATTITUDE 100 Hz.
    assert types["HEARTBEAT"] == pytest.approx(math.floor(seen["end_s"]) + 1, abs=1)
    assert types["ATTITUDE"] == pytest.approx(seen["end_s"] * 100 + 1, abs=2)
    acks = [(m.command, m.result) for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert acks == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0), (mavlink.MAV_CMD_DO_SET_MODE, 0)]


def test_offboard_info_lists_the_channels(flight, capsys) -> None:
    from offboard.cli import main

    path, seen = flight
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    for topic in ("/mavlink/in", "/mavlink/out", "/truth/state", "/vehicle/pose", "/tf", "/truth/disturbance",
                  "/events"):
        assert topic in text
    assert "offboard.VehicleState" in text and "foxglove.PoseInFrame" in text
    assert main(["info", "--json", str(path)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {k: v["messages"] for k, v in d["channels"].items()} == seen["counts"]
    assert d["duration_s"] == pytest.approx(seen["end_s"], abs=0.03)  # log times: simulated seconds


async def test_without_a_recorder_nothing_is_tapped() -> None:
    cfg, _, _ = mock_config("px4")
    async with MockVehicle(cfg) as veh:
        link = veh.links[0]
        assert link.conn.rx_interceptor is None  # no faults, no recorder: the plain dispatch path
        assert link._tx == link.conn.transport.send
        await veh.clock.sleep(0.05)


async def test_truth_rate_is_configurable_and_zero_turns_it_off(tmp_path) -> None:
    for rate, expected in ((200.0, 201), (0.0, 0)):
        cfg, _, _ = mock_config("px4", [f"record.truth_rate_hz={rate}"])
        path = tmp_path / f"r{rate:g}.mcap"
        with Recorder(path) as rec:
            async with MockVehicle(cfg, recorder=rec) as veh:
                await veh.clock.sleep_until(1.0)
            assert veh.t_us >= 1_000_000
            n = round(veh.t_us / 5000) + 1 if rate else 0
        assert rec.counts["/truth/state"] == n and rec.counts["/truth/disturbance"] == n
        assert n == pytest.approx(expected, abs=1)


def test_cli_records_until_sigint_and_finalizes_the_file(tmp_path) -> None:
    path = tmp_path / "cli.mcap"
    listen, send = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock.cli", "--udp-listen", f"127.0.0.1:{listen}",
                             "--udp-send", f"127.0.0.1:{send}", "--speedup", "50", "--record", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        proc.stdout.readline()  # the boot mode line
        banner = proc.stdout.readline()
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert f"recording to {path}" in banner
    stopped = [line for line in out.splitlines() if "stopped at t =" in line]
    end_s = float(stopped[0].split("=")[1].split()[0])
    assert end_s > 10.0  # ~1 s of wall at speedup 50 (imports and start-up excluded)
    assert "recorded" in out
    with open(path, "rb") as fh:  # finalized: the summary and its indexes are there
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    rec = McapRecording(path)
    counts = Counter(m.topic for m in rec.messages())
    assert rec.problems == [] and not rec.truncated
    assert counts["/truth/state"] == pytest.approx(end_s * TRUTH_HZ + 1, abs=1)
    assert counts["/mavlink/out"] > 0 and counts["/events"] >= 1
    assert rec.config() is not None and rec.config()["record"] == {"truth_rate_hz": TRUTH_HZ}
    assert rec.metadata["offboard"]["source"] == "sitl-mock"


async def record_lockstep(path: Path, until_ms: int = 1000) -> MockVehicle:
    """A lockstep flight (4 ms frames, hold until the first grant), recorded to *path*."""
    from sitl_mock.testing import LockstepController

    sets = ["time.lockstep=true", "time.hold_until_first_grant=true", "time.lockstep_timeout_wall_s=5"]
    cfg, p_vehicle, p_client = mock_config("px4", sets)

    def script(t_ms: int, frame: list[Any]) -> tuple[tuple[float, float, float], float]:
        if t_ms == 20:
            gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        elif t_ms == 40:
            gcs.send(gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0))
        return (0.0, 0.0, 0.0), 0.7

    with Recorder(path) as rec:
        async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, \
                MockVehicle(cfg, recorder=rec) as veh:
            await LockstepController(gcs, 4, script).run(until_ms)
            assert veh.t_us == until_ms * 1000
    return veh


async def test_lockstep_recordings_are_deterministic(tmp_path) -> None:
    """In lockstep nothing of the wall clock enters the file's contents (only the message order
    relative to the inbound chunks could): two runs record the same truth and the same events;
    every grant is on /mavlink/in and every frame's end-of-frame marker on /mavlink/out."""
    runs = []
    for name in ("a", "b"):
        veh = await record_lockstep(tmp_path / f"{name}.mcap")
        topics = by_topic(tmp_path / f"{name}.mcap")
        runs.append((veh, topics))
    (veh_a, a), (veh_b, b) = runs
    truth_a = [m.raw for m in a["/truth/state"]]
    assert len(truth_a) == 1000 // 20 + 1  # t = 0, 20 ms, ..., 1 s: exact in lockstep
    assert truth_a == [m.raw for m in b["/truth/state"]]
    assert [m.raw for m in a["/truth/disturbance"]] == [m.raw for m in b["/truth/disturbance"]]
    assert [m.raw for m in a["/events"]] == [m.raw for m in b["/events"]]
    assert veh_a.truth == veh_b.truth
    assert veh_a.mode == "OFFBOARD" and a["/truth/state"][-1].data["pos_enu_m"]["z"] > 0.05  # climbing
    grants = [x.time_boot_ms for x in decode([base64.b64decode(m.data["data"]) for m in a["/mavlink/in"]])
              if x.get_type() == "SYSTEM_TIME"]
    assert grants == list(range(4, 1001, 4))
    markers = [x.time_boot_ms for x in decode([base64.b64decode(m.data["data"]) for m in a["/mavlink/out"]])
               if x.get_type() == "SYSTEM_TIME"]
    # The boot burst's SYSTEM_TIME (t = 0, before the first grant), then one marker per frame: the
    # SYSTEM_TIME stream itself is suppressed while engaged.
    assert markers == [0, *range(4, 1001, 4)]
