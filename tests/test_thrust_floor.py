"""The collective-thrust floor in flight (``controller.limits.min_thrust_of_weight``, 0.2 in the daemon's
defaults): at zero thrust a quadrotor's mixer has no roll / pitch authority (PX4 keeps MPC_THR_MIN,
ArduCopter MOT_SPIN_MIN), so the law never commands less than 0.2 m g while it flies.

References: the floor's own definition (max of min_thrust_n and the fraction of m g), and the flight
that showed the need — loss-latency on the ArduPilot mock, where the climb-out after ArduCopter's spool
cut the thrust to 0 under 30 ms of latency and the airframe rolled through 175° (max tilt 3.06 rad).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from offboard.control import make_controller
from offboard.control.types import Reference, VehicleState
from offboard.daemon.config import load_daemon_settings
from offboard.hil.runner import Job, run_job

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios" / "hil"


def test_floor_is_the_larger_of_newtons_and_the_weight_fraction() -> None:
    lim = load_daemon_settings().controller.limits
    assert lim.min_thrust_of_weight == 0.2
    assert lim.thrust_floor_n(19.62) == pytest.approx(0.2 * 19.62)
    assert dataclasses.replace(lim, min_thrust_n=10.0).thrust_floor_n(19.62) == 10.0
    assert dataclasses.replace(lim, min_thrust_of_weight=0.0).thrust_floor_n(19.62) == lim.min_thrust_n


@pytest.mark.parametrize("variant", ["robust", "pid"])
def test_a_free_fall_demand_gets_the_floor(variant: str) -> None:
    settings = load_daemon_settings(sets=[f"controller.variant={variant}"])
    cfg = settings.controller
    ctrl = make_controller(cfg, output="rates")
    # 8 m above the target, climbing at 3 m/s: the law wants as little thrust as it can get.
    st = VehicleState(pos_enu_m=(0.0, 0.0, 10.0), vel_enu_m_s=(0.0, 0.0, 3.0), euler_rad=(0.0, 0.0, 0.0),
                      euler_rate_rad_s=(0.0, 0.0, 0.0))
    ref = Reference(pos_enu_m=(0.0, 0.0, 2.0), yaw_rad=0.0)
    out = None
    for k in range(50):
        out = ctrl.step(0.01 * k, st, ref)
    assert out is not None
    assert out.thrust_n == pytest.approx(0.2 * cfg.model.weight_n, rel=1e-9)


#: The link-fault seed of the flight. Over the in-process link (issue 20) the scenario's own seed (1)
#: flies another lossy flight than over UDP, one that stays below 90° without the floor too; over fault
#: seeds 2-17, with take-offs that do not wait for the motors, 7 flights flip without the floor (max tilt
#: 3.04-3.10 rad) and none with it (≤ 0.79 rad, hover RMS ≤ 10 mm). Seed 3 is the first of them. With the
#: wait none of seeds 2-17 flips without the floor (flown once each: max tilt 0.66-1.12 rad, hover ≤ 10.0 mm).
#: (This lossy flight is not always the same flight run to run on a loaded machine: seed 4 without the wait
#: gave max tilt 0.69, 3.07 and 2.29 rad in three runs; seed 3 flipped in every run seen.)
FAULT_SEED = 3


def _loss_latency_on_ardupilot(tmp_path: Path, floor: float, waits_for_motors: bool) -> dict:
    res = run_job(Job(scenario_path=str(SCENARIOS / "loss-latency.yaml"), controller=None, personality="ardupilot",
                      out_dir=str(tmp_path / f"floor-{floor}-{waits_for_motors}"), figures=False, save_series=False,
                      mock_overrides={"faults": {"seed": FAULT_SEED}},
                      offboard_overrides={"controller": {"limits": {"min_thrust_of_weight": floor}},
                                          "daemon": {"takeoff_waits_for_motors": waits_for_motors}},
                      overrides_source="test"))
    return json.loads(json.dumps(res["metrics"]))


def test_no_flip_after_the_spool_under_latency_with_the_floor(tmp_path: Path) -> None:
    # The flight that showed the need: a take-off that does not wait for the motors (what the law did before
    # daemon.takeoff_waits_for_motors), whose wound-up climb-out the law then cut to zero thrust.
    with_floor = _loss_latency_on_ardupilot(tmp_path, 0.2, waits_for_motors=False)
    without = _loss_latency_on_ardupilot(tmp_path, 0.0, waits_for_motors=False)
    assert with_floor["max_tilt_rad"] < math.pi / 2          # never past 90°
    assert without["max_tilt_rad"] > math.pi / 2             # what the floor prevents
    assert with_floor["rms_position_error_m"] <= 0.03         # and the hover still meets the scenario


def test_a_take_off_that_waits_for_the_motors_does_not_flip_even_without_the_floor(tmp_path: Path) -> None:
    # The cause removed (tests/test_takeoff_motors.py): no wind-up on the ground, no fast climb-out to cut.
    flight = _loss_latency_on_ardupilot(tmp_path, 0.0, waits_for_motors=True)
    assert flight["max_tilt_rad"] < math.pi / 2
    assert flight["rms_position_error_m"] <= 0.03
