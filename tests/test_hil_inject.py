"""Disturbances injected through the simulator's own parameters (offboard/hil/disturbance.py, inject.py):
the mapping, the journal, and — on the mock, over MAVLink as on a real SITL — the injection and the restore
however the flight ends (done, stopped, cancelled, crashed).

The mock's parameters are checked on the mock itself (its ParamSpec values and its physics knobs), not on
what the harness says it did."""

from __future__ import annotations

import asyncio
import json
import math
import os
import re
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.conf import ConfigError
from offboard.hil.disturbance import Disturbance, InjectionPlan, NotMappable, ParamChange, load_inject, needed, plan
from offboard.hil.inject import (
    InjectError,
    Injector,
    Journal,
    NotApplicable,
    Prepared,
    journal_path_for,
    prepare,
    put_back,
    vehicle_link,
)
from offboard.hil.runner import Job, fly_mock_scenario
from offboard.hil.scenario import CONFIG_DIR, load_scenario, not_applicable
from sitl_mock.config import load_mock_config
from sitl_mock.testing import free_port
from sitl_mock.vehicle import MockVehicle

DIST_DIR = CONFIG_DIR / "scenarios" / "disturbances"
R32, I32, I8 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_INT8
AP_VALUES = {"SIM_WIND_TC": (5.0, R32), "SIM_WIND_T": (0.0, I8), "SIM_WIND_DIR": (180.0, R32),
             "SIM_WIND_TURB": (0.0, R32), "SIM_WIND_SPD": (0.0, R32), "SIM_ENGINE_MUL": (0.0, R32),
             "SIM_ENGINE_FAIL": (0.0, I32), "SIM_SHOVE_X": (0.0, R32), "SIM_SHOVE_Y": (0.0, R32),
             "SIM_SHOVE_Z": (0.0, R32), "SIM_SHOVE_TIME": (0.0, I32)}
PX4_VALUES = {"SIH_MASS": (1.0, R32), "SIH_T_MAX": (5.0, R32), "SIH_WIND_N": (0.0, R32), "SIH_WIND_E": (0.0, R32)}


def changes(p: InjectionPlan) -> list[tuple[str, float]]:
    return [(c.name, c.value) for c in p.changes]


# ------------------------------------------------------------------------------------------------ mapping
def test_wind_maps_to_sim_wind_with_the_speed_last_and_to_sih_wind_from_north_and_east() -> None:
    d = Disturbance("wind", speed_m_s=6.0, from_deg=45.0, turbulence_m_s=1.0)
    ap = plan(d, "ardupilot", AP_VALUES)
    # TC first (the rise), no height profile, then where from, the turbulence, and the speed that starts it.
    assert changes(ap) == [("SIM_WIND_TC", pytest.approx(0.1)), ("SIM_WIND_T", 1.0), ("SIM_WIND_DIR", 45.0),
                           ("SIM_WIND_TURB", 1.0), ("SIM_WIND_SPD", 6.0)]
    assert [c.original for c in ap.changes] == [5.0, 0.0, 180.0, 0.0, 0.0]
    px = plan(d, "px4", PX4_VALUES)
    s = 6.0 * math.sqrt(0.5)
    assert changes(px) == [("SIH_WIND_E", pytest.approx(s, rel=1e-7)), ("SIH_WIND_N", pytest.approx(s, rel=1e-7))]
    assert any("turbulence" in n for n in px.notes)  # SIH has none: said so
    with_profile = plan(Disturbance("wind", speed_m_s=6.0, from_deg=45.0, height_profile=True), "ardupilot", AP_VALUES)
    assert "SIM_WIND_T" not in dict(changes(with_profile))  # the SITL's own profile: left as it is


def test_payload_maps_to_sih_mass_and_to_its_force_equivalent_shove_on_ardupilot() -> None:
    d = Disturbance("payload", add_mass_pct=30.0, duration_s=20.0)
    assert changes(plan(d, "px4", {"SIH_MASS": (2.0, R32)})) == [("SIH_MASS", pytest.approx(2.6, rel=1e-7))]
    ap = plan(d, "ardupilot", AP_VALUES)
    assert changes(ap) == [("SIM_SHOVE_Z", pytest.approx(0.3 * 9.80665, rel=1e-7)), ("SIM_SHOVE_TIME", 20000.0)]
    assert any("force equivalent" in n for n in ap.notes)


