"""The personalities' default vehicles: PX4 SIH's quadrotor and ArduPilot SITL's `quad`, against the
figures a real SITL showed (../shared/spec/autopilot-mavlink.md, "Observed") and SIH's own equations.

Reference numbers: real PX4 SIH (airframe 10040) — thrust 0.75, zero rates, 2 s from the ground climbs
5.9 m; 2.5 s at 0.75 then 2 s of 30 deg/s yaw at 0.5 climbs 10.1 m and turns 46 deg; hover about 0.49;
ArduCopter SITL quad — thrust 0.36-0.37 holds altitude with GUID_OPTIONS 8. Tolerances: the issue's
(±1 m, ±20 %); see docs/mock-fidelity.md.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.frames import euler_from_quat
from offboard.hil.scenario import load_scenario
from sitl_mock.config import load_mock_config
from sitl_mock.multirotor import Multirotor, load_vehicle
from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle

ACCEPTED = 0
SIH = load_vehicle("px4-sih-quadx")
AP_QUAD = load_vehicle("ardupilot-sitl-quad")


def test_each_personality_flies_its_sitl_airframe_by_default_and_the_scenarios_keep_quad_x() -> None:
    assert load_mock_config("px4").plant.name == "px4-sih-quadx"
    assert load_mock_config("ardupilot").plant.name == "ardupilot-sitl-quad"
    assert load_mock_config("px4", vehicle="quad-x").plant.name == "quad-x"  # --vehicle still wins
    for name in ("paper-hover", "figure8", "takeoff-hover", "payload-30pct"):
        sc = load_scenario(f"config/scenarios/hil/{name}.yaml")
        assert load_mock_config("px4", overrides=[(sc.mock, sc.path)]).plant.name == "quad-x", name


def test_the_ardupilot_tune_of_quad_x_is_layered_over_the_personality_and_under_the_user() -> None:
    # config/mock/tunes/ardupilot-quad-x.yaml: no rate-target acceleration limit on the paper's quad.
    tuned = load_mock_config("ardupilot", vehicle="quad-x").ardupilot.params
    assert (tuned.ATC_ACCEL_R_MAX, tuned.ATC_ACCEL_P_MAX, tuned.ATC_ACCEL_Y_MAX) == (0.0, 0.0, 27000.0)
    # ArduCopter's own airframe keeps the logged defaults; --set still wins over the tune.
    assert load_mock_config("ardupilot").ardupilot.params.ATC_ACCEL_R_MAX == 110000.0
    assert load_mock_config("ardupilot", vehicle="quad-x",
                            sets=["ardupilot.params.ATC_ACCEL_R_MAX=50000"]).ardupilot.params.ATC_ACCEL_R_MAX == 50000.0


def test_sih_hovers_at_m_g_over_four_t_max_as_sih_does() -> None:
    # SIH: T = SIH_T_MAX u per motor (linear), so hover is m g / (4 T_max) = 9.8084 / 20.
    assert SIH.hover_throttle == pytest.approx(SIH.mass_kg * SIH.gravity_m_s2 / 20.0, abs=1e-9)
    phys = Multirotor(SIH)
    phys.reset(phys.hover_state((0.0, 0.0, -5.0)))
    phys.run(3.0, SIH.hover_throttle)
    assert abs(phys.vel_ned_m_s[2]) < 1e-6 and abs(phys.pos_ned_m[2] + 5.0) < 1e-5
    assert 0.485 < SIH.hover_throttle < 0.495  # the real SITL hovered at about 0.49


def test_sih_open_loop_climb_at_0_75_for_2_s() -> None:
    phys = Multirotor(SIH)
    phys.run(2.0, 0.75)
    climb = -phys.pos_ned_m[2]
    # Without motor lag SIH's equations give a(t) = (4 T_max u − m g − KDV v)/m: the analytic climb
    # is an upper bound; 50 ms of lag costs a few tenths of a metre.
    a, k = (20.0 * 0.75 - SIH.weight_n) / SIH.mass_kg, 1.0 / SIH.mass_kg
    upper = a / k * (2.0 - (1.0 - math.exp(-k * 2.0)) / k)
    assert climb < upper
    assert climb == pytest.approx(5.9, abs=1.0)  # the real SITL: 5.9 m


def test_sih_mavsdk_sequence_climb_and_yaw_lag() -> None:
    phys = Multirotor(SIH)
    phys.run(2.5, 0.75)
    turned, prev = 0.0, euler_from_quat(phys.q_ned_frd)[2]
    for _ in range(2000):  # 2 s of 30 deg/s about body z at 0.5
        phys.step(0.5, (0.0, 0.0, math.radians(30.0)))
        yaw = euler_from_quat(phys.q_ned_frd)[2]
        turned += math.remainder(yaw - prev, math.tau)
        prev = yaw
    assert -phys.pos_ned_m[2] == pytest.approx(10.1, rel=0.2)  # the real SITL: 10.1 m
    assert math.degrees(turned) == pytest.approx(46.0, rel=0.2)  # the real SITL: 46 deg (not 60: MC_YAW_TQ_CUTOFF)


def test_ardupilot_quad_holds_at_the_recorded_hover_thrust() -> None:
    phys = Multirotor(AP_QUAD)
    phys.reset(phys.hover_state((0.0, 0.0, -3.0)))
    phys.run(3.0, 0.3677)
    assert abs(phys.vel_ned_m_s[2]) < 1e-3
    assert AP_QUAD.hover_throttle == pytest.approx(0.3677)  # the recorded hovers: 0.3678, 0.3676


async def test_px4_hold_takeoff_land_and_disarm_on_the_sih_vehicle() -> None:
    """PX4's own control (sitl_mock.position_control) flies the SIH vehicle: takeoff, Hold, land."""
    cfg, p_vehicle, p_client = mock_config("px4")
    assert cfg.plant.name == "px4-sih-quadx"
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs:
        async with MockVehicle(cfg) as veh:
            assert await gcs.arm() == ACCEPTED
            assert (await gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)).result == ACCEPTED
            await veh.clock.sleep(8.0)
            assert veh.mode == "AUTO.LOITER"  # takeoff done: MIS_TAKEOFF_ALT 2.5 m
            z = []
            for _ in range(50):
                await veh.clock.sleep(0.1)
                z.append(veh.truth.pos_ned_m[2])
            assert max(z) - min(z) < 0.05 and sum(z) / len(z) == pytest.approx(-2.5, abs=0.2)
            assert math.hypot(*veh.truth.pos_ned_m[:2]) < 0.1
            assert (await gcs.command(mavlink.MAV_CMD_NAV_LAND, *[math.nan] * 7)).result == ACCEPTED
            t_land = veh.sim_time_s
            while veh.armed:
                await veh.clock.sleep(0.1)
                assert veh.sim_time_s - t_land < 20.0
            # 2.5 m at MPC_LAND_SPEED 0.7 m/s + land detection + COM_DISARM_LAND 2 s.
            assert veh.sim_time_s - t_land == pytest.approx(2.5 / 0.7 + 1.0 + 2.0, abs=1.5)
