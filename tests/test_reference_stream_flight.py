"""`offboard run --reference`: real processes in real time — `sitl-mock`, the daemon and the example
planner (raw pymavlink, examples/stream_planner.py) streaming a circle — plus a target outside the
geofence from a second sender. The law flies the stream, refuses the bad target, holds when the
stream goes quiet and lands on the planner's MAV_CMD_NAV_LAND."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from offboard.daemon.outcome import HandOver, StopCause
from offboard.hil.judge import read_flight
from sitl_mock.testing import free_port

BIN = Path(sys.executable).parent
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "stream_planner.py"
POS_ONLY = 0b1101_1111_1000  # position only (POSITION_TARGET_TYPEMASK: velocity, acceleration, yaw, yaw rate ignored)


@pytest.mark.slow
def test_a_planner_streams_a_circle_the_law_flies_it_holds_and_lands(tmp_path: Path) -> None:
    p_vehicle, p_daemon, p_ref = free_port(), free_port(), free_port()
    # The exact-telemetry mock (truth as its estimate) so the tracking is the law's, not an EKF's wander.
    mock = subprocess.Popen([str(BIN / "sitl-mock"), "--vehicle", "quad-x", "--set", "estimator.model=ideal",
                             "--udp-listen", f"127.0.0.1:{p_vehicle}", "--udp-send", f"127.0.0.1:{p_daemon}",
                             "--speedup", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    daemon = planner = None
    try:
        daemon = subprocess.Popen([str(BIN / "offboard"), "run", "--connect", f"udpin:127.0.0.1:{p_daemon}",
                                   "--reference", f"udpin:127.0.0.1:{p_ref}", "--set", "tuning=exact-telemetry",
                                   "--record", str(tmp_path / "f.mcap")],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        planner = subprocess.Popen([sys.executable, str(EXAMPLE), "--reference", f"udpout:127.0.0.1:{p_ref}",
                                    "--radius-m", "3", "--speed-m-s", "2", "--hold-s", "1", "--quiet-s", "1.5"],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        # A second program, once the link relays the vehicle's state to it too, sends one target 200 m away
        # (outside the default ±100 m geofence).
        rogue = mavutil.mavlink_connection(f"udpout:127.0.0.1:{p_ref}", source_system=200, dialect="common")
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            rogue.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if rogue.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.5) is not None:
                break
        rogue.mav.set_position_target_local_ned_send(0, 0, 0, mavutil.mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                                     200.0, 0.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)
        p_out, _ = planner.communicate(timeout=120)
        assert planner.returncode == 0, p_out
        out, _ = daemon.communicate(timeout=60)
        assert daemon.returncode == 0, out
    finally:
        for proc in (planner, daemon, mock):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)

    res = read_flight(tmp_path / "f.mcap").result
    # Ended by the planner's land command: landed through the autopilot's land mode, confirmed.
    assert res.stop.cause is StopCause.LAND_REQUESTED and res.ok
    assert res.handover == HandOver("AUTO.LAND", confirmed=True, disarmed=True)
    # The link's counts (its closing event holds them as JSON): one target refused for the geofence, the land
    # command accepted, the vehicle's state relayed.
    counts = json.loads(next(x for _, x in res.events if x.startswith("reference link: ")).split(": ", 1)[1])
    assert counts["refused"] == {"geofence": 1} and counts["commands"] == {"21:accepted": 1}
    assert counts["accepted"] > 400 and counts["relayed"] > 1000

    rows = {k: np.asarray(v) for k, v in res.record.rows.items()}
    t = rows["t_s"]
    err = np.sqrt((rows["x_m"] - rows["target_x"]) ** 2 + (rows["y_m"] - rows["target_y"]) ** 2
                  + (rows["z_m"] - rows["target_z"]) ** 2)
    # The stream's stretches from the reference the law was given: moving, then standing still (the hold).
    tx, ty, tz = rows["target_x"], rows["target_y"], rows["target_z"]
    # (the take-off's reference is one point: the first change is the stream's leg starting)
    moved = np.r_[False, (np.diff(tx) != 0) | (np.diff(ty) != 0) | (np.diff(tz) != 0)]
    flying, held = t[moved][0], t[moved][-1]  # the first and the last change of the reference
    stopped = res.stopped_at_s
    assert stopped is not None and flying < held < stopped - 1.0
    stream = (t > flying + 1.0) & (t < held)
    # Tracking the streamed reference: the lockstep mission of the same circle keeps 20 mm RMS / 41 mm max
    # (config/scenarios/paths/circle.yaml); streamed at 50 Hz in wall time, each target is stamped on
    # arrival, up to one 20 ms period off the planner's clock (40 mm at 2 m/s, shaped by the prefilter):
    # bounds 30 mm RMS and 100 mm max (measured 17 mm / 63 mm).
    rms = float(np.sqrt(np.mean(err[stream] ** 2)))
    assert rms < 0.03 and float(err[stream].max()) < 0.10, (rms, float(err[stream].max()))
    # The circle was really flown: the reference went round 3 m from its centre at up to 2 m/s.
    xy = np.column_stack([rows["target_x"][stream], rows["target_y"][stream]])
    radius = np.hypot(*(xy - xy.mean(axis=0)).T)
    assert np.ptp(xy[:, 0]) > 5.5 and np.ptp(xy[:, 1]) > 5.5 and abs(np.median(radius) - 3.0) < 0.2
    # The hold: the planner went quiet for 1.5 s before landing; 0.5 s later (timeout_s) the reference stood
    # still at the last target received until the law stopped.
    quiet = (t > held) & (t < stopped)
    assert quiet.sum() > 50  # ≥ 0.5 s at 100 Hz
    # Nothing outside the limits was commanded: the setpoints' rates within the limits, the tilt bounded.
    for key, lim in (("p_rad_s", 3.84), ("q_rad_s", 3.84), ("r_rad_s", 3.49)):
        assert float(np.abs(rows[key]).max()) <= lim + 1e-9
    assert float(np.arccos(np.cos(rows["roll_rad"]) * np.cos(rows["pitch_rad"])).max()) < math.radians(35)
