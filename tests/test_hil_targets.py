"""The HIL harness on real targets: criteria per target kind and autopilot, not-applicable scenarios, the
autopilot detected as the flight's label, metrics computed from what the daemon knows, ``offboard hil
judge`` on recordings (the real SITL ones when ``../shared/sitl`` is present), and a real-time flight
against ``sitl-mock`` over UDP."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main
from offboard.conf import ConfigError
from offboard.hil.judge import judge_recording
from offboard.hil.runner import statustext_failsafes
from offboard.hil.scenario import HIL_DIR, MOCK_SETUP_KEYS, for_target, load_scenario, not_applicable
from offboard.metrics import effort_metrics, hover_segment_metrics
from sitl_mock.testing import free_port

SITL = Path(__file__).resolve().parents[2] / "shared" / "sitl"
BIN = Path(sys.executable).parent

BASE = """\
name: t
mission: hover-3m
criteria:
  landed: {equals: true, why: "it lands"}
  hover_rms_error_worst_m: {max: 0.01, why: "tight"}
"""


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# -- the scenario format -----------------------------------------------------------------------------------------

@pytest.mark.parametrize(("extra", "needle"), [
    ("targets: {simulator: {}}\n", "targets.simulator: unknown key 'simulator' (known: mock, sitl, vehicle)"),
    ("targets: {sitl: {critera: {}}}\n", "targets.sitl.critera: unknown key 'critera' (did you mean 'criteria'?)"),
    ("targets: {sitl: {px5: {}}}\n", "targets.sitl.px5: unknown key 'px5' (did you mean 'px4'?)"),
    ("targets: {sitl: {px4: {not_applicable: x}}}\n", "targets.sitl.px4.not_applicable: unknown key"),
    ("targets: {sitl: {criteria: {landd: {equals: true, why: w}}}}\n",
     "targets.sitl.criteria.landd: unknown metric 'landd' (did you mean 'landed'?)"),
    ("targets: {sitl: {ardupilot: {criteria: {landed: {equals: true}}}}}\n",
     "targets.sitl.ardupilot.criteria.landed.why: every criterion needs a one-line why"),
    ("targets: {sitl: {drop_criteria: {max_tilt_rad: gone}}}\n",
     "targets.sitl.drop_criteria.max_tilt_rad: scenario 's' has no criterion on 'max_tilt_rad'"),
    ("targets: {sitl: {drop_criteria: {landed: ''}}}\n", "targets.sitl.drop_criteria.landed: give the reason"),
    ("targets: {vehicle: {settle_tol_m: -1}}\n", "targets.vehicle.settle_tol_m: must be > 0"),
    ("targets: {vehicle: {not_applicable: 'no', settle_tol_m: 1}}\n",
     "targets.vehicle.settle_tol_m: the scenario is not applicable on this kind"),
    ("targets: {sitl: {criteria: {disturbance_estimate_rms_error: {max: 1, why: w}}}}\n",
     "targets.sitl.criteria.disturbance_estimate_rms_error: disturbance_estimate_rms_error needs the true "
     "disturbance, which only the mock knows"),
    ("mock: {wind_ned_m_s: [1, 0, 0]}\ntargets: {sitl: {criteria: {landed: {equals: true, why: w}}}}\n",
     "targets.sitl: the scenario is not applicable on sitl (needs the mock's injection (wind_ned_m_s)"),
    ("targets: {sitl: {drop_criteria: {landed: a, hover_rms_error_worst_m: b}}}\n",
     "targets.sitl: no criterion left to judge a flight by"),
])
def test_target_layers_are_loaded_strictly(tmp_path: Path, extra: str, needle: str) -> None:
    p = _write(tmp_path, BASE + extra)
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)
    assert needle in str(exc.value)


def test_a_criterion_needing_truth_is_refused_off_the_mock_only_where_the_scenario_flies(tmp_path: Path) -> None:
    # common criteria apply to every kind: refused, since the scenario flies on sitl and vehicle too
    p = _write(tmp_path, BASE + "  payload_recovery_time_s: {max: 2, why: w}\n")
    with pytest.raises(ConfigError, match=r"criteria.payload_recovery_time_s: .*a payload change is the mock's"):
        load_scenario(p)
    # a scenario with a mock section is not applicable off the mock: the same criterion is fine
    load_scenario(_write(tmp_path, BASE + "  payload_recovery_time_s: {max: 2, why: w}\n"
                                          "mock: {payload: [{t_s: 10, add_mass_pct: 10}]}\n", "m.yaml"))


def test_criteria_resolve_common_then_kind_then_autopilot(tmp_path: Path) -> None:
    p = _write(tmp_path, BASE + """\
