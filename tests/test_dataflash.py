"""ArduPilot DataFlash logs (.bin, text .log): offboard info, replay and plot, and damaged input.

Synthetic logs (always; written by offboard.replay.synthetic_dataflash, read only by pymavlink's
DFReader) have known content; the real ArduCopter SITL log in ../shared/sitl is used when present.
Expected values are computed here from what was written, by the frame formulas written out
(ENU = (E, N, −D); roll, −pitch, π/2 − yaw), not by the code under test.
"""

from __future__ import annotations

import itertools
import json
import math
import random
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap_checks import validate_recording
from shared_files import SHARED, shared_or_skip

from offboard.cli import main
from offboard.info import log_info
from offboard.recording.reader import McapRecording
from offboard.recording.series import recording_series
from offboard.replay import detect_format, run_replay
from offboard.replay.synthetic import _truth
from offboard.replay.synthetic_dataflash import write_synthetic_dataflash

REAL = SHARED / "sitl" / "ardupilot-hil-session.BIN"
NO_PREFILTER = ["controller.prefilter.enabled=false"]
XKF1_LEN = struct.calcsize("<QBhhHfffffffhhhi") + 3
DT = 0.05  # the synthetic log's 20 Hz


def real() -> Path:
    return shared_or_skip(REAL)


@pytest.fixture(scope="module")
def binlog(tmp_path_factory):
    p = tmp_path_factory.mktemp("df") / "synthetic.bin"
    return p, write_synthetic_dataflash(p)


@pytest.fixture(scope="module")
def replayed(binlog, tmp_path_factory):
    path, _ = binlog
    out = tmp_path_factory.mktemp("dfr") / "replay.mcap"
    return run_replay(path, out=out, sets=NO_PREFILTER), out


def _states(out: Path) -> dict[float, dict]:
    return {round(m.data["t_s"], 6): m.data for m in McapRecording(out).messages(("/vehicle/state",))}


def _expected_state(t: float) -> tuple[list[float], list[float], list[float], list[float]]:
    """The synthetic vehicle at log time t (s after t0) in ENU/FLU, by the formulas, not frames.py."""
    (n, e, d), (vn, ve, vd), (r, p, y), (pr, qr, rr) = _truth(t)
    roll, pitch, yaw = r, -p, math.atan2(math.sin(math.pi / 2 - y), math.cos(math.pi / 2 - y))
    q, rz = -qr, -rr  # FRD → FLU body rates
    tp = math.tan(pitch)
    rates = [pr + math.sin(roll) * tp * q + math.cos(roll) * tp * rz, math.cos(roll) * q - math.sin(roll) * rz,
             (math.sin(roll) * q + math.cos(roll) * rz) / math.cos(pitch)]
    return [e, n, -d], [ve, vn, -vd], [roll, pitch, yaw], rates


def _xyz(d: dict, keys=("x", "y", "z")) -> list[float]:
    return [d[k] for k in keys]


# -- format detection ---------------------------------------------------------------------------
def test_detect_format_by_content(binlog, tmp_path):
    path, _ = binlog
    assert detect_format(path) == "dataflash"
    text = tmp_path / "t.log"
    write_synthetic_dataflash(text, text=True, duration_s=1.0)
    assert detect_format(text) == "dataflash"
    renamed = tmp_path / "flight.tlog"
    renamed.write_bytes(path.read_bytes())
    assert detect_format(renamed) == "dataflash"  # by content, whatever the name


# -- replay: the state --------------------------------------------------------------------------
def test_replayed_state_is_the_logged_estimate_converted(binlog, replayed):
    _, c = binlog
    r, out = replayed
    states = _states(out)
    assert r["states"] == len(states) == c.estimates == 216
    assert r["problems"] == [] and r["warnings"] == [] and r["usable"]
    assert r["estimate_from"].startswith("XKF1 core 0 (primary), attitude {'XKQ': 216}, body rates RATE")
    assert r["skipped"] == {"XKF1 of core 1 (not the primary)": c.estimates}  # core 1 is 100 m off
    for t_us in c.times_us:
        st = states[round(t_us * 1e-6, 6)]
        pos, vel, eul, rates = _expected_state(t_us * 1e-6 - c.t0_s)
        np.testing.assert_allclose(_xyz(st["pos_enu_m"]), pos, atol=2e-6)  # float32 in the log
        np.testing.assert_allclose(_xyz(st["vel_enu_m_s"]), vel, atol=2e-6)
        np.testing.assert_allclose(_xyz(st["euler_rad"], ("roll", "pitch", "yaw")), eul, atol=2e-6)
        np.testing.assert_allclose(_xyz(st["euler_rate_rad_s"], ("roll", "pitch", "yaw")), rates, atol=2e-6)


