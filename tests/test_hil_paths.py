"""Closed loop: every planned kind flown to completion on the bundled mock in lockstep, through the CLI path
(``offboard hil run config/scenarios/paths``), judged by the scenarios' criteria; then checked again here
from each flight's series, independently of the harness's metrics:

* the reference the daemon flew is the planned trajectory, tick by tick (re-planned here from the hover
  before it, which is where a planned segment starts);
* that plan keeps the daemon's limits (dense samples), and the recorded reference's speeds and
  accelerations (central differences) agree with the plan's;
* the law commanded nothing outside its limits (tilt, body rates);
* the tracking RMS recomputed from the series is the one reported, and within the scenario's band.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from flight_checks import assert_commands_within, assert_flew_the_plan, assert_plan_within

from offboard.cli import main
from offboard.conf import CONFIG_DIR
from offboard.control.types import Reference
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.mission import Hover, plan_segment
from offboard.hil.scenario import load_scenario
from offboard.trajectory import Limits

PATHS_DIR = CONFIG_DIR / "scenarios" / "paths"


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("paths")
    rc = main(["hil", "run", str(PATHS_DIR), "--jobs", "2", "--no-plots", "--no-record", "--out", str(out)])
    res = json.loads((out / "results.json").read_text())
    return {"rc": rc, "results": {r["scenario"]: r for r in res["results"]}}


def test_every_path_scenario_passes_its_criteria(flights: dict) -> None:
    results = flights["results"]
    assert set(results) == {"goto", "circle", "waypoints", "trajectory-file"}
    for name, r in results.items():
        assert r["status"] == "passed", (name, r.get("failures") or r.get("error"))
    assert flights["rc"] == 0


@pytest.mark.parametrize("name", ["goto", "circle", "waypoints", "trajectory-file"])
def test_the_flown_reference_is_the_plan_within_the_limits_and_tracked(flights: dict, name: str) -> None:
    r = flights["results"][name]
    m = r["metrics"]
    assert m["mission_complete"] and m["landed"]
    sc = load_scenario(PATHS_DIR / f"{Path(r['file']).name}")
    settings = load_daemon_settings(overrides=[(sc.offboard, sc.path)])
    limits = Limits.from_settings(settings)
    s = dict(np.load(Path(r["flight_dir"]) / "series.npz"))
    seg_m = m["segments"][1]
    hover = sc.mission.segments[0]
    assert isinstance(hover, Hover)
    start = Reference(pos_enu_m=hover.target_enu_m, yaw_rad=hover.yaw_rad)
    plan = plan_segment(sc.mission.segments[1], start, limits)  # type: ignore[arg-type]
    win, flown = assert_flew_the_plan(s, plan, seg_m["t_start_s"], seg_m["t_end_s"])
    # The plan keeps the limits; the recorded reference's differences agree with its peaks (to 1 %).
    assert_plan_within(plan, limits)
    p = plan.peaks
    assert seg_m["reference_max_speed_xy_m_s"] == pytest.approx(p.speed_xy_m_s, rel=0.01)
    assert seg_m["reference_max_acc_xy_m_s2"] == pytest.approx(p.acc_xy_m_s2, rel=0.01)
    assert_commands_within(s, settings.controller.limits)
    # Tracking: recomputed from the series, it is the reported value, and within the scenario's band.
    err = np.sqrt((s["x_m"][win] - flown[0]) ** 2 + (s["y_m"][win] - flown[1]) ** 2 + (s["z_m"][win] - flown[2]) ** 2)
    rms = float(np.sqrt(np.mean(err ** 2)))
    assert rms == pytest.approx(seg_m["rms_tracking_error_m"], rel=1e-9)
    assert rms <= sc.targets["mock"].layer.criteria["segments.1.rms_tracking_error_m"]["max"]


def test_a_heading_along_the_velocity_is_flown(flights: dict) -> None:
    """The circle's tangent heading: the vehicle's yaw follows the reference's (wrapped difference)."""
    s = dict(np.load(Path(flights["results"]["circle"]["flight_dir"]) / "series.npz"))
    seg = flights["results"]["circle"]["metrics"]["segments"][1]
    win = (s["t_s"] >= seg["t_start_s"]) & (s["t_s"] <= seg["t_end_s"])
    turned = np.unwrap(s["yaw_rad"][win])
    assert turned[-1] - turned[0] == pytest.approx(2 * math.pi, abs=0.05)  # one full turn of heading
    assert seg["rms_yaw_tracking_error_rad"] <= 0.02