def test_weak_motor_sets_engine_mul_before_the_fail_mask_and_scales_t_max_where_it_cannot() -> None:
    d = Disturbance("weak_motor", motor=3, engine_mul=0.75, thrust_scale_all=0.72)
    ap = plan(d, "ardupilot", {**AP_VALUES, "SIM_ENGINE_FAIL": (16.0, I32)})
    # MUL first: with FAIL first the default MUL 0 would cut the motor. Other bits already set are kept.
    assert changes(ap) == [("SIM_ENGINE_MUL", 0.75), ("SIM_ENGINE_FAIL", 16.0 + 4.0)]
    assert changes(plan(d, "px4", PX4_VALUES)) == [("SIH_T_MAX", pytest.approx(3.6, rel=1e-7))]


def test_a_shove_maps_on_ardupilot_only() -> None:
    d = Disturbance("shove", accel_frd_m_s2=(4.0, -1.0, 0.0), duration_s=0.5)
    ap = plan(d, "ardupilot", AP_VALUES)
    assert changes(ap) == [("SIM_SHOVE_X", 4.0), ("SIM_SHOVE_Y", -1.0), ("SIM_SHOVE_TIME", 500.0)]  # Z stays 0
    with pytest.raises(NotMappable, match="PX4 SIH has no parameter"):
        needed(d, "px4")


def test_a_target_without_the_parameters_is_not_mappable_naming_the_first_missing() -> None:
    d = Disturbance("wind", speed_m_s=6.0, from_deg=45.0)
    with pytest.raises(NotMappable, match=r"no SIH_WIND_E .*PR 26467"):
        plan(d, "px4", {"SIH_MASS": (1.0, R32)})
    with pytest.raises(NotMappable, match=r"no SIM_WIND_TC .*SITL builds"):
        plan(d, "ardupilot", {})


def test_the_inject_section_is_loaded_strictly(tmp_path: Path) -> None:
    p = tmp_path / "s.yaml"
    spec = load_inject(p, {"at": {"segment": 0, "after_reached_s": 10.0},
                           "disturbance": {"kind": "payload", "add_mass_pct": 30.0}}, 1)
    assert spec.disturbance.duration_s == 20.0 and spec.steady_window_s == (10.0, 20.0)  # the windows' end
    bad = [({"at": {"segment": 1, "after_reached_s": 1.0}, "disturbance": {"kind": "payload", "add_mass_pct": 3}},
            "inject.at.segment"),
           ({"at": {"segment": 0, "after_reached_s": 1.0}, "disturbance": {"kind": "gale"}}, "inject.disturbance.kind"),
           ({"at": {"segment": 0, "after_reached_s": 1.0}, "disturbance": {"kind": "wind", "speed_m_s": 1}},
            "missing key 'from_deg'"),
           ({"at": {"segment": 0, "after_reached_s": 1.0},
             "disturbance": {"kind": "weak_motor", "motor": 5, "engine_mul": 0.7, "thrust_scale_all": 0.7}},
            "inject.disturbance.motor"),
           ({"at": {"segment": 0, "after_reached_s": 1.0}, "disturbance": {"kind": "payload", "add_mass_pct": 3},
             "when": 1}, "inject.when")]
    for raw, where in bad:
        with pytest.raises(ConfigError, match=re.escape(str(p)) + ".*" + re.escape(where)):
            load_inject(p, raw, 1)


def test_the_new_scenarios_load_fly_on_mock_and_sitl_and_never_on_a_vehicle() -> None:
    files = sorted(DIST_DIR.glob("*.yaml"))
    assert {f.stem for f in files} == {"wind-step", "payload-step", "weak-motor", "shove"}
    for f in files:
        sc = load_scenario(f)
        assert sc.inject is not None
        assert not_applicable(sc, "mock") is None and not_applicable(sc, "sitl") is None
        assert "never written to" in (not_applicable(sc, "vehicle") or "")