def test_without_xkq_the_attitude_is_xkf1s_euler_angles(tmp_path):
    p = tmp_path / "noq.bin"
    c = write_synthetic_dataflash(p, quaternion=False)
    out = tmp_path / "o" / "replay.mcap"
    r = run_replay(p, out=out)
    assert r["estimate_from"].startswith("XKF1 core 0 (primary), attitude {'XKF1 Euler': 216}")
    states = _states(out)
    for t_us in c.times_us[::7]:
        _, _, eul, _ = _expected_state(t_us * 1e-6 - c.t0_s)
        got = _xyz(states[round(t_us * 1e-6, 6)]["euler_rad"], ("roll", "pitch", "yaw"))
        np.testing.assert_allclose(got, eul, atol=math.radians(0.0051))  # logged in 0.01° steps


@pytest.mark.parametrize("text", [False, True])
def test_ekf2_logs_take_the_same_path(tmp_path, text):
    p = tmp_path / ("ekf2.log" if text else "ekf2.bin")
    c = write_synthetic_dataflash(p, ekf2=True, text=text)
    out = tmp_path / "o" / "replay.mcap"
    r = run_replay(p, out=out)
    assert r["problems"] == [] and r["states"] == c.estimates == 216
    assert r["estimate_from"].startswith("NKF1 core 0 (primary), attitude {'NKQ': 216}")
    t_us = c.times_us[50]
    pos, _, eul, _ = _expected_state(t_us * 1e-6 - c.t0_s)
    st = _states(out)[round(t_us * 1e-6, 6)]
    np.testing.assert_allclose(_xyz(st["pos_enu_m"]), pos, atol=2e-6)
    np.testing.assert_allclose(_xyz(st["euler_rad"], ("roll", "pitch", "yaw")), eul, atol=2e-6)
    d = log_info(p)
    assert d["estimate"]["message"] == "NKF1" and d["estimate"]["samples"] == 216


def test_text_log_replays_like_the_binary_one(replayed, tmp_path):
    r_bin, out_bin = replayed
    text = tmp_path / "synthetic.log"
    write_synthetic_dataflash(text, text=True)
    out = tmp_path / "t" / "replay.mcap"
    r = run_replay(text, out=out, sets=NO_PREFILTER)
    assert r["encoding"] == "text" and r["read_by"] == "message by message"
    assert r["problems"] == [] and r["warnings"] == []
    assert r["states"] == r_bin["states"] and r["segment_count"] == r_bin["segment_count"]
    assert r["compared_setpoints"] == r_bin["compared_setpoints"]
    a, b = _states(out), _states(out_bin)
    assert a.keys() == b.keys()
    for k in list(a)[::10]:
        np.testing.assert_allclose(_xyz(a[k]["pos_enu_m"]), _xyz(b[k]["pos_enu_m"]), atol=2e-6)


def test_units_are_the_logs_own(tmp_path):
    """PSCN/E/D logged in cm (FMTU multiplier 0.01, as older ArduCopters) give the same reference in m;
    without any FMTU the documented units are assumed and the states are the same."""
    refs = {}
    for name, kw in (("m", {}), ("cm", {"psc_in_cm": True}), ("none", {"units": False})):
        p = tmp_path / f"{name}.bin"
        write_synthetic_dataflash(p, **kw)
        out = tmp_path / name / "replay.mcap"
        r = run_replay(p, out=out, sets=NO_PREFILTER)
        assert r["problems"] == [] and r["reference_from"]["PSCN/PSCE/PSCD target"] == 90
        series, _ = recording_series(out)
        late = (series["t_s"] >= 36.1) & (series["t_s"] < 40.0)
        refs[name] = np.column_stack([series[f"ref_{k}"][late] for k in "xyz"])
        np.testing.assert_allclose(refs[name], np.tile([2.0, 1.0, 0.5], (late.sum(), 1)), atol=1e-5)