targets:
  sitl:
    settle_tol_m: 0.2
    criteria:
      hover_rms_error_worst_m: {max: 0.1, why: "sitl"}
    px4:
      settle_tol_m: 0.4
      criteria:
        hover_rms_error_worst_m: {max: 0.2, why: "sitl px4"}
        rate_saturation_fraction: {max: 0.005, why: "added"}
    ardupilot:
      drop_criteria: {landed: "not on this one"}
""")
    sc = load_scenario(p)

    def crit(kind: str, autopilot: str | None) -> dict[str, tuple[float | None, str]]:
        r = for_target(sc, kind, autopilot)
        return {c.metric: (c.max, c.why) for c in r.criteria}

    assert crit("mock", "px4") == {"landed": (None, "it lands"), "hover_rms_error_worst_m": (0.01, "tight")}
    assert crit("sitl", "px4") == {"landed": (None, "it lands"), "hover_rms_error_worst_m": (0.2, "sitl px4"),
                                   "rate_saturation_fraction": (0.005, "added")}
    assert crit("sitl", "ardupilot") == {"hover_rms_error_worst_m": (0.1, "sitl")}
    assert crit("sitl", None) == {"landed": (None, "it lands"), "hover_rms_error_worst_m": (0.1, "sitl")}
    # settle band: the scenario's layers, else config/scenarios/target-kinds.yaml
    assert for_target(sc, "sitl", "px4").settle_tol_m == 0.4
    assert for_target(sc, "sitl", "ardupilot").settle_tol_m == 0.2
    assert for_target(sc, "mock", "px4").settle_tol_m == 0.05
    assert for_target(sc, "vehicle", "px4").settle_tol_m == 1.0
    plain = load_scenario(HIL_DIR / "takeoff-hover.yaml")
    assert for_target(plain, "sitl", "px4").settle_tol_m == 0.35
    assert for_target(plain, "sitl", "ardupilot").settle_tol_m == 0.05
    assert "target-kinds.yaml" in for_target(plain, "sitl", "px4").settle_why


def test_mock_injection_scenarios_are_not_applicable_off_the_mock() -> None:
    injected = {"paper-hover", "paper-hover-heading-held", "payload-30pct", "wind-gusts", "telemetry-blackout",
                "loss-latency"}
    for p in sorted(HIL_DIR.glob("*.yaml")):
        sc = load_scenario(p, validate=False)
        assert not_applicable(sc, "mock") is None
        for kind in ("sitl", "vehicle"):
            reason = not_applicable(sc, kind)
            assert (reason is not None) == (sc.name in injected), (sc.name, kind)
            if reason:
                assert "mock's injection" in reason
                listed = reason.split("injection (", 1)[1].split(")", 1)[0].split(", ")
                assert sorted(listed) == sorted(k for k in sc.mock if k not in MOCK_SETUP_KEYS), (reason, sc.mock)
    # every scenario flown off the mock says its sitl criteria and their why
    for p in sorted(HIL_DIR.glob("*.yaml")):
        sc = load_scenario(p, validate=False)
        if not_applicable(sc, "sitl") is None:
            for autopilot in ("px4", "ardupilot"):
                assert all(c.why for c in for_target(sc, "sitl", autopilot).criteria)


def test_explicit_not_applicable(tmp_path: Path) -> None:
    sc = load_scenario(_write(tmp_path, BASE + "targets: {vehicle: {not_applicable: 'SITL only: stalls a motor'}}\n"))
    assert not_applicable(sc, "vehicle") == "SITL only: stalls a motor"
    assert not_applicable(sc, "sitl") is None


# -- metrics ----------------------------------------------------------------------------------------------------

def test_hover_offset_and_wander_and_rate_saturation_share() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    # 3 mm steady offset north (ENU y) plus a 4 mm amplitude oscillation east (x): mean offset 3 mm, RMS about it
    # 4/sqrt(2) mm, RMS vs the target sqrt(3^2 + 8) mm
    s = {"t_s": t, "x_m": 0.004 * np.sin(2 * math.pi * 0.5 * t), "y_m": 0.003 + 0 * t, "z_m": 3.0 + 0 * t,
         "yaw_rad": 0 * t, "roll_rad": 0 * t, "pitch_rad": 0 * t, "u1_n": 0 * t, "thrust_norm": 0.5 + 0 * t,
         "roll_des_rad": 0 * t, "pitch_des_rad": 0 * t, "delta_hat_x": 0 * t, "delta_hat_y": 0 * t,
         "delta_hat_z": 0 * t, "delta_hat_roll": 0 * t, "delta_hat_pitch": 0 * t, "delta_hat_yaw": 0 * t}
    m = hover_segment_metrics(s, (0.0, 0.0, 3.0), 0.0, 0.0, 20.0, 5.0)
    assert m["mean_offset_m"] == pytest.approx(0.003, abs=1e-5)
    assert m["rms_about_mean_m"] == pytest.approx(0.004 / math.sqrt(2), rel=1e-3)
    assert m["rms_position_error_m"] == pytest.approx(math.sqrt(0.003 ** 2 + 0.004 ** 2 / 2), rel=1e-3)
    assert m["settle_time_s"] == 0.0 and m["settle_tol_m"] == 0.05  # the error is 3..5 mm throughout
    assert hover_segment_metrics(s, (0.0, 0.0, 3.0), 0.0, 0.0, 20.0, 5.0, settle_tol_m=0.0029)["settle_time_s"] is None
    # 7 of 1000 ticks with a body-rate command at its limit (yaw: 3.49 rad/s), the last 50 inside a window
    t = np.arange(0.0, 10.0, 0.01)
    r = np.zeros_like(t)
    r[[10, 20, 30, 960, 970, 980, 990]] = -3.49
    e = {"t_s": t, "flying": 1 + 0 * t, "thrust_norm": 0.5 + 0 * t, "thrust_sat": 0 * t, "tilt_sat": 0 * t,
         "p_rad_s": 0 * t, "q_rad_s": 0 * t, "r_rad_s": r}
    assert effort_metrics(e, (3.84, 3.84, 3.49))["rate_saturation_fraction"] == pytest.approx(0.007)
    assert effort_metrics(e, (3.84, 3.84, 3.49), (9.5, 10.0))["rate_saturation_fraction"] == pytest.approx(4 / 50)


def test_failsafes_a_url_target_announces() -> None:
    events = [(1.0, "STATUSTEXT Failsafe activated: no offboard signal"), (2.0, "STATUSTEXT Radio Failsafe Cleared"),
              (3.0, "STATUSTEXT EKF Failsafe"), (4.0, "mode AUTO.LOITER"), (5.0, "failsafe words outside STATUSTEXT")]
    assert statustext_failsafes(events) == ["1.000 Failsafe activated: no offboard signal", "3.000 EKF Failsafe"]


# -- runs ---------------------------------------------------------------------------------------------------------

def _junit_cases(path: Path) -> list[ET.Element]:
    return list(ET.parse(path).getroot().iter("testcase"))


def test_a_sitl_rehearsal_on_the_mock_skips_the_injection_scenarios(tmp_path: Path) -> None:
    """``--target mock --target-kind sitl``: flown on the mock, judged as a SITL; wind-gusts is not applicable
    (not flown, not failed, not passed): a distinct status in results.json, junit.xml and report.md, and the exit
    code ignores it."""
    out = tmp_path / "out"
    rc = main(["hil", "run", "takeoff-hover", "wind-gusts", "--controller", "robust", "--target-kind", "sitl",
               "--no-plots", "--no-record", "--out", str(out)])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    assert (res["flights"], res["flown"], res["passed"], res["failed"], res["not_applicable"]) == (2, 1, 1, 0, 1)
    by = {r["scenario"]: r for r in res["results"]}
    na = by["wind-gusts"]
    assert na["status"] == "not_applicable" and "wind_ned_m_s" in na["reason"] and na["checks"] == []
    assert not (Path(na["flight_dir"]) / "series.npz").exists()  # never flown
    flown = by["takeoff-hover"]
    assert flown["judged_as"]["target_kind"] == "sitl" and flown["judged_as"]["settle_tol_m"] == 0.35
    assert flown["autopilot"] == "px4" and Path(flown["flight_dir"]).name == "takeoff-hover--robust--px4"
    suite = ET.parse(out / "junit.xml").getroot().find("testsuite")
    assert suite is not None and suite.get("skipped") == "1" and suite.get("failures") == "0"
    cases = {c.get("classname"): c for c in _junit_cases(out / "junit.xml")}
    skipped = cases["hil.wind-gusts"].find("skipped")
    assert skipped is not None and "not applicable: needs the mock's injection" in skipped.get("message", "")
    assert cases["hil.takeoff-hover"].find("skipped") is None
    report = (out / "report.md").read_text()
    assert "| wind-gusts | **N/A** |" in report and "1 not applicable (not flown)" in report
    assert "Not applicable: needs the mock's injection" in report


@pytest.mark.slow
def test_judging_a_recorded_mock_flight_gives_the_live_metrics(tmp_path: Path) -> None:
    """The judge's metrics from the MCAP alone (the mock's truth from its recorded configuration) equal the live
    flight's: one code path for the mock, a URL and a recording."""
    out = tmp_path / "out"
    assert main(["hil", "run", "paper-hover", "--controller", "robust", "--no-plots", "--out", str(out)]) == 0
    (live,) = json.loads((out / "results.json").read_text())["results"]
    rec = Path(live["flight_dir"]) / "flight.mcap"
    again = judge_recording(rec, "paper-hover")
    assert again["status"] == "passed" and again["target_kind"] == "mock" and again["autopilot"] == "px4"
    lm, jm = live["metrics"], again["metrics"]
    for key in ("settle_time_s", "rms_position_error_m", "max_commanded_tilt_rad", "max_tilt_rad",
                "final_yaw_error_rad", "hover_rms_error_worst_m", "hover_offset_worst_m", "rate_effort_rms_rad_s",
                "mission_rate_effort_rms_rad_s", "rate_saturation_fraction", "thrust_effort_rms",
                "disturbance_estimate_max_error", "u1_mean_last_period_n", "mode_change_count", "landed", "disarmed"):
        assert jm[key] == pytest.approx(lm[key], rel=1e-9, abs=1e-12), key
    assert jm["disturbance_estimate_rms_error"] == pytest.approx(lm["disturbance_estimate_rms_error"], rel=1e-9)
    assert [c["passed"] for c in again["checks"]] == [c["passed"] for c in live["checks"]]
    assert jm["ndo_max_abs_error_after_5s"][:3] == pytest.approx(lm["ndo_max_abs_error_after_5s"][:3], rel=1e-9)
    assert set(jm["unavailable"]) == {"latency_p50_ms", "latency_p99_ms", "loop_jitter_ms"}  # wall-clock times