# ------------------------------------------------------------------------------------------------ journal
def test_the_journal_keeps_the_first_original_and_empties_itself(tmp_path: Path) -> None:
    j = Journal(tmp_path / "j" / "t.json", "tcp:127.0.0.1:5760")
    j.before_set(ParamChange("SIM_WIND_SPD", 6.0, 0.0, R32), 1, "ardupilot")
    j.before_set(ParamChange("SIM_WIND_SPD", 8.0, 6.0, R32), 1, "ardupilot")  # a second set of the same name
    (e,) = j.entries()
    assert (e["name"], e["original"], e["value"], e["target"]) == ("SIM_WIND_SPD", 0.0, 8.0, "tcp:127.0.0.1:5760")
    assert json.loads(j.path.read_text())["pending"][0]["original"] == 0.0
    j.restored("SIM_WIND_SPD")
    assert not j.path.exists() and j.entries() == []
    assert journal_path_for("udpin:0.0.0.0:14540", tmp_path).name == "udpin-0.0.0.0-14540.json"


# ------------------------------------------------------------------------------------------------ on the mock
def _job(tmp_path: Path, name: str, controller: str = "robust") -> tuple[object, Job]:
    sc = load_scenario(DIST_DIR / f"{name}.yaml")

    return sc, Job(str(sc.path), controller, None, str(tmp_path / "flight"), figures=False)


def sim_values(mock: MockVehicle, names: list[str]) -> dict[str, float]:
    return {n: mock.personality.params[n].value for n in names}


AP_ORIGINALS = {"SIM_WIND_TC": 5.0, "SIM_WIND_T": 0, "SIM_WIND_DIR": 180.0, "SIM_WIND_TURB": 0.0, "SIM_WIND_SPD": 0.0}


@pytest.mark.parametrize("how", ["stop", "cancel"])
async def test_a_flight_interrupted_at_the_injection_puts_everything_back_after_it(tmp_path: Path, how: str) -> None:
    """The flight ends right after the disturbance started — the daemon asked to stop (as on SIGINT), or the whole
    flight task cancelled (Ctrl-C through asyncio.run) — before the in-flight restore at the hold's end: the
    restore after the flight, on a fresh connection to the mock, puts every parameter back."""
    from offboard.hil.scenario import for_target

    sc = for_target(load_scenario(DIST_DIR / "wind-step.yaml"), "mock", "ardupilot")
    job = Job(str(sc.path), "robust", "ardupilot", str(tmp_path), figures=False)
    seen: dict[str, object] = {}

    async def watch(daemon, mock, injector) -> None:
        seen["mock"], seen["injector"] = mock, injector
        while injector.record.t_inject_s is None:
            await daemon.vehicle_clock.sleep(0.01)
        seen["disturbed"] = sim_values(mock, list(AP_ORIGINALS))
        seen["wind_on"] = mock.personality.sim.active
        if how == "stop":
            daemon.stop_request.set()
        else:
            flight.cancel()

    flight = asyncio.ensure_future(fly_mock_scenario(sc, job, "ardupilot", watch=watch))
    if how == "cancel":
        with pytest.raises(asyncio.CancelledError):
            await flight
    else:
        await flight
    mock, injector = seen["mock"], seen["injector"]
    assert seen["disturbed"]["SIM_WIND_SPD"] == pytest.approx(4.0) and seen["wind_on"]
    assert sim_values(mock, list(AP_ORIGINALS)) == pytest.approx(AP_ORIGINALS)  # the mock's own values
    rec = injector.record
    assert rec.confirmed and rec.restored and rec.restored_how == "after the flight"
    assert not (tmp_path / "inject-journal.json").exists()


