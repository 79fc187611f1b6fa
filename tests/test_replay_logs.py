"""Open-loop replay of .tlog and .ulg logs, offboard info / plot, and bad input.

Synthetic logs (always) have known content; the real logs in ../shared/logs are used when present.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap_checks import validate_recording
from shared_files import SHARED, shared_or_skip

from offboard.cli import main
from offboard.info import log_info
from offboard.recording.series import recording_series
from offboard.replay import run_replay
from offboard.replay.synthetic import write_synthetic_tlog, write_synthetic_ulog

REAL_TLOG = SHARED / "logs" / "arducopter-flight.tlog"
REAL_ULOG = SHARED / "logs" / "px4-cubeorange-small.ulg"
real = shared_or_skip


@pytest.fixture(scope="module")
def tlog(tmp_path_factory):
    p = tmp_path_factory.mktemp("tlog") / "synthetic.tlog"
    return p, write_synthetic_tlog(p)


@pytest.fixture(scope="module")
def ulog(tmp_path_factory):
    p = tmp_path_factory.mktemp("ulog") / "synthetic.ulg"
    return p, write_synthetic_ulog(p)


def _validate_all(path: Path) -> dict[str, int]:
    counts, rec = validate_recording(path)
    assert rec.problems == []
    return dict(counts)


# -- tlog ---------------------------------------------------------------------------------------
def test_synthetic_tlog_replay_reports_exactly_what_was_generated(tlog, tmp_path):
    path, c = tlog
    out = tmp_path / "r" / "replay.mcap"
    r = run_replay(path, out=out)
    assert r["frames_read"] == c.frames
    assert r["skipped"] == {"other system 2 (no HEARTBEAT)": c.other_vehicle_frames,
                            "other system 255 (GCS)": c.gcs_frames,
                            "before the vehicle's first HEARTBEAT": c.before_heartbeat}
    assert r["frames_skipped"] == c.other_vehicle_frames + c.gcs_frames + c.before_heartbeat
    assert r["messages_used"]["ATTITUDE"] == c.attitude
    assert r["messages_used"]["LOCAL_POSITION_NED"] == c.position
    assert r["states"] == r["setpoints"] == c.steppable
    assert r["skipped_steps"] == {"attitude stale": c.position - c.steppable}
    # One start, one gap (1.2 s without telemetry), one mode change (OFFBOARD → POSCTL).
    assert [s["why"].split(" of ")[0] for s in r["segments"]] == ["start", "gap", "mode change"]
    assert r["gaps"] == c.gaps and r["resets"] == 3
    assert r["vehicle_system"] == 1 and r["autopilot"] == "px4"
    assert r["max_abs_setpoint_diff"] is None and r["problems"] == []
    assert abs(r["duration_s"] - c.duration_s) < 1e-5
    saved = json.loads((out.parent / "replay.json").read_text())
    assert saved["states"] == c.steppable
    counts = _validate_all(out)
    assert counts["/setpoint"] == counts["/control/signals"] == counts["/vehicle/state"] == c.steppable
    assert counts["/vehicle/rates"] == c.attitude


def test_tlog_info_counts_systems_and_types(tlog):
    path, c = tlog
    d = log_info(path)
    assert d["frames"] == c.frames and d["frames_bad"] == 0
    assert d["systems"]["1"]["heartbeat"] == "quadrotor, px4"
    assert d["systems"]["255"]["messages"] == c.gcs_frames
    assert d["systems"]["2"]["messages"] == c.other_vehicle_frames + c.before_heartbeat
    assert d["message_types"]["ATTITUDE"] == c.attitude + c.other_vehicle_frames + c.before_heartbeat


def test_truncated_and_corrupt_tlog_use_what_they_can(tlog, tmp_path, capsys):
    path, c = tlog
    data = path.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[:len(data) // 2 + 7])
    # Ending inside a frame is a warning (exit 0) — how a log ends whose recorder was not closed —
    # and exit code 2 with --strict; every complete frame is used either way.
    for strict, code in ((False, 0), (True, 2)):
        out = tmp_path / f"a{strict}" / "r.mcap"
        assert main(["replay", str(cut), "--out", str(out), *(["--strict"] if strict else [])]) == code
        err = capsys.readouterr().err
        assert "partial frame at the end" in err and "truncated" in err and "Traceback" not in err
        r = json.loads((out.parent / "replay.json").read_text())
        assert 0 < r["states"] < c.steppable
        assert r["problems"] == [] and len(r["warnings"]) == 1
    assert main(["info", str(cut)]) == 0 and "WARNING: partial frame" in capsys.readouterr().out
    assert main(["info", str(cut), "--strict"]) == 2
    bad = bytearray(data)
    bad[len(bad) // 3:len(bad) // 3 + 300] = bytes(range(150)) * 2
    corrupt = tmp_path / "corrupt.tlog"
    corrupt.write_bytes(bytes(bad))
    assert main(["replay", str(corrupt), "--out", str(tmp_path / "b" / "r.mcap")]) == 2
    assert "framing lost" in capsys.readouterr().err
    r = json.loads((tmp_path / "b" / "replay.json").read_text())
    assert c.steppable - 20 < r["states"] < c.steppable  # only the frames in the damaged block are lost


def test_tlog_without_attitude_is_exit_2(tmp_path, capsys):
    from offboard.mavlink.codec import MavCodec

    veh = MavCodec(1, 1)
    frames = [veh.encode(veh.mav.heartbeat_encode(2, 12, 129, 6 << 16, 4, 3))]
    frames += [veh.encode(veh.mav.local_position_ned_encode(k * 100, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0)) for k in range(20)]
    p = tmp_path / "noatt.tlog"
    p.write_bytes(b"".join((1_700_000_000_000_000 + k * 100_000).to_bytes(8, "big") + f for k, f in enumerate(frames)))
    assert main(["replay", str(p), "--out", str(tmp_path / "o" / "r.mcap")]) == 2
    err = capsys.readouterr().err
    assert "no attitude" in err and "Traceback" not in err


@pytest.mark.parametrize("content, message", [(b"", "empty file"), (b"\x00" * 40, "not a recognized log")])
@pytest.mark.parametrize("command", ["replay", "info"])
def test_empty_or_unknown_file_is_exit_2(tmp_path, capsys, content, message, command):
    p = tmp_path / "x.tlog"
    p.write_bytes(content)
    args = [command, str(p)] + (["--out", str(tmp_path / "o.mcap")] if command == "replay" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


# -- ulog ---------------------------------------------------------------------------------------
def test_synthetic_ulog_replay(ulog, tmp_path):
    path, c = ulog
    out = tmp_path / "u" / "replay.mcap"
    r = run_replay(path, out=out)
    # Common time base: 100 Hz from 0 to the last position sample (5.98 s): 599 grid points. The
    # position (50 Hz) stops at 2.98 s for the gap and is older than 0.5 s from 3.49 to 3.79 s:
    # 31 grid points skipped; the step after them starts a new segment.
    assert r["grid_points"] == 599 and r["frames_skipped"] == 31
    assert r["states"] == r["setpoints"] == 599 - 31
    assert r["skipped"]["vehicle_local_position older than 0.5 s"] == 31
    assert [s["why"].split(":")[0] for s in r["segments"]] == ["start", "data gap", "mode change"]
    assert r["segments"][2]["segment"] == "('OFFBOARD', True)"
    assert r["frames_read"] == c.attitude + c.position + c.rates + c.rates_setpoint + c.status
    assert r["vehicle_setpoints"] == c.rates_setpoint and r["problems"] == []
    counts = _validate_all(out)
    assert counts["/vehicle/setpoint"] == c.rates_setpoint and counts["/setpoint"] == 568


def test_ulog_info_and_damaged_copies(ulog, tmp_path, capsys):
    path, c = ulog
    d = log_info(path)
    assert d["topics"]["vehicle_attitude"] == c.attitude and d["system"] == {"sys_name": "PX4"}
    data = path.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[:len(data) // 2 + 5])
    assert main(["replay", str(cut), "--out", str(tmp_path / "a" / "r.mcap")]) == 0  # a warning only
    assert "partial message at byte" in capsys.readouterr().err
    r = json.loads((tmp_path / "a" / "replay.json").read_text())
    assert 0 < r["states"] < 568 and r["problems"] == [] and "truncated" in r["warnings"][0]
    assert main(["replay", str(cut), "--strict", "--out", str(tmp_path / "a2" / "r.mcap")]) == 2
    assert "truncated" in capsys.readouterr().err
    bad = bytearray(data)
    bad[len(bad) // 2:len(bad) // 2 + 400] = bytes(range(200)) * 2
    corrupt = tmp_path / "corrupt.ulg"
    corrupt.write_bytes(bytes(bad))
    assert main(["replay", str(corrupt), "--out", str(tmp_path / "c" / "r.mcap")]) == 2
    err = capsys.readouterr().err
    assert "corrupt" in err and "Traceback" not in err
    r = json.loads((tmp_path / "c" / "replay.json").read_text())
    assert 250 < r["states"] < 568  # this log has no sync markers: what comes before the damage
    tiny = tmp_path / "tiny.ulg"
    tiny.write_bytes(data[:12])
    assert main(["replay", str(tiny), "--out", str(tmp_path / "b" / "r.mcap")]) == 2
    assert "pyulog cannot read it" in capsys.readouterr().err


def test_ulog_without_attitude_is_exit_2(tmp_path, capsys):
    p = tmp_path / "noatt.ulg"
    write_synthetic_ulog(p, with_attitude=False)
    assert main(["replay", str(p), "--out", str(tmp_path / "o" / "r.mcap")]) == 2
    err = capsys.readouterr().err
    assert "no vehicle_attitude" in err and "Traceback" not in err


# -- plot ---------------------------------------------------------------------------------------
def test_plot_a_replay_writes_the_paper_figures(tlog, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    path, _ = tlog
    out = tmp_path / "r" / "replay.mcap"
    run_replay(path, out=out)
    assert main(["plot", str(out), "--out", str(tmp_path / "fig")]) == 0
    names = {p.name for p in (tmp_path / "fig").iterdir()}
    assert {"fig1_position.png", "fig2_attitude.png", "fig3_thrust.png", "fig_offboard_setpoints.png",
            "fig5_trajectory_3d.png", "fig6_disturbance_translation.png", "fig_loop_timing.png"} <= names
    # A tlog itself: replayed open-loop (default configuration) first, then the same figures.
    assert main(["plot", str(path), "--out", str(tmp_path / "fig2")]) == 0
    assert "replayed" in capsys.readouterr().out
    assert {p.name for p in (tmp_path / "fig2").iterdir()} == names


# -- real logs (when ../shared/logs is present) --------------------------------------------------
def test_real_arducopter_tlog(tmp_path, capsys):
    path = real(REAL_TLOG)
    out = tmp_path / "t" / "replay.mcap"
    # The file ends 19 bytes into a frame (its recorder stopped mid-write): a warning, exit 0, and
    # every complete frame is used.
    assert main(["replay", str(path), "--out", str(out)]) == 0
    assert "partial frame at the end (19 bytes)" in capsys.readouterr().err
    r = json.loads((out.parent / "replay.json").read_text())
    assert r["problems"] == [] and len(r["warnings"]) == 1
    assert r["frames_read"] == 76791
    assert r["skipped"] == {"other system 51 (no HEARTBEAT)": 2740, "other system 255 (GCS)": 1759,
                            "bad frame: bad CRC": 1314, "before the vehicle's first HEARTBEAT": 14}
    assert r["messages_used"]["ATTITUDE"] == 2829 and r["messages_used"]["LOCAL_POSITION_NED"] == 1161
    assert r["states"] == 1146 and r["vehicle_system"] == 1 and r["autopilot"] == "ardupilot"
    assert r["reboots"] == 1 and r["gaps"] > 0 and r["max_abs_setpoint_diff"] is None
    assert 1376 < r["duration_s"] < 1378
    d = log_info(path)
    assert d["systems"]["1"]["heartbeat"] == "quadrotor, ardupilot" and d["frames"] == 76791


def test_real_px4_ulog(tmp_path):
    path = real(REAL_ULOG)
    out = tmp_path / "u" / "replay.mcap"
    assert main(["replay", str(path), "--out", str(out)]) == 0
    r = json.loads((out.parent / "replay.json").read_text())
    assert r["states"] == 650 and r["frames_skipped"] == 0 and r["problems"] == []
    assert r["vehicle_setpoints"] == 319 and r["body_rates_from"] == "vehicle_angular_velocity"
    assert 6.4 < r["duration_s"] < 6.6
    assert r["position_xy_invalid_steps"] == 650  # this log has no horizontal position fix
    _validate_all(out)
    d = log_info(path)
    assert d["system"]["sys_name"] == "PX4" and d["topics"]["vehicle_attitude"] == 1298


def test_real_logs_damaged_copies(tmp_path, capsys):
    # The tlog has LOCAL_POSITION_NED only from 461 s to 1037 s of its 1377 s: cut it at 60 %.
    for src, frac in ((real(REAL_TLOG), 0.6), (real(REAL_ULOG), 0.5)):
        data = src.read_bytes()
        cut = tmp_path / f"cut{src.suffix}"
        cut.write_bytes(data[:int(len(data) * frac)])
        assert main(["replay", str(cut), "--strict", "--out", str(tmp_path / src.suffix[1:] / "r.mcap")]) == 2
        err = capsys.readouterr().err
        assert "truncated" in err and "Traceback" not in err
        r = json.loads((tmp_path / src.suffix[1:] / "replay.json").read_text())
        assert r["states"] > 0


def test_tlog_with_our_setpoints_is_compared_and_the_vehicles_recorded(tmp_path):
    p = tmp_path / "sp.tlog"
    c = write_synthetic_tlog(p, with_setpoints=True)
    out = tmp_path / "o" / "replay.mcap"
    r = run_replay(p, out=out)
    assert r["vehicle_setpoints"] == c.extra["attitude_target"]
    # Ours stream at 20 Hz from t = 0.015 s: every step has one less than 0.5 s old but the first (t = 0).
    assert r["compared_setpoints"] == r["states"] - 1 and isinstance(r["max_abs_setpoint_diff"], float)
    counts = _validate_all(out)
    assert counts["/vehicle/setpoint"] == c.extra["attitude_target"]


# -- logged references (POSITION_TARGET_LOCAL_NED, trajectory_setpoint) ---------------------------
NO_PREFILTER = ["controller.prefilter.enabled=false"]

def _ref_after(out: Path, t_from_s: float, gap_s: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(ref rows [x, y, z, yaw] ENU/FLU at or after *t_from_s*, the rows before it), from the
    replay's signals (replayed with the reference prefilter off, so the law's reference is the
    logged one as is). Rows in *gap_s* (the data gap and 0.2 s after it, where the first states
    may come before the first fresh target: the held start of the new segment) are left out."""
    series, _ = recording_series(out)
    ref = np.column_stack([series[f"ref_{c}"] for c in ("x", "y", "z", "yaw")])
    t = series["t_s"]
    late = (t >= t_from_s) & ~((t >= gap_s[0]) & (t < gap_s[1] + 0.2))
    return ref[late], ref[t < t_from_s]


