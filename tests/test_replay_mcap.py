"""Exact replay of our own recordings (the daemon contract in offboard.replay.mcap_replay)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
from mcap_checks import validate_recording

from offboard.cli import main
from offboard.conf import build, to_plain
from offboard.daemon.config import DaemonSettings, load_daemon_settings
from offboard.recording import LogError, McapRecording, Recorder
from offboard.replay import run_replay
from offboard.replay.mcap_replay import replay_recording
from offboard.replay.synthetic import record_synthetic_flight

TICKS, PREROLL = 400, 20


@pytest.fixture(scope="module")
def settings():
    return load_daemon_settings()


@pytest.fixture(scope="module", params=[True, False], ids=["stream", "datagram"])
def flight(request, tmp_path_factory, settings):
    path = tmp_path_factory.mktemp("flight") / "flight.mcap"
    counts = record_synthetic_flight(path, settings, ticks=TICKS, preroll_ticks=PREROLL, stream=request.param)
    return path, counts


def test_resolved_config_round_trips_through_to_plain(settings):
    data = json.loads(json.dumps(to_plain(settings)))
    assert build(DaemonSettings, data) == settings


def test_same_config_reproduces_every_setpoint_bit_for_bit(flight, tmp_path):
    path, n = flight
    assert n.stepped == TICKS - PREROLL  # the state is complete from the first tick on
    out = tmp_path / "out" / "replay.mcap"
    r = run_replay(path, out=out)
    assert r["max_abs_setpoint_diff"] == 0.0
    assert r["max_abs_diff_by_component"] == {"thrust_norm": 0.0, "p_frd_rad_s": 0.0, "q_frd_rad_s": 0.0,
                                              "r_frd_rad_s": 0.0}
    assert r["compared_setpoints"] == n.stepped == r["states"] == r["setpoints"]
    assert r["recorded_setpoints"] == n.setpoints == TICKS
    assert r["ticks"] == TICKS
    assert r["state_mismatches"] == 0 and r["state_time_mismatches"] == 0
    assert r["chunks_read"] == n.chunks
    assert r["skipped"] == {"other system 7": r["frames_skipped"]}
    assert r["config_changes"] == {} and r["problems"] == []
    report = json.loads((out.parent / "replay.json").read_text())
    for key in ("frames_read", "frames_skipped", "states", "setpoints", "max_abs_setpoint_diff", "duration_s"):
        assert key in report
    assert report["max_abs_setpoint_diff"] == 0.0
    assert abs(report["duration_s"] - (TICKS - 1) / 100.0) < 1e-9
    # OUT: the replayed setpoints beside the recorded ones, identical; no diff rows (all zero).
    rec = McapRecording(out)
    msgs = list(rec.messages())
    new = [m.data for m in msgs if m.topic == "/setpoint"]
    old = [m.data for m in msgs if m.topic == "/recorded/setpoint"]
    assert len(new) == n.stepped and len(old) == TICKS
    assert not any(m.topic == "/replay/diff" for m in msgs)
    validate_recording(out)


def test_changed_gain_changes_the_setpoints_and_writes_them_beside(flight, tmp_path):
    path, n = flight
    out = tmp_path / "gain" / "replay.mcap"
    recorded_c = load_daemon_settings().controller.gains.x.c  # the synthetic flight flew the defaults
    assert recorded_c != 2.0
    r = run_replay(path, out=out, sets=["controller.gains.x.c=2.0"])
    assert r["config_changes"] == {"controller.gains.x.c": [recorded_c, 2.0]}
    assert r["max_abs_setpoint_diff"] > 1e-3
    assert r["compared_setpoints"] == n.stepped
    rec = McapRecording(out)
    topics = {}
    for m in rec.messages():
        topics[m.topic] = topics.get(m.topic, 0) + 1
    assert topics["/setpoint"] == n.stepped and topics["/recorded/setpoint"] == TICKS
    assert topics["/control/signals"] == n.stepped and topics["/recorded/control/signals"] == n.stepped
    assert 0 < topics["/replay/diff"] <= n.stepped
    assert rec.config()["controller"]["gains"]["x"]["c"] == 2.0


def test_cli_replay_prints_the_comparison(flight, tmp_path, capsys):
    path, _ = flight
    assert main(["replay", str(path), "--out", str(tmp_path / "c" / "r.mcap"), "--set", "controller.gains.z.c=5"]) == 0
    text = capsys.readouterr().out
    assert "max |Δsetpoint|" in text and "controller.gains.z.c: 3.0 → 5" in text


def test_truncated_recording_still_replays_what_is_there_exactly(flight, tmp_path, capsys):
    path, _ = flight
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * 0.6)])
    r = replay_recording(cut)
    assert r["truncated"] and r["problems"]
    assert r["max_abs_setpoint_diff"] == 0.0 or r["compared_setpoints"] == 0
    assert main(["replay", str(cut), "--out", str(tmp_path / "t" / "r.mcap")]) == 2
    assert "truncated" in capsys.readouterr().err


def test_recording_without_config_is_a_clear_error(tmp_path, capsys):
    p = tmp_path / "noconf.mcap"
    with Recorder(p) as rec:
        rec.event(0.0, "x", "y")
    with pytest.raises(LogError, match=r"no config\.json"):
        replay_recording(p)
    assert main(["replay", str(p), "--out", str(tmp_path / "o.mcap")]) == 2
    err = capsys.readouterr().err
    assert "no config.json" in err and "Traceback" not in err


def test_bad_set_on_a_recording_is_exit_2(flight, tmp_path, capsys):
    path, _ = flight
    assert main(["replay", str(path), "--out", str(tmp_path / "o.mcap"), "--set", "controller.gains.x.cc=1"]) == 2
    assert "unknown key 'cc'" in capsys.readouterr().err


def test_a_real_sitl_recording_of_the_old_defaults_is_the_exact_telemetry_tuning() -> None:
    """The robust hover flown against real PX4 SIH with the defaults of its day: replayed with the
    exact-telemetry profile every setpoint is reproduced exactly (the profile *is* those defaults), and
    with today's defaults (`--config config/daemon/defaults.yaml`, a partial newer section) it loads
    and commands calmer rates open loop (1.27 → about 0.6 rad/s RMS on the recorded states)."""
    import numpy as np

    from offboard.recording.series import recording_series
    from offboard.scenario import CONFIG_DIR

    path = Path(__file__).resolve().parents[2] / "shared" / "sitl" / "px4-sih-hover-2p5-30-robust.mcap"
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/sitl is optional)")
    out = Path(tempfile.mkdtemp()) / "exact.mcap"
    r = run_replay(path, out=out, sets=["tuning=exact-telemetry"])
    assert r["config_changes"] == {"tuning": [None, "exact-telemetry"]}
    assert r["max_abs_setpoint_diff"] == 0.0 and r["compared_setpoints"] > 3900

    def effort(p: Path) -> float:
        s, _ = recording_series(p)
        m = np.isfinite(s["p_rad_s"])
        return float(np.sqrt(np.mean(s["p_rad_s"][m] ** 2 + s["q_rad_s"][m] ** 2 + s["r_rad_s"][m] ** 2)))

    today = Path(tempfile.mkdtemp()) / "today.mcap"
    r2 = run_replay(path, out=today, config=CONFIG_DIR / "daemon" / "defaults.yaml")
    assert r2["max_abs_setpoint_diff"] > 0.1
    assert effort(path) > 1.2 and effort(today) < 0.7
