"""The autopilot's own controller as a baseline (``--controller autopilot``, issue 19): the daemon streams the mission's
reference as SET_POSITION_TARGET_LOCAL_NED and the mock's emulated position control (sitl_mock/position_control.py)
flies it, in lockstep, on both personalities.

The tracking bound is the mock's position loop's own behaviour, derived here from its gains: with the reference's
position, velocity and acceleration all fed forward, what is left of the figure-eight's error comes from two terms of
the cascade PX4 (and the mock, for both personalities) flies — the velocity loop's D term acts on the *measured*
acceleration (``- K_d v̇``: it opposes the very acceleration the feed-forward asks for), and the P-only attitude loop
tilts the thrust with a lag τ = 1 / ATT_P. Per axis, with e = r − p, a_sp = a_ff + K_v (K_p e + ė) + K_i (K_p ∫e + e)
− K_d p̈ and p̈ = a_sp / (τ s + 1):

    E(s) / R(s) = s² (τ s + K_d) / (s² (τ s + 1 + K_d) + (K_v + K_i / s)(K_p + s))

evaluated at the figure-eight's two harmonics (x: A at ω, y: A/2 at 2ω). The rate loop, the motors and the linear
drag are left out (faster or small against these two): the measured RMS must come within ±30 % of it.
"""

from __future__ import annotations

import asyncio
import base64
import itertools
import math
from pathlib import Path
from typing import Any

import pytest

from offboard import frames
from offboard.cli import main
from offboard.conf import ConfigError
from offboard.control.types import Reference
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.mission import Figure8
from offboard.daemon.outcome import StopCause
from offboard.daemon.output import AutopilotOutput, make_output
from offboard.daemon.position_target import IDLE_TYPE_MASK, MAV_FRAME_LOCAL_NED, PVA_TYPE_MASK, encode, position_target
from offboard.daemon.setpoint import UnsafeSetpoint
from offboard.demo import fly_mock
from offboard.hil.judge import judge_recording
from offboard.hil.runner import LAW_ONLY_METRICS
from offboard.hil.scenario import HIL_DIR, load_scenario
from offboard.mavlink.codec import MavCodec
from offboard.recording.reader import LogError, McapRecording
from offboard.replay.mcap_replay import replay_recording
from offboard.scenario import load_scenario as load_paper_scenario
from offboard.trajectory.limits import Limits
from sitl_mock.config import load_mock_config

SETTINGS = load_daemon_settings(sets=["controller.variant=autopilot"])
LIMITS = Limits.from_settings(SETTINGS)
AUTOPILOT = ({"controller": {"variant": "autopilot"}}, "the test: --controller autopilot")


# -- the target ------------------------------------------------------------------------------------------------------
def test_a_reference_goes_out_in_ned_as_mavsdks_position_velocity_acceleration_setpoint() -> None:
    # ENU: 1 m east, 2 m north, 3 m up, moving east 0.5 / south 0.3 / up 0.2, accelerating, heading east (ENU yaw 0).
    ref = Reference(pos_enu_m=(1.0, 2.0, 3.0), yaw_rad=0.0, vel_enu_m_s=(0.5, -0.3, 0.2),
                    acc_enu_m_s2=(0.1, 0.2, -0.3), yaw_rate_rad_s=0.4)
    sp = position_target(ref, LIMITS)
    assert sp.coordinate_frame == MAV_FRAME_LOCAL_NED == 1
    assert sp.type_mask == PVA_TYPE_MASK == 2048  # only the yaw rate ignored (MAVSDK sends it as 0)
    assert sp.pos_ned_m == (2.0, 1.0, -3.0)  # north, east, down
    assert sp.vel_ned_m_s == (-0.3, 0.5, -0.2)
    assert sp.acc_ned_m_s2 == (0.2, 0.1, 0.3)
    assert sp.yaw_ned_rad == pytest.approx(math.pi / 2, abs=1e-15)  # east is 90° clockwise from north
    assert sp.yaw_rate_ned_rad_s == 0.0
    # ENU yaw π (west) → NED −π/2 wrapped into (−π, π].
    assert position_target(Reference((0.0, 0.0, 1.0), math.pi), LIMITS).yaw_ned_rad == pytest.approx(-math.pi / 2)
    # On the wire, field for field (pymavlink encodes floats as float32).
    msg = encode(MavCodec(1, 191).mav, sp, 1, 1, 12_345)
    assert (msg.coordinate_frame, msg.type_mask, msg.time_boot_ms, msg.target_system) == (1, 2048, 12_345, 1)
    assert (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz) == pytest.approx((2.0, 1.0, -3.0, -0.3, 0.5, -0.2))
    assert (msg.afx, msg.afy, msg.afz, msg.yaw) == pytest.approx((0.2, 0.1, 0.3, math.pi / 2))


