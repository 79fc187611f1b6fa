"""Every reference kind flown through the Python API on the bundled mock (``mock:px4``: in-process, lockstep,
the paper's quad-X reporting its exact truth), judged against the same path flown as its mission
(config/scenarios/paths/, the flights of docs/trajectories.md's table, here flown again beside it):

* the API flies exactly the plan: the reference of every tick of the command is the trajectory planned from
  the point held, to 1e-9 m (as tests/test_hil_paths.py checks of the mission);
* nothing outside the limits commanded: the plan keeps the vehicle's limits; the law's tilt and body-rate
  setpoints stay within theirs;
* tracking RMS (``offboard.metrics.tracking_segment_metrics``, the harness's own definition, over the
  command's window: lead-in included) within the scenario's mock band, and within 10 % of the mission's:
  the same plan, law and vehicle, only the state the path starts from differs (the API's take-off climbs
  straight to the hover point, the mission's climbs 1.5 m and steps up), which moved the RMS by 0.05-0.19 mm
  (0.7-2.4 %) when measured (docs/api.md has the figures);
* the flight ends as asked: the land requested, confirmed, disarmed.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from api_paths import NAMES, fly_path, scenario
from flight_checks import assert_commands_within, assert_flew_the_plan, assert_plan_within

from offboard.daemon.outcome import HandOver, StopCause
from offboard.demo import fly_mock
from offboard.metrics import tracking_segment_metrics
from offboard.trajectory import Limits

#: How far the API's tracking RMS may be from the mission's, relative (module docstring).
MISSION_MARGIN = 0.10


async def _mission_rms(name: str) -> float:
    """The tracking RMS of the path flown as its mission (``offboard hil run``'s flight, :func:`fly_mock`)."""
    sc = scenario(name)
    run = await fly_mock("px4", sc.mission, mock_overrides=[(sc.mock, str(sc.path))], name=sc.name)
    log = {re.sub(r" \([\w-]+\)", "", text): t for t, text in run.mission_log}
    s = {k: np.asarray(v, dtype=float) for k, v in run.result.record.rows.items()}
    m = tracking_segment_metrics(s, log["segment 1 started"], log["segment 1 done"])
    return float(m["rms_tracking_error_m"])


@pytest.mark.parametrize("name", NAMES)
async def test_a_path_flown_through_the_api_is_the_plan_within_limits_and_tracked_as_its_mission(name: str) -> None:
    flight = await fly_path(name)
    res, leg, s = flight.result, flight.leg, flight.series
    assert res.stop.cause is StopCause.LAND_REQUESTED and res.ok
    assert res.handover == HandOver("AUTO.LAND", confirmed=True, disarmed=True)

    plan = leg.trajectory
    assert plan is not None
    assert_flew_the_plan(s, plan, leg.t_start_s, leg.t_done_s)
    assert_plan_within(plan, Limits.from_settings(flight.settings))
    assert_commands_within(s, flight.settings.controller.limits)

    # Tracked within the scenario's band, and as its mission is.
    m = tracking_segment_metrics(s, leg.t_start_s, leg.t_done_s)
    band = flight.scenario.targets["mock"].layer.criteria
    assert m["rms_tracking_error_m"] <= band["segments.1.rms_tracking_error_m"]["max"]
    assert m["max_tracking_error_m"] <= band["segments.1.max_tracking_error_m"]["max"]
    mission = await _mission_rms(name)
    assert abs(m["rms_tracking_error_m"] - mission) <= MISSION_MARGIN * mission