# -- replay: segments, events, the vehicle's and our setpoints -----------------------------------
def test_segments_follow_gaps_modes_and_arming(binlog, replayed):
    _, c = binlog
    r, out = replayed
    assert [(round(s["t_s"], 2), s["segment"], s["why"]) for s in r["segments"]] == [
        (30.0, "('GUIDED', True)", "start"), (34.2, "('GUIDED', True)", "gap of 1.250 s"),
        (36.05, "('LAND', True)", "mode change"), (40.05, "('LAND', False)", "mode change")]
    assert r["gaps"] == c.gaps == 1 and r["time_went_back"] == 0 and r["resets"] == 4
    # The log starts armed: its only ARM is the disarm at 40.0005 s.
    assert r["armed_at_start"] is True and r["arming_from"] == "ARM"
    assert r["arming"] == [{"t_s": pytest.approx(40.0005), "armed": False, "method": 13, "forced": False}]
    assert [(m["mode"], m["from_s"]) for m in r["modes"]] == [("GUIDED", 30.0), ("LAND", pytest.approx(36.0005))]
    assert r["mode_messages"] == len(c.modes) == 3  # GUIDED twice (logged again at the start), LAND
    rec = McapRecording(out)
    events = [(m.data["kind"], m.data["text"]) for m in rec.messages(("/events",))]
    assert ("mode", "LAND (GCS_COMMAND)") in events and ("arming", "disarmed (method 13)") in events
    assert ("event", "NOT_LANDED") in events and ("event", "DISARMED") in events
    assert ("param", "MOT_THST_HOVER = 0.35") in events and ("statustext", "Disarming motors") in events


def test_logged_targets_beside_ours_and_the_comparison_with_guia(binlog, replayed):
    _, c = binlog
    r, out = replayed
    counts, rec = validate_recording(out)
    assert rec.problems == []
    assert counts["/vehicle/setpoint"] == counts["/vehicle/rates"] == counts["/vehicle/attitude_setpoint"] == c.rate
    assert counts["/vehicle/guided_target"] == c.guia and counts["/vehicle/servo_output"] == c.rate
    assert counts["/setpoint"] == counts["/control/signals"] == counts["/vehicle/state"] == r["states"]
    assert r["vehicle_setpoints"] == c.rate
    # The vehicle's rate target (RATE.RDes = R + 5 deg/s) and attitude target (ATT.DesRoll = Roll + 1°).
    for m in list(rec.messages(("/vehicle/setpoint",)))[:5]:
        t = m.data["t_s"] - c.t0_s
        assert m.data["body_rates_frd_rad_s"]["p"] == pytest.approx(_truth(t)[3][0] + math.radians(5.0), abs=1e-6)
        assert m.data["thrust_norm"] == pytest.approx(0.4)
    for m in list(rec.messages(("/vehicle/attitude_setpoint",)))[:5]:
        assert m.data["roll_des_enu_flu_rad"] == pytest.approx(_truth(m.data["t_s"] - c.t0_s)[2][0]
                                                               + math.radians(1.0), abs=1e-6)
    # GUIA (what the vehicle accepted: 2, −1.5, 0.5 deg/s FRD, thrust 0.45) is compared with our setpoint
    # at each step that has one at most gap_s old (and not newer than the step).
    guia_t = sorted(m.data["t_s"] for m in rec.messages(("/vehicle/guided_target",)))
    ours = {round(m.data["t_s"], 6): m.data for m in rec.messages(("/setpoint",))}
    diffs = []
    for t, sp in ours.items():
        if any(0 <= t - g <= 0.5 for g in guia_t):
            rates = sp["body_rates_frd_rad_s"]
            diffs.append(max(abs(sp["thrust_norm"] - 0.45), abs(rates["p"] - math.radians(2.0)),
                             abs(rates["q"] - math.radians(-1.5)), abs(rates["r"] - math.radians(0.5))))
    assert r["compared_setpoints"] == len(diffs) == 104
    assert r["max_abs_setpoint_diff"] == pytest.approx(max(diffs), rel=1e-6)