@pytest.mark.parametrize(("ref", "why"), [
    (Reference((math.nan, 0.0, 2.0), 0.0), "non-finite"),
    (Reference((0.0, 0.0, 2.0), math.inf), "non-finite"),
    (Reference((0.0, 0.0, 2.0), 0.0, vel_enu_m_s=(0.0, math.nan, 0.0)), "non-finite"),
    (Reference((150.0, 0.0, 2.0), 0.0), "geofence"),  # the default box is ±100 m
    (Reference((0.0, 0.0, 60.0), 0.0), "geofence"),  # … and 50 m up
    (Reference((0.0, 0.0, 2.0), 0.0, vel_enu_m_s=(4.0, 4.0, 0.0)), "daemon.limits"),  # 5.66 m/s > 5
    (Reference((0.0, 0.0, 2.0), 0.0, acc_enu_m_s2=(0.0, 0.0, -3.5)), "daemon.limits"),  # down 3.5 > 3 m/s²
])
def test_a_target_that_must_not_be_sent_is_refused(ref: Reference, why: str) -> None:
    with pytest.raises(UnsafeSetpoint, match=why):
        position_target(ref, LIMITS)


def test_the_stage_per_autopilot() -> None:
    stage = make_output(SETTINGS)
    assert isinstance(stage, AutopilotOutput)
    assert stage.send_period_s == pytest.approx(1 / 50)  # daemon.position_target.rate_hz
    assert not stage.needs_guid_thrust  # GUID_OPTIONS is SET_ATTITUDE_TARGET's, left alone
    stage.configure("px4")
    assert stage.idle is not None and stage.idle.type_mask == IDLE_TYPE_MASK  # a zero velocity keeps OFFBOARD's stream
    assert stage.idle.vel_ned_m_s == (0.0, 0.0, 0.0) and not stage.needs_autopilot_takeoff
    stage.configure("ardupilot")
    assert stage.idle is None and stage.needs_autopilot_takeoff  # nothing before NAV_TAKEOFF's lift-off


def test_only_an_autopilot_can_fly_the_autopilot_variant() -> None:
    with pytest.raises(ConfigError, match="no autopilot here"):
        load_paper_scenario(sets=["controller.variant=autopilot"])


# -- flights ---------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """(DemoRun, recording) of a scenario flown by the autopilot's own control on a personality, once per module."""
    cache: dict[tuple[str, str], tuple[Any, Path]] = {}

    def get(personality: str, scenario: str) -> tuple[Any, Path]:
        if (personality, scenario) not in cache:
            sc = load_scenario(HIL_DIR / f"{scenario}.yaml")
            path = tmp_path_factory.mktemp(f"{personality}-{scenario}") / "flight.mcap"
            run = asyncio.run(fly_mock(personality, sc.mission, mock_overrides=[(sc.mock, sc.path)],
                                       offboard_overrides=[(sc.offboard, sc.path), AUTOPILOT], record=path,
                                       command="offboard hil run"))
            cache[(personality, scenario)] = (run, path)
        return cache[(personality, scenario)]

    return get


def _sent(path: Path) -> list[tuple[float, Any]]:
    """Every frame the daemon sent (its setpoints), decoded, with its send time (vehicle time)."""
    codec = MavCodec(255, 190)
    return [(m.data["t_s"], msg) for m in McapRecording(path).messages(("/mavlink/out",))
            for msg in codec.decode(base64.b64decode(m.data["data"]), True)]


CASES = [(p, s) for p in ("px4", "ardupilot") for s in ("takeoff-hover", "figure8")]


@pytest.mark.parametrize(("personality", "scenario"), CASES)
def test_the_baseline_flies_the_mission_to_completion(flights: Any, personality: str, scenario: str) -> None:
    run, _ = flights(personality, scenario)
    r = run.result
    assert r.stop.cause is StopCause.MISSION_COMPLETE, r.reason
    assert r.handover.confirmed and r.handover.mode == ("AUTO.LAND" if personality == "px4" else "LAND")
    assert r.handover.disarmed and run.metrics["landed"] and run.metrics["disarmed"]
    segments = [e for _, e in run.mission_log if e.endswith(" done")]
    assert len(segments) == len(load_scenario(HIL_DIR / f"{scenario}.yaml").mission.segments)