async def _free_mock(personality: str, *sets: str) -> tuple[MockVehicle, str]:
    port = free_port()
    cfg = load_mock_config(personality, sets=list(sets), overrides=[(
        {"link": {"udp_listen": f"127.0.0.1:{port}", "udp_send": None, "tcp": None},
         "time": {"lockstep": False, "speedup": 50.0}}, "test")])
    veh = MockVehicle(cfg)
    await veh.start()
    return veh, f"udpout:127.0.0.1:{port}"


CRASH = """
import asyncio, os, sys
from pathlib import Path
from offboard.hil.inject import Injector, Journal, prepare, vehicle_link
from offboard.hil.scenario import load_scenario

async def main() -> None:
    sc = load_scenario(sys.argv[1])
    journal = Journal(Path(sys.argv[3]), sys.argv[2])
    inj = Injector(sc.inject, await prepare(sys.argv[2], sc.inject, journal, 10.0), journal)
    async with vehicle_link(sys.argv[2], 10.0) as (link, _):
        await inj.apply(link, lambda: 0.0)
    os._exit(3)  # a crash: no finally, no restore

asyncio.run(main())
"""


async def test_a_crashed_run_leaves_a_journal_and_the_next_run_puts_it_back_before_flying(tmp_path: Path) -> None:
    veh, url = await _free_mock("ardupilot")
    journal_file = tmp_path / "journal.json"
    try:
        proc = await asyncio.create_subprocess_exec(sys.executable, "-c", CRASH, str(DIST_DIR / "weak-motor.yaml"),
                                                    url, str(journal_file), env={**os.environ})
        assert await asyncio.wait_for(proc.wait(), 60.0) == 3
        names = ["SIM_ENGINE_MUL", "SIM_ENGINE_FAIL"]
        assert sim_values(veh, names) == {"SIM_ENGINE_MUL": pytest.approx(0.75), "SIM_ENGINE_FAIL": 1}
        assert veh.physics._cmd_map is not None  # motor 1 really weakened
        pending = Journal(journal_file, url).entries()
        assert [(e["name"], e["original"]) for e in pending] == [("SIM_ENGINE_MUL", 0.0), ("SIM_ENGINE_FAIL", 0.0)]
        # The next run against that target: says so, puts it back (FAIL before MUL), then plans from clean values.
        notes: list[str] = []
        sc = load_scenario(DIST_DIR / "weak-motor.yaml")
        prepared = await prepare(url, sc.inject, Journal(journal_file, url), 10.0, note=notes.append)
        assert any("a previous run left" in n for n in notes)
        assert sim_values(veh, names) == {"SIM_ENGINE_MUL": 0.0, "SIM_ENGINE_FAIL": 0}
        assert veh.physics._cmd_map is None and not journal_file.exists()
        assert [c.original for c in prepared.plan.changes] == [0.0, 0.0] and not prepared.preexisting
        restores = [e.detail for e in veh.events if e.kind == "sim"]
        assert restores[-2:] == ["SIM_ENGINE_FAIL 0", "SIM_ENGINE_MUL 0"]
    finally:
        await veh.stop()


async def test_a_leftover_changed_since_by_someone_else_is_left_alone(tmp_path: Path) -> None:
    veh, url = await _free_mock("ardupilot")
    try:
        journal = Journal(tmp_path / "j.json", url)
        journal.before_set(ParamChange("SIM_WIND_SPD", 6.0, 0.0, R32), 1, "ardupilot")  # what "we" set
        veh.personality.params["SIM_WIND_SPD"].value = 3.0  # but someone set 3 since
        notes: list[str] = []
        async with vehicle_link(url, 10.0) as (link, _):
            assert await put_back(link, journal, notes.append) == []
        assert veh.personality.params["SIM_WIND_SPD"].value == 3.0 and "someone else" in notes[-1]
        assert journal.entries() == []
        # ... and a run that finds a disturbance without a journal says so before flying (not clean).
        sc = load_scenario(DIST_DIR / "wind-step.yaml")
        prepared = await prepare(url, sc.inject, journal, 10.0)
        assert prepared.preexisting == ["SIM_WIND_SPD is 3 (neutral 0)"]
    finally:
        await veh.stop()