def test_position_controller_target_is_the_reference_in_land(replayed):
    r, out = replayed
    assert r["reference_from"] == {"hold segment start": 126, "PSCN/PSCE/PSCD target": 90}
    series, _ = recording_series(out)
    t = series["t_s"]
    land = (t >= 36.0) & (t < 40.5)  # PSC* logged 36-40 s, fresh for 0.5 s more
    ref = np.column_stack([series[f"ref_{k}"] for k in "xyz"])
    np.testing.assert_allclose(ref[land], np.tile([2.0, 1.0, 0.5], (land.sum(), 1)), atol=1e-5)  # NED (1, 2, −0.5)
    assert not np.isclose(ref[~land], [2.0, 1.0, 0.5], atol=1e-3).all(axis=1).any()  # the hold elsewhere
    np.testing.assert_allclose(series["ref_yaw"][land], series["yaw_rad"][land], atol=1e-9)  # its own yaw


def test_sitl_truth_beside_the_estimate(binlog, replayed):
    _, c = binlog
    r, out = replayed
    truth = r["sim_truth"]
    assert truth["steps"] == r["states"] and truth["frame"] == "ENU from the EKF origin"
    # SIM2 is from SITL's home; the offset to the origin comes from SIM's lat/lon (1e-7° steps: ~1 cm each).
    np.testing.assert_allclose(truth["home_to_origin_ned_m"], c.home_to_origin_ned_m, atol=1e-3)
    n, e, d = c.pos_err_ned_m
    np.testing.assert_allclose(truth["pos_err_m"]["mean"], [e, n, -d], atol=1e-3)
    vn, ve, vd = c.vel_err_ned_m_s
    np.testing.assert_allclose(truth["vel_err_m_s"]["mean"], [ve, vn, -vd], atol=1e-6)
    np.testing.assert_allclose(truth["att_err_deg"]["mean"], [c.roll_err_deg, 0.0, 0.0], atol=1e-4)
    rows = list(McapRecording(out).messages(("/sim/truth",)))
    assert len(rows) == truth["steps"]


def test_reboot_in_the_log_starts_a_new_segment(tmp_path):
    p = tmp_path / "reboot.bin"
    c = write_synthetic_dataflash(p, reboot=True)
    r = run_replay(p, out=tmp_path / "o" / "replay.mcap")
    assert r["time_went_back"] == r["reboots"] == 1
    assert r["states"] == c.estimates == 216 + c.extra["reboot_estimates"]
    assert r["segments"][-1]["why"] == "time went back by 36.950 s"  # from 41.95 s to 5 s


# -- info -----------------------------------------------------------------------------------------
def test_info_summarizes_the_log(binlog, capsys):
    path, c = binlog
    d = log_info(path)
    assert d["format"] == "dataflash" and d["encoding"] == "binary" and d["problems"] == [] and not d["damaged"]
    for name, n in c.extra["records"].items():
        assert d["message_types"][name] == n, name
    assert d["message_types"]["FMT"] == len(c.extra["records"]) + 1  # one per type, and FMT's own
    assert d["duration_s"] == pytest.approx((c.times_us[-1] - c.times_us[0]) * 1e-6 + 0.00125 + 0.0, abs=0.03)
    assert d["firmware"] == "ArduCopter V4.7.0-dev (synthetic)" and d["frame"] == "QUAD/X"
    assert d["estimate"] == {"message": "XKF1", "primary_core": 0, "samples": 216, "rate_hz": pytest.approx(20.0),
                             "span_s": pytest.approx(11.95)}
    assert d["gap_count"] == 1 and d["gaps"][0]["t_s"] == pytest.approx(32.95) and d["gaps"][0]["gap_s"] == \
        pytest.approx(1.25)
    assert [m["mode"] for m in d["modes"]] == ["GUIDED", "LAND"] and d["armed_at_start"] is True
    hover = d["parameters"]["MOT_THST_HOVER"]
    assert hover["first"] == pytest.approx(0.39) and hover["value"] == pytest.approx(0.35)
    assert hover["changes"] == [[35.0, pytest.approx(0.35)]]
    assert d["parameters"]["GUID_OPTIONS"]["value"] == 8 and "SIM_SPEEDUP" not in d["parameters"]
    assert d["parameter_count"] == 15 and d["sim_truth"] is True
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "modes over time (2): GUIDED 30.00-36.00 s, LAND 36.00-end" in text
    assert "MOT_THST_HOVER   0.39, 0.35 at 35.00 s" in text
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["estimate"]["samples"] == 216