@pytest.mark.parametrize(("personality", "scenario"), CASES)
def test_the_commanded_stream_is_well_formed(flights: Any, personality: str, scenario: str) -> None:
    run, path = flights(personality, scenario)
    r = run.result
    sent = _sent(path)
    assert sent and {m.get_type() for _, m in sent} == {"SET_POSITION_TARGET_LOCAL_NED"}  # no attitude target
    fence = SETTINGS.daemon.geofence
    for t, m in sent:
        assert m.coordinate_frame == MAV_FRAME_LOCAL_NED and m.target_system == 1 and m.target_component == 1
        values = (m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw, m.yaw_rate)
        assert all(math.isfinite(v) for v in values)
        if t >= r.offboard_start_s:  # offboard control: position + velocity + acceleration + yaw
            assert m.type_mask == PVA_TYPE_MASK
            assert fence.contains(frames.ned_to_enu((m.x, m.y, m.z)))
        else:  # before it (PX4 only: its stream must be live before OFFBOARD): a zero velocity, nothing else
            assert personality == "px4" and m.type_mask == IDLE_TYPE_MASK and (m.vx, m.vy, m.vz) == (0.0, 0.0, 0.0)
    # 50 Hz of vehicle time, every interval (the loop ticks at 100 Hz: every other tick sends).
    boot = [m.time_boot_ms for _, m in sent]
    assert {b - a for a, b in itertools.pairwise(boot)} == {20}
    assert len([t for t, _ in sent if t >= r.offboard_start_s]) > 50 * 15  # the whole flight, streamed
    # The recording carries what was commanded, target for target.
    recorded = list(McapRecording(path).messages(("/position_target",)))
    assert [(d.data["time_boot_ms"], d.data["type_mask"]) for d in recorded] == [(b, m.type_mask) for (_, m), b in
                                                                                 zip(sent, boot)]
    # The mock took every target as valid; ArduCopter ignores (no ACK) those that reach it in LAND before the
    # daemon's confirmation of the mode stops the stream.
    assert set(run.mock.counters.ignored_setpoints) <= ({"not in GUIDED"} if personality == "ardupilot" else set())


def test_arducopter_takes_off_on_nav_takeoff_and_the_stream_starts_off_the_ground(flights: Any) -> None:
    run, path = flights("ardupilot", "takeoff-hover")
    r = run.result
    assert r.link_stats is not None and r.link_stats.commands.get("MAV_CMD_NAV_TAKEOFF:ACCEPTED") == 1
    assert not any(k.startswith("MAV_CMD_NAV_TAKEOFF:") and not k.endswith(":ACCEPTED") for k in r.link_stats.commands)
    assert r.guid_options is None and run.mock.personality.param("GUID_OPTIONS") == 0  # not touched
    # Nothing was sent before offboard control, which starts once the vehicle is off the ground (GUIDED would
    # hold a target on the ground at idle, and one sent in the spool-up would cancel the take-off).
    sent = _sent(path)
    assert r.offboard_start_s is not None and min(t for t, _ in sent) >= r.offboard_start_s
    assert r.record.rows["z_m"][0] > 0.0  # the mock rests at z = 0 (exact state): already climbing
    # The PX4 sequence has none of this: OFFBOARD takes off on the first position target above it.
    px4 = flights("px4", "takeoff-hover")[0].result
    assert px4.link_stats is not None and not any(k.startswith("MAV_CMD_NAV_TAKEOFF") for k in px4.link_stats.commands)


@pytest.mark.parametrize("personality", ["px4", "ardupilot"])
def test_the_hover_holds_within_the_scenarios_mock_band(flights: Any, personality: str) -> None:
    # takeoff-hover's mock band (1 cm, calm air, exact state): a loop that converges is inside it — the autopilot's
    # cascade has velocity integrators, and nothing disturbs it.
    run, _ = flights(personality, "takeoff-hover")
    (seg,) = _segments(run, "takeoff-hover")
    assert seg["rms_position_error_m"] <= 0.01


def _segments(run: Any, scenario: str) -> list[dict[str, Any]]:
    from offboard.hil.runner import hil_metrics

    sc = load_scenario(HIL_DIR / f"{scenario}.yaml")
    return hil_metrics(dict(run.metrics), run.result, sc.mission, run.mission_log, (3.84, 3.84, 1.5), False, [])[
        "segments"]