def test_judge_cli_errors_and_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hil", "judge", str(tmp_path / "none.mcap"), "takeoff-hover"]) == 2
    assert "none.mcap" in capsys.readouterr().err
    bad = _write(tmp_path, "not an mcap", "bad.mcap")
    assert main(["hil", "judge", str(bad), "takeoff-hover"]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


# -- the real SITL recordings (../shared/sitl, optional) ---------------------------------------------------------

#: recording → (scenario, --mission, README figures: mission rate effort rad/s, hover RMS vs the reference m or
#: figure-eight tracking RMS from half a lap m).
RECORDINGS = {
    "px4-sih-hover-2p5-30-robust": ("takeoff-hover", "hover-2p5-30", 1.29, 0.225),
    "px4-sih-hover-2p5-30-pid": ("takeoff-hover", "hover-2p5-30", 0.19, 0.268),
    "px4-sih-figure8-robust": ("figure8", None, 1.44, 0.218),
    "px4-sih-figure8-pid": ("figure8", None, 0.27, 0.878),
    "ardupilot-takeoff-hover-robust": ("takeoff-hover", None, 0.03, 0.0199),
    "ardupilot-takeoff-hover-pid": ("takeoff-hover", None, 0.01, 0.0581),
    "ardupilot-figure8-robust": ("figure8", None, 0.53, 0.0246),
    "ardupilot-figure8-pid": ("figure8", None, 0.36, 0.1145),
}


def _recording(name: str) -> Path:
    p = SITL / f"{name}.mcap"
    if not p.exists():
        pytest.skip(f"{p} not present (../shared/sitl is optional)")
    return p


@pytest.fixture(scope="module")
def judged() -> dict[str, dict]:
    return {name: judge_recording(_recording(name), sc, kind="sitl", mission=mission)
            for name, (sc, mission, _, _) in RECORDINGS.items()}


def test_real_recordings_are_labelled_and_measured_like_the_readme(judged: dict[str, dict]) -> None:
    for name, (_, _, effort, err) in RECORDINGS.items():
        r = judged[name]
        m = r["metrics"]
        assert r["autopilot"] == ("px4" if name.startswith("px4") else "ardupilot"), name
        assert r["controller"] == name.rsplit("-", 1)[1]
        # the README's figures (computed independently from the same MCAP; its windows differ by a tick or so):
        # rate effort to 0.01 rad/s (the issue gives 1.27-1.29 for the robust hover, measured 1.283)
        assert m["mission_rate_effort_rms_rad_s"] == pytest.approx(effort, abs=0.01), name
        got = m["hover_rms_error_worst_m"] if "hover" in name else m["tracking_rms_error_steady_m"]
        # ArduPilot's figure-eight: README 24.6 mm, the issue 23.6 mm for the same window, measured 23.5 mm
        assert got == pytest.approx(err, rel=0.05 if name == "ardupilot-figure8-robust" else 0.01), name
        # metrics that were None on URL targets are computed from what the daemon commanded and saw
        for key in ("max_commanded_tilt_rad", "max_tilt_rad", "thrust_norm_max", "rate_saturation_fraction",
                    "final_yaw_error_rad"):
            assert isinstance(m[key], float), (name, key)
        assert m["max_commanded_tilt_rad"] <= 0.5237
        assert m["disturbance_estimate_rms_error"] is None and "disturbance_estimate_rms_error" in m["unavailable"]
        assert m["landed"] is True and m["disarmed"] is True and m["mission_complete"] is True


def test_sitl_criteria_separate_robust_from_pid_on_the_real_recordings(judged: dict[str, dict]) -> None:
    """pid fails the figure-eight by >= 3x on RMS on both SITLs; the failures of today's robust are the ones
    issue 11 item 2 is to fix (rate effort on PX4 SIH, the steady hover offset on ArduCopter)."""
    def failed(name: str) -> set[str]:
        return {c["metric"] for c in judged[name]["failures"]}

    for ap in ("px4-sih", "ardupilot"):
        pid = judged[f"{ap}-figure8-pid"]
        crit = next(c for c in pid["checks"] if c["metric"] == "tracking_rms_error_steady_m")
        band = float(crit["criterion"].split("<=")[1])
        assert pid["metrics"]["tracking_rms_error_steady_m"] >= 3.0 * band, ap
        assert "tracking_rms_error_steady_m" in failed(f"{ap}-figure8-pid")
        assert "tracking_rms_error_steady_m" not in failed(f"{ap}-figure8-robust")
    assert judged["ardupilot-figure8-robust"]["status"] == "passed"
    assert failed("px4-sih-figure8-robust") == {"mission_rate_effort_rms_rad_s", "rate_saturation_fraction"}
    assert failed("px4-sih-hover-2p5-30-robust") == {"mission_rate_effort_rms_rad_s", "hover_rms_error_worst_m"}
    assert failed("ardupilot-takeoff-hover-robust") == {"hover_rms_error_worst_m", "hover_offset_worst_m"}
    assert "hover_rms_error_worst_m" in failed("px4-sih-hover-2p5-30-pid")
    assert "hover_rms_error_worst_m" in failed("ardupilot-takeoff-hover-pid")


def test_judging_a_recording_of_another_mission_needs_that_mission(capsys: pytest.CaptureFixture[str]) -> None:
    rec = _recording("px4-sih-hover-2p5-30-robust")
    assert main(["hil", "judge", str(rec), "takeoff-hover"]) == 2
    assert "the recording flew mission 'hover-2p5-30'" in capsys.readouterr().err
    assert main(["hil", "judge", str(rec), "takeoff-hover", "--mission", "hover-2p5-30"]) == 1  # fails its criteria
    assert main(["hil", "judge", str(rec), "wind-gusts"]) == 0  # not applicable on sitl
    assert "N/A" in capsys.readouterr().out


# -- real time over UDP against the mock ---------------------------------------------------------------------------

def _short_takeoff_hover(tmp_path: Path) -> Path:
    """takeoff-hover's criteria over a short mission so the real-time test stays short: the hold (4 s) starts
    within 5 mm of the point (takeoff-hover's 15 s hold, judged over its last 10 s, starts at 20 cm)."""
    text = (HIL_DIR / "takeoff-hover.yaml").read_text().replace(
        "mission: hover-3m", "mission: {name: rt-hover, segments: [{kind: hover, position_ned_m: [0, 0, -2.5], "
                             "yaw_ned_rad: 0, acceptance_m: 0.005, hold_s: 4}], land_at_end: true}")
    assert "rt-hover" in text
    return _write(tmp_path, text.replace("name: takeoff-hover", "name: rt-takeoff-hover"), "rt-takeoff-hover.yaml")


@pytest.mark.slow
def test_rehearsal_on_the_calibrated_mock_passes_robust_and_separates_pid(tmp_path: Path) -> None:
    """Issue 11's goal, in lockstep: ``--target mock --target-kind sitl`` flies the personality's own SITL-like
    mock (PX4 SIH's airframe, the EKF-like estimate) under the sitl criteria. Every applicable scenario passes for
    robust, and pid fails the figure-eight by at least 3x on the tracking RMS."""
    out = tmp_path / "rehearsal"
    code = main(["hil", "run", "takeoff-hover", "figure8", "--target", "mock", "--target-kind", "sitl",
                 "--controller", "robust", "--controller", "pid", "--jobs", "2", "--no-record", "--no-plots",
                 "--out", str(out)])
    res = json.loads((out / "results.json").read_text())
    _rehearsal_verdicts(res, code, hover_max_m=0.10)


@pytest.mark.slow
def test_ardupilot_rehearsal_on_the_calibrated_mock_passes_robust_and_separates_pid(tmp_path: Path) -> None:
    """The same on ArduPilot's SITL-like mock (ArduPilot SITL's quad, EKF3-like estimate): issue 11's ArduPilot
    hover target is 5 mm with no steady offset."""
    out = tmp_path / "rehearsal-ap"
    code = main(["hil", "run", "takeoff-hover", "figure8", "--target", "mock", "--target-kind", "sitl",
                 "--personality", "ardupilot", "--controller", "robust", "--controller", "pid", "--jobs", "2",
                 "--no-record", "--no-plots", "--out", str(out)])
    res = json.loads((out / "results.json").read_text())
    _rehearsal_verdicts(res, code, hover_max_m=0.005)
    hover = next(r for r in res["results"] if (r["scenario"], r["controller"]) == ("takeoff-hover", "robust"))
    assert abs(hover["metrics"]["hover_offset_worst_m"]) <= 0.002  # no steady offset


def _rehearsal_verdicts(res: dict, code: int, hover_max_m: float) -> None:
    by = {(r["scenario"], r["controller"]): r for r in res["results"]}
    for scenario in ("takeoff-hover", "figure8"):
        r = by[(scenario, "robust")]
        assert r["status"] == "passed", (scenario, r.get("failures"))
        m = r["metrics"]
        assert m["mission_rate_effort_rms_rad_s"] <= (0.4 if scenario == "takeoff-hover" else 0.6)
        assert m["rate_saturation_fraction"] <= 0.005
    assert by[("takeoff-hover", "robust")]["metrics"]["hover_rms_error_worst_m"] <= hover_max_m
    robust_rms = by[("figure8", "robust")]["metrics"]["tracking_rms_error_steady_m"]
    pid_rms = by[("figure8", "pid")]["metrics"]["tracking_rms_error_steady_m"]
    assert robust_rms <= 0.12 and pid_rms >= 3 * robust_rms, (robust_rms, pid_rms)
    assert by[("figure8", "pid")]["status"] == "failed" and code == 1


@pytest.mark.slow
def test_real_time_flights_over_udp_against_sitl_mock(tmp_path: Path) -> None:
    """`sitl-mock --speedup 1` (PX4 and ArduPilot personalities, each its own process on UDP) and `offboard hil
    run --target udpin:…` in real time, both at once: each flight passes the sitl criteria, is labelled with the
    autopilot that answered (folder, results.json, junit), has the metrics URL flights lacked, reports the
    injection scenario not applicable; its recording, judged alone, gives the same metrics."""
    scenario = _short_takeoff_hover(tmp_path)
    procs: list[subprocess.Popen[bytes]] = []
    runs = {}
    try:
        for pers in ("px4", "ardupilot"):
            p_vehicle, p_daemon = free_port(), free_port()
            quick_ekf = ["--set", "ardupilot.ekf_ready_s=1"] if pers == "ardupilot" else []
            # Each personality's default mock: its real SITL's airframe and calibrated estimate.
            procs.append(subprocess.Popen(
                [str(BIN / "sitl-mock"), "--personality", pers,
                 "--speedup", "1", "--udp-listen",
                 f"127.0.0.1:{p_vehicle}", "--udp-send", f"127.0.0.1:{p_daemon}", *quick_ekf],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            runs[pers] = (tmp_path / f"out-{pers}", f"udpin:127.0.0.1:{p_daemon}")
        t0 = time.monotonic()
        harness = {pers: subprocess.Popen(
            [str(BIN / "offboard"), "hil", "run", str(scenario), "wind-gusts", "--controller", "robust", "--target",
             url, "--no-plots", "--out", str(out), "--connect-timeout", "20", "--timeout", "120"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for pers, (out, url) in runs.items()}
        errs = {pers: h.communicate(timeout=180)[1] for pers, h in harness.items()}
        wall = time.monotonic() - t0
        for pers, h in harness.items():
            assert h.returncode == 0, errs[pers]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    print(f"real-time flights (px4 and ardupilot at once): {wall:.1f} s wall")
    for pers, (out, _url) in runs.items():
        res = json.loads((out / "results.json").read_text())
        assert (res["flown"], res["passed"], res["not_applicable"], res["target_kind"]) == (1, 1, 1, "sitl"), pers
        r = next(x for x in res["results"] if x["status"] != "not_applicable")
        assert r["autopilot"] == pers and r["personality"] == pers
        assert Path(r["flight_dir"]).name == f"rt-takeoff-hover--robust--{pers}" and Path(r["flight_dir"]).is_dir()
        assert not (out / "flights" / "rt-takeoff-hover--robust--sitl").exists()
        assert r["judged_as"] == {**r["judged_as"], "target_kind": "sitl", "autopilot": pers}
        m = r["metrics"]
        for key in ("max_commanded_tilt_rad", "settle_time_s", "rms_position_error_m", "max_tilt_rad",
                    "thrust_norm_max", "final_yaw_error_rad", "mission_rate_effort_rms_rad_s",
                    "rate_saturation_fraction", "flying_time_s"):
            assert isinstance(m[key], float), (pers, key)
        assert m["disturbance_estimate_rms_error"] is None and m["sim_time_s"] is None
        assert m["unavailable"]["disturbance_estimate_rms_error"].startswith("needs the true disturbance")
        names = {c.get("name") for c in _junit_cases(out / "junit.xml")}
        assert f"rt-takeoff-hover[robust-{pers}-sitl]" in names
        assert any(n and n.startswith("wind-gusts[robust-") for n in names)
        # the recording of a real-time URL flight, judged alone (its mission is in it), gives the live metrics (on a
        # real link the law steps at the tick's time, which the recording keeps)
        again = judge_recording(Path(r["flight_dir"]) / "flight.mcap", str(scenario))
        assert again["status"] == "passed" and again["autopilot"] == pers and again["target_kind"] == "sitl"
        for key in ("hover_rms_error_worst_m", "hover_offset_worst_m", "max_commanded_tilt_rad", "hover_settle_worst_s",
                    "mission_rate_effort_rms_rad_s", "rate_saturation_fraction", "rms_position_error_m",
                    "settle_time_s", "thrust_effort_rms", "max_tilt_rad", "landed", "disarmed"):
            assert again["metrics"][key] == pytest.approx(m[key], rel=1e-9, abs=1e-12), (pers, key)


SITL_URL_ENV = "OFFBOARD_HIL_SITL_URL"


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get(SITL_URL_ENV), reason=f"set {SITL_URL_ENV} to a running SITL's URL "
                                                              "(e.g. udpin:0.0.0.0:14540 for PX4 SIH)")
def test_robust_passes_every_applicable_scenario_on_a_real_sitl(tmp_path: Path) -> None:
    """Opt-in: against a real SITL the robust law passes takeoff-hover and figure8 judged as sitl."""
    out = tmp_path / "out"
    rc = main(["hil", "run", "takeoff-hover", "figure8", "--controller", "robust", "--target",
               os.environ[SITL_URL_ENV], "--connect-timeout", "30", "--out", str(out)])
    res = json.loads((out / "results.json").read_text())
    assert rc == 0, [(r["scenario"], r.get("failures"), r.get("error")) for r in res["results"]]