# -- damaged input ----------------------------------------------------------------------------------
def test_truncated_log_is_a_warning_and_every_complete_message_is_used(binlog, tmp_path, capsys):
    path, c = binlog
    data = path.read_bytes()
    cut_at = len(data) // 2 + 7
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[:cut_at])
    for strict, code in ((False, 0), (True, 2)):
        out = tmp_path / f"s{strict}" / "replay.mcap"
        assert main(["replay", str(cut), "--out", str(out), *(["--strict"] if strict else [])]) == code
        err = capsys.readouterr().err
        assert "partial message at the end" in err and "truncated" in err and "Traceback" not in err
        r = json.loads((out.parent / "replay.json").read_text())
        assert r["problems"] == [] and len(r["warnings"]) == 1
        assert r["states"] == sum(e <= cut_at for e in c.estimate_end_bytes)
    assert main(["info", str(cut)]) == 0 and main(["info", str(cut), "--strict"]) == 2


def test_corrupt_block_is_exit_2_and_only_its_messages_are_lost(binlog, tmp_path, capsys):
    path, c = binlog
    data = bytearray(path.read_bytes())
    rng = random.Random(7)
    for k, at in enumerate((len(data) // 3, 2 * len(data) // 3)):
        block = bytes(rng.randrange(256) for _ in range(300)) if k else bytes(range(150)) * 2
        data[at:at + 300] = block
    p = tmp_path / "corrupt.bin"
    p.write_bytes(bytes(data))
    out = tmp_path / "c" / "replay.mcap"
    assert main(["replay", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "corrupt" in err and "Traceback" not in err
    r = json.loads((out.parent / "replay.json").read_text())
    # An XKF1 whose header the block overwrote is lost; one with only its fields overwritten still parses
    # (DataFlash has no checksum): used if its values are in range. A false header may take one more.
    hit = sum(1 for e in c.estimate_end_bytes for at in (len(data) // 3, 2 * len(data) // 3)
              if at - 3 < e - XKF1_LEN < at + 300)
    assert c.estimates - hit - 2 <= r["states"] <= c.estimates - hit


def _fmt_record(tid: int, length: int, name: str, fmt: str, cols: str) -> bytes:
    return b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", tid, length, name.encode(), fmt.encode(), cols.encode())


@pytest.mark.parametrize("case, inserted, message", [
    # An FMT with Length 0: pymavlink's Python indexer loops forever on its message.
    ("length 0", _fmt_record(200, 0, "BAD", "Q", "TimeUS") + b"\xa3\x95\xc8" + bytes(8), "FMT messages refused"),
    # A format character DFReader does not know: its constructor raises.
    ("bad char", _fmt_record(201, 12, "BADC", "QX", "TimeUS,X") + b"\xa3\x95\xc9" + bytes(9), "Unsupported format"),
    # XKF1's type redefined: DFReader raises (KeyError) building its index.
    ("redefinition", _fmt_record(44, 15, "ZZZ", "QI", "TimeUS,A"), "index failed"),
    # A header of a type without FMT: DFReader's index stops there (the rest is lost to recv_match).
    ("unknown type", b"\xa3\x95\xfe" + bytes(20), "index stopped"),
])
def test_corrupt_formats_do_not_hang_or_lose_the_log(binlog, tmp_path, capsys, case, inserted, message):
    path, c = binlog
    data = path.read_bytes()
    at = data.index(b"\xa3\x95", len(data) // 2)
    p = tmp_path / "bad.bin"
    p.write_bytes(data[:at] + inserted + data[at:])
    out = tmp_path / "o" / "replay.mcap"
    assert main(["replay", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    r = json.loads((out.parent / "replay.json").read_text())
    assert r["states"] == c.estimates  # nothing but the inserted bytes lost
    assert main(["info", str(p)]) == 2


@pytest.mark.parametrize("content, message", [
    (b"", "empty file"), (bytes(range(256)) * 4, "not a DataFlash log"), (b"\xa3\x95\x80", "nothing to replay")])
def test_empty_unknown_or_headless_bin_is_exit_2(tmp_path, capsys, content, message):
    p = tmp_path / "x.bin"
    p.write_bytes(content)
    for args in (["replay", str(p), "--out", str(tmp_path / "o" / "r.mcap")], ["info", str(p)]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
    assert message in err or main(["replay", str(p), "--out", str(tmp_path / "o" / "r.mcap")]) == 2


def test_damaged_text_log(tmp_path, capsys):
    p = tmp_path / "t.log"
    c = write_synthetic_dataflash(p, text=True)
    lines = p.read_bytes().split(b"\n")
    k = len(lines) // 2
    lines[k] = b"XKF1, 12\xff\xfe, 0, garbage"  # not UTF-8
    lines[k + 40] = b"ATT, 123, one, two, three, four, five, six, seven"  # numbers that are not
    lines[k + 80] = b"NOPE, 1, 2, 3"  # an unknown type
    lines[k + 120:k + 120] = [b"\x00" * 40] * 1500  # more garbage lines than Python's recursion limit
    bad = tmp_path / "bad.log"
    bad.write_bytes(b"\n".join(lines))
    out = tmp_path / "b" / "replay.mcap"
    assert main(["replay", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "corrupt" in err
    r = json.loads((out.parent / "replay.json").read_text())
    assert c.estimates - 2 <= r["states"] <= c.estimates
    # Cut inside a line: that line is not used (its numbers may be cut too); a warning, exit code 0.
    data = p.read_bytes()
    cut = tmp_path / "cut.log"
    cut.write_bytes(data[:data.index(b"\nXKF1", len(data) // 2) + 30])
    assert main(["replay", str(cut), "--out", str(tmp_path / "c" / "r.mcap")]) == 0
    assert "the last line has no end" in capsys.readouterr().err


# -- plot -----------------------------------------------------------------------------------------
def test_plot_a_bin_makes_the_figures_of_a_replay(binlog, replayed, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    path, _ = binlog
    _, out = replayed
    assert main(["plot", str(path), "--out", str(tmp_path / "direct")]) == 0
    assert "replayed" in capsys.readouterr().out
    assert main(["plot", str(out), "--out", str(tmp_path / "from_mcap")]) == 0
    direct = {p.name for p in (tmp_path / "direct").iterdir()}
    assert direct == {p.name for p in (tmp_path / "from_mcap").iterdir()}
    assert {"fig1_position.png", "fig2_attitude.png", "fig3_thrust.png", "fig_offboard_setpoints.png",
            "fig5_trajectory_3d.png", "fig6_disturbance_translation.png", "fig_loop_timing.png"} <= direct


# -- the real ArduCopter SITL log (when ../shared/sitl is present) ---------------------------------
@pytest.fixture(scope="module")
def real_replay(tmp_path_factory):
    out = tmp_path_factory.mktemp("real") / "replay.mcap"
    return run_replay(real(), out=out), out


def test_real_log_info():
    d = log_info(real())
    assert d["problems"] == [] and d["warnings"] == [
        "2 stray bytes at the end (a partial message header): truncated — the logger stopped mid-write or the "
        "file was cut; every complete message was used"]
    assert len(d["message_types"]) == 71 and d["messages"] == 316842 and d["message_types"]["XKF1"] == 3402
    assert d["firmware"] == "ArduCopter V4.7.0-dev (2598e9d4)" and d["frame"] == "QUAD/PLUS"
    assert 170.0 < d["duration_s"] < 170.2
    assert d["estimate"]["samples"] == 1701 and d["estimate"]["rate_hz"] == pytest.approx(10.0, abs=0.01)
    assert d["gap_count"] == 0 and d["time_went_back"] == 0 and d["sim_truth"]
    # Four GUIDED flights, each ending in LAND; armed at the start (the log starts at arming).
    assert [m["mode"] for m in d["modes"]] == ["GUIDED", "LAND"] * 4
    assert d["armed_at_start"] is True and [a["armed"] for a in d["arming"]] == [False, True] * 3 + [False]
    p = d["parameters"]
    assert p["MOT_THST_HOVER"]["value"] == pytest.approx(0.39) and p["MOT_THST_EXPO"]["value"] == pytest.approx(0.65)
    assert p["GUID_OPTIONS"]["value"] == 8 and p["ATC_RATE_R_MAX"]["value"] == 0
    assert p["ATC_ACCEL_R_MAX"]["value"] == 110000


def test_real_log_replay_matches_an_independent_reading(real_replay):
    """The replayed states against XKF1 / MODE read here with plain pymavlink and converted by hand."""
    from pymavlink import DFReader, mavutil

    r, out = real_replay
    assert r["problems"] == [] and len(r["warnings"]) == 1 and r["states"] == 1701
    assert r["segment_count"] == 12 and r["gaps"] == 0 and r["reboots"] == 0
    raw = DFReader.DFReader_binary(str(real()))
    xkf1, modes = {}, []
    while (m := raw.recv_match(type=["XKF1", "MODE"])) is not None:
        if m.get_type() == "XKF1" and m.C == 0:
            xkf1[round(m.TimeUS * 1e-6, 6)] = m
        elif m.get_type() == "MODE":
            modes.append((m.TimeUS * 1e-6, mavutil.mode_mapping_acm[m.ModeNum]))
    states = _states(out)
    assert states.keys() == xkf1.keys()
    for t, m in list(xkf1.items())[::17]:
        st = states[t]
        np.testing.assert_allclose(_xyz(st["pos_enu_m"]), [m.PE, m.PN, -m.PD], atol=1e-9)
        np.testing.assert_allclose(_xyz(st["vel_enu_m_s"]), [m.VE, m.VN, -m.VD], atol=1e-9)
        roll, pitch, yaw = (math.degrees(v) for v in _xyz(st["euler_rad"], ("roll", "pitch", "yaw")))
        # From XKQ; XKF1 has the same angles in 0.01° steps.
        assert abs(roll - m.Roll) < 0.0101 and abs(-pitch - m.Pitch) < 0.0101
        assert abs((90.0 - yaw - m.Yaw + 180.0) % 360.0 - 180.0) < 0.0101
    merged = [modes[0]] + [b for a, b in itertools.pairwise(modes) if b[1] != a[1]]
    assert [(m["mode"], round(m["from_s"], 6)) for m in r["modes"]] == [(n, round(t, 6)) for t, n in merged]


def test_real_log_estimate_against_sitl_truth(real_replay):
    """ArduPilot's EKF3 against SITL's truth: centimetre-level over the flights, a few mm of spread in hover.
    A wrong frame (axes, signs, the 9.6 cm from SITL's home to the EKF origin) would show in metres or cm."""
    r, out = real_replay
    truth = r["sim_truth"]
    assert truth["steps"] == 1700 and truth["frame"] == "ENU from the EKF origin"
    assert truth["home_to_origin_ned_m"][2] == pytest.approx(0.0955, abs=0.003)
    assert max(truth["pos_err_m"]["rms"]) < 0.03 and max(truth["vel_err_m_s"]["rms"]) < 0.04
    assert max(truth["att_err_deg"]["rms"][:2]) < 0.3 and truth["att_err_deg"]["rms"][2] < 1.5
    rec = McapRecording(out)
    est = {round(m.data["t_s"], 6): _xyz(m.data["pos_enu_m"]) for m in rec.messages(("/vehicle/state",))}
    rows = [m.data for m in rec.messages(("/sim/truth",))]
    hover = np.array([np.subtract(est[round(d["t_s"], 6)], [d["x_enu_m"], d["y_enu_m"], d["z_enu_m"]]) for d in rows
                      if math.hypot(d["vx_enu_m_s"], d["vy_enu_m_s"], d["vz_enu_m_s"]) < 0.05 and d["z_enu_m"] > 0.5])
    assert len(hover) > 200
    assert np.abs(hover.mean(axis=0)).max() < 0.025 and hover.std(axis=0).max() < 0.02


def test_real_log_damaged_copies(tmp_path, capsys):
    data = real().read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[:int(len(data) * 0.6)])
    out = tmp_path / "a" / "replay.mcap"
    assert main(["replay", str(cut), "--out", str(out)]) == 0
    assert "partial message at the end" in capsys.readouterr().err
    r = json.loads((out.parent / "replay.json").read_text())
    assert 0.55 * 1701 < r["states"] < 0.65 * 1701 and r["problems"] == []
    bad = bytearray(data)
    bad[len(bad) // 2:len(bad) // 2 + 4096] = random.Random(3).randbytes(4096)
    corrupt = tmp_path / "corrupt.bin"
    corrupt.write_bytes(bytes(bad))
    out = tmp_path / "b" / "replay.mcap"
    assert main(["replay", str(corrupt), "--out", str(out)]) == 2
    assert "Traceback" not in capsys.readouterr().err
    r = json.loads((out.parent / "replay.json").read_text())
    assert 1701 - 3 <= r["states"] <= 1701