async def test_a_set_without_its_echo_is_not_confirmed_and_is_put_back(tmp_path: Path) -> None:
    """PX4 does not answer a PARAM_SET of the wrong type (mavlink_parameters.cpp); the injection is then not
    confirmed, the flight's record says so, and the restore finds the original still there."""
    veh, url = await _free_mock("px4")
    try:
        journal = Journal(tmp_path / "j.json", url)
        wrong = InjectionPlan("px4", "payload", (ParamChange("SIH_MASS", 1.3, 1.0, I32),))
        inj = Injector(load_scenario(DIST_DIR / "payload-step.yaml").inject, Prepared(wrong, "px4", 1), journal)
        async with vehicle_link(url, 10.0) as (link, _):
            await inj.apply(link, lambda: 0.0)
            assert not inj.record.confirmed and inj.record.t_inject_s is None
            assert "NOT confirmed" in inj.record.log[-1]
            assert await inj.restore(link, "in flight")
        assert veh.physics.mass_kg == 1.0 and journal.entries() == []
    finally:
        await veh.stop()


async def test_prepare_on_a_target_without_the_parameters_is_not_applicable(tmp_path: Path) -> None:
    veh, url = await _free_mock("px4")
    try:
        sc = load_scenario(DIST_DIR / "wind-step.yaml")
        with pytest.raises(NotApplicable, match="no SIH_WIND_E") as exc:
            await prepare(url, sc.inject, Journal(tmp_path / "j.json", url), 10.0)
        assert exc.value.autopilot == "px4"
        with pytest.raises(NotApplicable, match="PX4 SIH has no parameter that pushes"):
            await prepare(url, load_scenario(DIST_DIR / "shove.yaml").inject, Journal(tmp_path / "j.json", url), 10.0)
    finally:
        await veh.stop()


def test_an_unreadable_journal_is_an_error_naming_it(tmp_path: Path) -> None:
    p = tmp_path / "j.json"
    p.write_text("{not json")
    with pytest.raises(InjectError, match=str(p)):
        Journal(p, "x").entries()


# ------------------------------------------------------------------------------------------------ the suite
FLOWN_REF = ("wind-step", "robust", "ardupilot", "sitl")  # recorded: judged alone and re-flown by fidelity


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str, str, str], dict]:
    """Every new scenario × robust, pid × PX4, ArduPilot on the mock (kind mock, lockstep, two processes), the
    wind step also on a PX4 mock that has SIH_WIND_N / E (PX4 since Feb 2026), and one rehearsal for a SITL
    (kind sitl: the personality's SITL airframe and estimate), recorded."""
    from offboard.hil.runner import run_jobs

    out = tmp_path_factory.mktemp("disturbances")
    jobs = []
    for personality in ("px4", "ardupilot"):
        for f in sorted(DIST_DIR.glob("*.yaml")):
            for c in ("robust", "pid"):
                jobs.append(Job(str(f), c, personality, str(out / f"{f.stem}-{c}-{personality}-mock"), figures=False))
    jobs.append(Job(str(DIST_DIR / "wind-step.yaml"), "robust", "px4", str(out / "wind-step-robust-px4-sihwind"),
                    figures=False, mock_overrides={"px4": {"sih": {"wind_params": True}}},
                    overrides_source="test: a PX4 with SIH_WIND_N / SIH_WIND_E"))
    jobs.append(Job(str(DIST_DIR / "wind-step.yaml"), "robust", "ardupilot", str(out / "-".join(FLOWN_REF)),
                    figures=False, target_kind="sitl", record=True))
    results = run_jobs(jobs, 2)
    return {(r["scenario"], r["controller"], r["autopilot"],
             "sihwind" if r["flight_dir"].endswith("sihwind") else r["target_kind"]): r for r in results}