@pytest.mark.parametrize("mask, yaw_used", [(0b0000_1001_1111_1000, True), (0b0000_1101_1111_1000, False)])
def test_tlog_position_target_is_the_reference(tmp_path, mask, yaw_used):
    """The vehicle's POSITION_TARGET_LOCAL_NED (NED x=1, y=2, z=-3, yaw 0.5) becomes the law's
    reference in ENU/FLU: (2, 1, 3), yaw π/2 − 0.5 — or, with the yaw bit set in type_mask, the
    vehicle's own yaw; before the first target the reference is the held start."""
    p = tmp_path / "pt.tlog"
    c = write_synthetic_tlog(p, position_target=(1, mask, 1.0, 2.0, -3.0, 0.5), position_target_from_s=2.0)
    out = tmp_path / "o" / "replay.mcap"
    r = run_replay(p, out=out, sets=NO_PREFILTER)
    assert r["messages_used"]["POSITION_TARGET_LOCAL_NED"] == c.extra["position_target"] > 0
    # Vehicle time = t + 1 s in this log (time_boot_ms = 1000 + 1000 t); its data gap is 5.0-6.2 s.
    late, early = _ref_after(out, 3.0, (6.0, 7.2))
    assert len(late) > 20 and len(early) > 20
    np.testing.assert_allclose(late[:, :3], np.tile([2.0, 1.0, 3.0], (len(late), 1)), atol=1e-6)
    if yaw_used:
        np.testing.assert_allclose(late[:, 3], math.pi / 2 - 0.5, atol=1e-6)
    else:
        series, _ = recording_series(out)
        late_yaw, _ = _ref_after(out, 3.0, (6.0, 7.2))
        t = series["t_s"]
        own = series["yaw_rad"][(t >= 3.0) & ~((t >= 6.0) & (t < 7.4))]
        np.testing.assert_allclose(late_yaw[:, 3], own, atol=1e-9)
    assert not np.allclose(early[:, :3], [2.0, 1.0, 3.0])  # the hold, not the target


