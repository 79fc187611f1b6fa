"""The HIL harness (``offboard hil run``): scenario loading, criteria, metrics, outputs, exit codes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main
from offboard.conf import ConfigError
from offboard.hil.runner import segment_times
from offboard.hil.scenario import HIL_DIR, Criterion, find_scenarios, load_scenario
from offboard.metrics import effort_metrics, overshoot
from sitl_mock.testing import free_port

GOOD = """\
name: quick
mission: hover-3m
criteria:
  landed: {equals: true, why: "it lands"}
"""


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_every_starter_scenario_loads_and_documents_its_criteria() -> None:
    paths = find_scenarios([str(HIL_DIR)])
    names = {load_scenario(p).name for p in paths}
    assert {"takeoff-hover", "paper-hover", "step-position", "square", "figure8", "wind-gusts",
            "hover-throttle-high", "telemetry-blackout", "loss-latency"} <= names
    for p in paths:
        assert all(c.why for c in load_scenario(p, validate=False).criteria)


@pytest.mark.parametrize(("text", "needle"), [
    (GOOD + "mision: x\n", "mision: unknown key 'mision' (did you mean 'mission'?)"),
    (GOOD.replace("landed:", "landedd:"), "criteria.landedd: unknown metric 'landedd' (did you mean 'landed'?)"),
    (GOOD.replace(', why: "it lands"', ""), "criteria.landed.why: every criterion needs a one-line why"),
    (GOOD.replace("equals: true", "maxx: 1"), "criteria.landed.maxx: unknown key 'maxx'"),
    (GOOD.replace("landed:", "segments.3.overshoot_m:"), "criteria.segments.3.overshoot_m: the mission has 1 segments"),
    (GOOD + "mock: {personality: ardupilot}\n", "mock.personality: set by the harness"),
    (GOOD + "mock: {wind_ned_m_s: [1, 2]}\n", "wind_ned_m_s: expected 3 values"),
    (GOOD + "offboard: {controller: {gains: {z: {cc: 1}}}}\n", "controller.gains.z.cc: unknown key 'cc'"),
    (GOOD + "offboard: {controller: {model: {hover_throttle: 0.625}}}\n", "offboard.controller: thrust_model curve"),
    (GOOD.replace("mission: hover-3m", "mission: {name: m, segments: [{kind: hover, hold_s: -1, "
                                       "position_enu_m: [0, 0, 3], yaw_enu_rad: 0}]}"),
     "mission.segments[0].hold_s: must be >= 0"),
    (GOOD.replace("mission: hover-3m", "mission: nowhere"), "mission: mission 'nowhere': no file"),
])
def test_loader_errors_name_the_key_and_the_file(tmp_path: Path, text: str, needle: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)
    assert needle in str(exc.value)


def test_bad_scenario_is_exit_code_2_before_anything_flies(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(tmp_path, GOOD + "bogus: 1\n")
    assert main(["hil", "run", str(p), "--out", str(tmp_path / "out")]) == 2
    assert f"{p}: bogus: unknown key" in capsys.readouterr().err
    assert main(["hil", "run", "no-such-scenario"]) == 2


def test_criteria_semantics() -> None:
    m = {"a": 0.5, "b": [0.1, 0.4], "c": None, "s": "telemetry stale (301 ms)", "segments": [{"x": 2.0}]}
    assert Criterion("a", "w", max=1.0).check(m)[0]
    assert not Criterion("a", "w", max=0.4).check(m)[0]
    assert not Criterion("b", "w", max=0.3).check(m)[0]  # a list is judged by its largest element
    assert Criterion("b", "w", min=0.1).check(m)[0]
    ok, _, msg = Criterion("c", "w", max=1.0).check(m)
    assert not ok and "no value" in msg  # never settled = fails a max
    assert Criterion("s", "w", contains="telemetry stale").check(m)[0]
    assert Criterion("segments.0.x", "w", min=2.0).check(m)[0]
    assert not Criterion("segments.0.x", "w", one_of=("1",)).check(m)[0]


def test_segment_times_and_metrics() -> None:
    log = [(5.0, "segment 0 (hover) started"), (9.0, "segment 0 reached (0.050 m)"), (19.0, "segment 0 done"),
           (19.0, "segment 1 (hover) started")]
    assert segment_times(log, 25.0) == [(0, 5.0, 19.0, 9.0, True), (1, 19.0, 25.0, None, False)]
    pos = np.array([[0.0, 0.0, 0.0], [1.05, 0.0, 0.0], [1.0, 0.2, 0.0]])
    assert overshoot(pos, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)) == pytest.approx((0.05, 5.0))
    t = np.arange(0.0, 1.0, 0.01)
    s = {"t_s": t, "flying": np.ones_like(t), "thrust_norm": np.where(t < 0.2, 1.0, 0.5), "thrust_sat": 0 * t,
         "tilt_sat": 0 * t, "p_rad_s": np.where(t >= 0.9, 3.84, 0.0), "q_rad_s": 0 * t, "r_rad_s": 0 * t}
    e = effort_metrics(s, (3.84, 3.84, 3.49))
    assert e["thrust_saturation_time_s"] == pytest.approx(0.2)
    assert e["rate_saturation_time_s"] == pytest.approx(0.1)


def _junit(path: Path) -> list[ET.Element]:
    return list(ET.parse(path).getroot().iter("testcase"))


def test_hil_run_two_controllers_in_parallel_writes_results_junit_and_report(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    rc = main(["hil", "run", str(HIL_DIR / "takeoff-hover.yaml"), "--controller", "robust", "--controller", "sbc",
               "--jobs", "2", "--no-plots", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "[2/2]" in err and "PASS" in err
    res = json.loads((out / "results.json").read_text())
    assert res["flights"] == 2 and res["passed"] == 2
    assert {r["controller"] for r in res["results"]} == {"robust", "sbc"}
    m = res["results"][0]["metrics"]
    for key in ("hover_settle_worst_s", "overshoot_worst_pct", "thrust_saturation_time_s", "rate_saturation_time_s",
                "thrust_effort_rms", "rate_effort_rms_rad_s", "loop_rate_hz", "latency_p99_ms", "mode_change_count",
                "failsafe_count", "segments"):
        assert key in m, key
    assert m["handover_mode"] == "AUTO.LAND" and m["final_mode"] == "OFFBOARD"  # PX4 after the landing disarm
    assert m["loop_rate_hz"] == pytest.approx(100.0, rel=0.01)
    cases = _junit(out / "junit.xml")
    assert len(cases) == 2 and not any(c.find("failure") is not None for c in cases)
    # Each flight is recorded (flight.mcap); its hover metrics recomputed from the MCAP are the live ones.
    for r in res["results"]:
        rec = r["recording"]
        assert (Path(r["flight_dir"]) / rec["file"]).stat().st_size > 10_000 and rec["rows"] > 1000
        live, again = r["metrics"]["segments"][0], rec["segments"][0]
        for key in ("settle_time_s", "rms_position_error_m", "final_position_error_m"):
            assert again[key] == pytest.approx(live[key], rel=1e-9, abs=1e-12), key
    report = (out / "report.md").read_text()
    assert "| takeoff-hover | **PASS**" in report and "| robust | sbc |" in report


def test_failing_criterion_is_exit_code_1_and_a_junit_failure(tmp_path: Path) -> None:
    strict = (HIL_DIR / "takeoff-hover.yaml").read_text().replace(
        "hover_rms_error_worst_m: {max: 0.01", "hover_rms_error_worst_m: {max: 0.0000001")
    p = _write(tmp_path, strict, "strict.yaml")
    out = tmp_path / "out"
    assert main(["hil", "run", str(p), "--out", str(out)]) == 1
    (case,) = _junit(out / "junit.xml")
    failure = case.find("failure")
    assert failure is not None
    assert "hover_rms_error_worst_m <= 1e-07" in failure.get("message", "")
    assert "why:" in (failure.text or "")
    res = json.loads((out / "results.json").read_text())
    assert res["failed"] == 1 and [f["metric"] for f in res["results"][0]["failures"]] == ["hover_rms_error_worst_m"]
    flight = Path(res["results"][0]["flight_dir"])
    assert (flight / "fig1_position.png").exists()  # figures by default
    assert "**FAIL**" in (out / "report.md").read_text()


@pytest.mark.parametrize("scheme", ["udpout", "tcp"])
def test_unanswering_target_url_is_a_clear_error_not_a_hang(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                            scheme: str) -> None:
    url = f"{scheme}:127.0.0.1:{free_port()}"  # nobody listens there
    t0 = time.monotonic()
    rc = main(["hil", "run", str(HIL_DIR / "takeoff-hover.yaml"), "--target", url, "--connect-timeout", "1",
               "--out", str(tmp_path / "out")])
    assert rc == 1
    assert time.monotonic() - t0 < 8.0
    err = capsys.readouterr().err
    assert "target does not answer" in err and url in err


def _children(pid: int) -> list[int]:
    """Live (non-zombie) processes whose parent is *pid* (Linux /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_sigterm_stops_the_run_and_its_worker_processes(tmp_path: Path) -> None:
    """SIGTERM to `offboard hil run --jobs 2` alone (not its process group): exit code 143, the
    flights in the air are stopped (no result written after the signal), no worker left running."""
    exe = Path(sys.executable).parent / "offboard"
    proc = subprocess.Popen([str(exe), "hil", "run", str(HIL_DIR), "--controller", "robust", "--jobs", "2",
                             "--out", str(tmp_path / "o"), "--no-record"], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # the workers are flying
        workers = _children(proc.pid)
        assert len(workers) >= 2
        finished = len(list((tmp_path / "o").rglob("result.json")))
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 143
        # The flights in the air when the signal came were stopped, not flown to the end.
        assert len(list((tmp_path / "o").rglob("result.json"))) == finished
        deadline = time.monotonic() + 5.0
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [w for w in workers if _alive(w)]
        assert "terminated (SIGTERM)" in (proc.stderr.read() if proc.stderr else "")
    finally:
        if proc.poll() is None:
            proc.kill()