def test_every_new_scenario_passes_with_the_observer_and_fails_without(flown) -> None:
    for (name, controller, autopilot, kind), r in flown.items():
        if r["status"] == "not_applicable" or kind != "mock":
            continue
        pid = flown.get((name, "pid", autopilot, kind))
        m = r["metrics"]
        if controller == "robust":
            assert r["status"] == "passed", (name, autopilot, r.get("failures"), r.get("error"))
            assert pid["status"] == "failed" and any(c["metric"] == "inject_peak_error_m" for c in pid["failures"])
            # The paper's claim, on every disturbance the targets can make: the NDO's peak >= 5x smaller.
            assert pid["metrics"]["inject_peak_error_m"] >= 5 * m["inject_peak_error_m"], (name, autopilot)
        assert m["inject_confirmed"] and m["inject_restored"] and m["inject_clean_start"]
        assert m["injection"]["restored_how"] == "in flight"
        assert not (Path(r["flight_dir"]) / "inject-journal.json").exists()
    sih = flown[("wind-step", "robust", "px4", "sihwind")]
    assert sih["status"] == "passed" and [c["name"] for c in sih["metrics"]["injection"]["plan"]] == [
        "SIH_WIND_E", "SIH_WIND_N"]


def test_px4_cannot_shove_and_the_recorded_px4_has_no_wind_so_those_are_not_applicable(flown) -> None:
    for c in ("robust", "pid"):
        assert flown[("shove", c, "px4", "mock")]["status"] == "not_applicable"
        assert "no parameter that pushes" in flown[("shove", c, "px4", "mock")]["reason"]
        wind = flown[("wind-step", c, "px4", "mock")]
        assert wind["status"] == "not_applicable" and "no SIH_WIND_E" in wind["reason"]
        assert wind["wall_time_s"] < 30.0  # asked, not flown


def test_the_disturbance_starts_the_same_moment_of_every_flight(flown) -> None:
    """10 s of vehicle time after segment 0 was reached, whatever the controller (which reaches it at its own
    time): the changes go out at that moment, each confirmed one round trip later (a lockstep frame)."""
    for r in flown.values():
        if r["status"] == "not_applicable":
            continue
        m = r["metrics"]
        t_reached = next(float(e.split()[0]) for e in r["events"] if re.match(r"\S+ segment 0 reached", e))
        n_sets = len(m["injection"]["plan"])
        assert 10.0 <= m["inject_t_s"] - t_reached <= 10.0 + 0.02 * n_sets + 1e-6, r["flight_dir"]


def test_the_metrics_are_what_the_series_say(flown) -> None:
    """The response metrics recomputed by hand from the flight's series (series.npz): the peak of ‖p − r‖ in
    the 10 s after the injection, its RMS and the norm of its mean over 10-20 s."""
    import numpy as np

    r = flown[("payload-step", "pid", "ardupilot", "mock")]
    m = r["metrics"]
    s = np.load(Path(r["flight_dir"]) / "series.npz")
    t, t0 = s["t_s"], m["inject_t_s"]
    e = np.column_stack([s["x_m"] - s["target_x"], s["y_m"] - s["target_y"], s["z_m"] - s["target_z"]])
    n = np.linalg.norm(e, axis=1)
    w = (t >= t0 - 1e-9) & (t <= t0 + 10 + 1e-9)
    assert m["inject_peak_error_m"] == pytest.approx(float(n[w].max()), rel=1e-12)
    assert m["inject_peak_time_s"] == pytest.approx(float(t[w][np.argmax(n[w])] - t0), abs=1e-12)
    w2 = (t >= t0 + 10 - 1e-9) & (t <= t0 + 20 + 1e-9)
    assert m["inject_steady_rms_m"] == pytest.approx(float(np.sqrt(np.mean(n[w2] ** 2))), rel=1e-12)
    assert m["inject_steady_offset_m"] == pytest.approx(float(np.linalg.norm(e[w2].mean(axis=0))), rel=1e-12)
    back = np.nonzero(n[(t >= t0 - 1e-9) & (t <= t0 + 20 + 1e-9)] >= 0.05)[0]
    t_win = t[(t >= t0 - 1e-9) & (t <= t0 + 20 + 1e-9)]
    assert m["inject_recovery_time_s"] == pytest.approx(float(t_win[back[-1] + 1] - t0), abs=1e-12)