def predicted_figure8_rms_m(personality: str, seg: Figure8) -> float:
    """The steady RMS tracking error of the mock's position loop on *seg* (module docstring)."""
    pc = load_mock_config(personality, vehicle="quad-x").position_control
    kp, kv, ki, kd, tau = pc.pos_p_xy, pc.vel_p_xy, pc.vel_i_xy, pc.vel_d_xy, 1.0 / pc.att_p[0]

    def ratio(w: float) -> float:
        s = 1j * w
        return abs(s * s * (tau * s + kd) / (s * s * (tau * s + 1 + kd) + (kv + ki / s) * (kp + s)))

    w = 2 * math.pi / seg.period_s
    ex, ey = seg.amplitude_m * ratio(w), 0.5 * seg.amplitude_m * ratio(2 * w)
    return math.sqrt((ex * ex + ey * ey) / 2)


@pytest.mark.parametrize("personality", ["px4", "ardupilot"])
def test_the_figure8_tracks_as_the_mocks_position_loop_predicts(flights: Any, personality: str) -> None:
    run, _ = flights(personality, "figure8")
    fig = load_scenario(HIL_DIR / "figure8.yaml").mission.segments[1]
    assert isinstance(fig, Figure8)
    track = _segments(run, "figure8")[1]
    predicted = predicted_figure8_rms_m(personality, fig)
    assert 0.1 < predicted < 0.3  # PX4 0.20 m, ArduCopter's gains 0.16 m: the D term and the attitude lag
    assert track["rms_tracking_error_steady_m"] == pytest.approx(predicted, rel=0.3)
    assert track["max_speed_m_s"] >= 1.8  # it flew the 2 m/s figure


def test_the_recording_is_judged_with_the_same_metrics(flights: Any) -> None:
    # offboard hil judge on the baseline's recording: the position metrics from /vehicle/state + /control/reference
    # are the live ones; the law-only metrics are unavailable, their criteria not judged.
    run, path = flights("px4", "figure8")
    res = judge_recording(path, str(HIL_DIR / "figure8.yaml"))
    live = _segments(run, "figure8")
    for i in (0, 1, 2):
        for key in ("rms_tracking_error_m", "rms_tracking_error_steady_m", "rms_position_error_m"):
            if key in live[i]:
                assert res["metrics"]["segments"][i][key] == pytest.approx(live[i][key], rel=1e-9), (i, key)
    assert res["controller"] == "autopilot"
    assert {c["metric"] for c in res["not_judged"]} == {"max_commanded_tilt_rad", "mission_rate_effort_rms_rad_s",
                                                         "rate_saturation_fraction"}
    assert all(res["metrics"][k] is None for k in LAW_ONLY_METRICS)
    assert {c["metric"] for c in res["checks"]}.isdisjoint(c["metric"] for c in res["not_judged"])
    with pytest.raises(LogError, match="nothing to replay"):
        replay_recording(path)


def test_hil_run_flies_and_judges_three_controllers_side_by_side(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    import json

    out = tmp_path / "out"
    rc = main(["hil", "run", str(HIL_DIR / "takeoff-hover.yaml"), "--controller", "robust", "--controller", "pid",
               "--controller", "autopilot", "--jobs", "2", "--no-plots", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    res = json.loads((out / "results.json").read_text())
    assert [r["controller"] for r in res["results"]] == ["robust", "pid", "autopilot"] and res["passed"] == 3
    by = {r["controller"]: r for r in res["results"]}
    ap = by["autopilot"]
    assert {c["metric"] for c in ap["not_judged"]} == {"max_commanded_tilt_rad", "mission_rate_effort_rms_rad_s",
                                                        "rate_saturation_fraction"}
    assert all(not r["not_judged"] for c, r in by.items() if c != "autopilot")
    assert ap["metrics"]["rate_effort_rms_rad_s"] is None and by["pid"]["metrics"]["rate_effort_rms_rad_s"] is not None
    assert ap["metrics"]["hover_rms_error_worst_m"] <= 0.01
    # Each flight's recording is judged again (recording_check), the autopilot's too (it has no law columns):
    # the hover metrics recomputed from its MCAP are the live ones.
    for r in by.values():
        live = [s for s in r["metrics"]["segments"] if s.get("rms_position_error_m") is not None]
        again = [s for s in r["recording"]["segments"] if s is not None]
        assert live and len(again) == len(live), r["recording"]
        for a, b in zip(again, live):
            assert a["rms_position_error_m"] == pytest.approx(b["rms_position_error_m"], rel=1e-6, abs=1e-9)
    report = (out / "report.md").read_text()
    assert "| scenario | robust | pid | autopilot |" in report
    (row,) = [line for line in report.splitlines() if line.startswith("| takeoff-hover | **")]
    assert row.count("**PASS**") == 3