def test_tlog_position_target_in_another_frame_or_without_position_is_not_used(tmp_path):
    for i, (frame, mask) in enumerate(((8, 0b0000_1001_1111_1000), (1, 0b0000_1001_1111_1111))):
        p = tmp_path / f"pt{i}.tlog"
        write_synthetic_tlog(p, position_target=(frame, mask, 1.0, 2.0, -3.0, 0.5))
        out = tmp_path / f"o{i}" / "replay.mcap"
        run_replay(p, out=out, sets=NO_PREFILTER)
        late, _ = _ref_after(out, 3.0, (6.0, 7.2))
        assert not np.isclose(late[:, :3], [2.0, 1.0, 3.0], atol=1e-3).all(axis=1).any()


def test_ulog_trajectory_setpoint_is_the_reference(tmp_path):
    p = tmp_path / "ts.ulg"
    c = write_synthetic_ulog(p, trajectory_setpoint=(1.0, 2.0, -3.0, 0.5), trajectory_setpoint_from_s=1.0)
    out = tmp_path / "o" / "replay.mcap"
    r = run_replay(p, out=out, sets=NO_PREFILTER)
    assert r["reference_from"] == "position setpoint topic" and c.trajectory_setpoint > 0
    t_first = 20.0 + 1.0  # the log's t0_s + the topic's start
    late, early = _ref_after(out, t_first, (23.0, 23.8))  # the log's gap: 3.0-3.8 s after t0_s
    assert len(late) > 100 and len(early) > 50
    np.testing.assert_allclose(late, np.tile([2.0, 1.0, 3.0, math.pi / 2 - 0.5], (len(late), 1)), atol=1e-6)
    assert not np.allclose(early[:, :3], [2.0, 1.0, 3.0])
    # yaw NaN (not controlled): the vehicle's own yaw.
    p2 = tmp_path / "ts2.ulg"
    write_synthetic_ulog(p2, trajectory_setpoint=(1.0, 2.0, -3.0, math.nan))
    out2 = tmp_path / "o2" / "replay.mcap"
    run_replay(p2, out=out2, sets=NO_PREFILTER)
    series, _ = recording_series(out2)
    late2 = (series["t_s"] >= t_first) & ~((series["t_s"] >= 23.0) & (series["t_s"] < 24.0))
    np.testing.assert_allclose(series["ref_yaw"][late2], series["yaw_rad"][late2], atol=1e-6)