def test_a_disturbed_recording_judged_alone_gives_the_live_injection_metrics(flown) -> None:
    from offboard.hil.judge import judge_recording

    r = flown[FLOWN_REF]
    judged = judge_recording(Path(r["flight_dir"]) / "flight.mcap", str(DIST_DIR / "wind-step.yaml"), kind="sitl")
    live, rec = r["metrics"], judged["metrics"]
    keys = [k for k in live if k.startswith("inject_") and isinstance(live[k], float)]
    assert len(keys) >= 8
    for k in keys:
        assert rec[k] == pytest.approx(live[k], rel=1e-9, abs=1e-12), k
    assert rec["inject_confirmed"] and rec["inject_restored"] and judged["status"] == r["status"]


def test_fidelity_flies_a_disturbed_recording_with_its_own_parameter_sets(flown, tmp_path: Path) -> None:
    """offboard fidelity on a disturbed flight: the mock flies the recorded law and mission with the recorded
    PARAM_SETs at the recorded moment. The "real" recording here is the mock's own rehearsal (same airframe,
    estimate seed 1): the re-flight is the same lockstep flight, so every row agrees exactly."""
    import shutil

    from offboard.fidelity import closed_loop_rows
    from sitl_mock.fidelity import Table

    r = flown[FLOWN_REF]
    shutil.copy(Path(r["flight_dir"]) / "flight.mcap", tmp_path / "ardupilot-wind-step-robust.mcap")
    notes: list[str] = []
    table = closed_loop_rows(tmp_path, Table(), notes, seeds=(1,))
    rows = {row.observable: row for row in table.rows}
    assert {"cl_inject_peak_mm", "cl_inject_recovery_s", "cl_inject_steady_rms_mm", "cl_inject_steady_offset_mm",
            "cl_hover_rms_mm"} <= set(rows)
    for row in rows.values():
        assert row.passed and row.mock == f"{row.real:.4g}", row  # the same flight: equal to the printed digit
    assert rows["cl_inject_peak_mm"].real == pytest.approx(1e3 * r["metrics"]["inject_peak_error_m"], rel=1e-9)
    assert any("SIM_WIND_SPD 4" in n for n in notes)


# ------------------------------------------------------------------------------------------------ a URL target
SHORT = """\
name: rt-payload
mission:
  name: rt-hover
  segments:
    - {kind: hover, position_ned_m: [0.0, 0.0, -2.5], yaw_ned_rad: 0.0, acceptance_m: 0.3, hold_s: 8.0}
  land_at_end: true
inject:
  at: {segment: 0, after_reached_s: 2.0}
  disturbance: {kind: payload, add_mass_pct: 30.0}
  metrics: {peak_window_s: 2.0, steady_window_s: [2.0, 5.0]}
criteria:
  mission_complete: {equals: true, why: "the hold was flown to its end"}
  inject_confirmed: {equals: true, why: "every PARAM_SET echoed with its value"}
  inject_restored: {equals: true, why: "every parameter back, confirmed"}
"""


@pytest.mark.slow
def test_a_url_target_in_real_time_is_disturbed_and_put_back_also_after_ctrl_c(tmp_path: Path) -> None:
    """`sitl-mock --speedup 1` processes (PX4, ArduPilot) and `offboard hil run --target udpin:…` in real time,
    the code path of a real SITL: the parameters are read on a connection of their own before the daemon takes
    the port, set on the daemon's link, put back. The ArduPilot run gets a SIGINT (Ctrl-C) as soon as the
    mock reports its shove started: it exits 130 and still puts every parameter back. The mock's own event
    log (its stdout) is the witness of what was set and put back."""
    import signal
    import subprocess
    import threading
    import time

    bin_dir = Path(sys.executable).parent
    scenario = tmp_path / "rt-payload.yaml"
    scenario.write_text(SHORT)
    journals = tmp_path / "journals"
    procs, lines, harness = {}, {}, {}
    started = {pers: threading.Event() for pers in ("px4", "ardupilot")}

    def read(pers: str, p: subprocess.Popen[str]) -> None:
        for line in p.stdout:  # type: ignore[union-attr]
            lines[pers].append(line)
            if " sim " in line and ("SIM_SHOVE_TIME 5000" in line or "SIH_MASS 1.3" in line):
                started[pers].set()

    try:
        for pers in ("px4", "ardupilot"):
            p_vehicle, p_daemon = free_port(), free_port()
            # UDP only (ArduPilot's personality also serves TCP 5760, which another run may hold).
            quick = ["--set", "ardupilot.ekf_ready_s=1", "--set", "link.tcp=null"] if pers == "ardupilot" else []
            procs[pers] = subprocess.Popen(
                [str(bin_dir / "sitl-mock"), "--personality", pers, "--speedup", "1", "--udp-listen",
                 f"127.0.0.1:{p_vehicle}", "--udp-send", f"127.0.0.1:{p_daemon}", *quick],
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            lines[pers] = []
            threading.Thread(target=read, args=(pers, procs[pers]), daemon=True).start()
            harness[pers] = subprocess.Popen(
                [str(bin_dir / "offboard"), "hil", "run", str(scenario), "--controller", "robust", "--target",
                 f"udpin:127.0.0.1:{p_daemon}", "--no-plots", "--out", str(tmp_path / pers), "--journal-dir",
                 str(journals), "--connect-timeout", "20", "--timeout", "120"],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert started["ardupilot"].wait(120.0), ("".join(lines["ardupilot"]), procs["ardupilot"].poll())
        harness["ardupilot"].send_signal(signal.SIGINT)
        errs = {pers: h.communicate(timeout=120)[1] for pers, h in harness.items()}
        time.sleep(1.0)  # the mocks' last events reach their stdout
    finally:
        for p in [*procs.values(), *harness.values()]:
            if p.poll() is None:
                p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    assert harness["px4"].returncode == 0, errs["px4"]
    assert harness["ardupilot"].returncode == 130, errs["ardupilot"]
    sim = {pers: [ln.split(" sim ", 1)[1].strip() for ln in lines[pers] if " sim " in ln] for pers in lines}
    assert sim["px4"][0].startswith("SIH_MASS 1.3") and sim["px4"][-1] == "SIH_MASS 1 kg", sim["px4"]
    assert "SIM_SHOVE_Z 2.94199" in sim["ardupilot"][0] and sim["ardupilot"][-2:] == [
        "SIM_SHOVE_TIME 0", "SIM_SHOVE_Z 0"], sim["ardupilot"]  # put back newest first, after the Ctrl-C
    assert not journals.exists() or not list(journals.glob("*.json"))
    # The Ctrl-C is offboard run's: the vehicle was handed over (LOITER confirmed) before the run exited.
    (ap,) = json.loads((tmp_path / "ardupilot" / "results.json").read_text())["results"]
    assert ap["interrupted"] and ap["handover"] == {"mode": "LOITER", "confirmed": True}, ap.get("handover")
    res = json.loads((tmp_path / "px4" / "results.json").read_text())
    (r,) = res["results"]
    assert r["status"] == "passed" and r["autopilot"] == "px4", r.get("failures")
    assert r["metrics"]["injection"]["restored_how"] == "in flight"
    assert r["metrics"]["inject_peak_error_m"] > 0.0 and r["metrics"]["inject_window_complete"]


def test_the_report_lists_each_disturbance_response(flown, tmp_path: Path) -> None:
    from offboard.hil.report import write_report

    results = list(flown.values())
    text = write_report(results, tmp_path, {"target": "mock", "target_kind": "mock"}, figures=False).read_text()
    assert "## Disturbances (through the simulator's parameters)" in text
    r = flown[("payload-step", "pid", "ardupilot", "mock")]
    peak_mm = f"{1e3 * r['metrics']['inject_peak_error_m']:.1f}"
    row = next(ln for ln in text.splitlines() if ln.startswith("| payload-step | pid | ardupilot |"))
    assert f"| {peak_mm} |" in row and row.endswith("| yes |")
    assert "- inject: disturbance started: payload +30 %" in text
