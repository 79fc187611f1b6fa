"""The real SITLs' simulation parameters in the mock (sitl_mock/sim_params.py), against analytic expectations.

Each expected value is computed here from the simulator's own equations, independently of the mock's code
path: PX4 SIH (sih.cpp: T_i = T_MAX·u_i, roll / pitch torque from T_MAX, yaw from Q_MAX, drag −KDV·v,
mass in ΣF / m) and ArduPilot SITL (SITL_State.cpp: the wind's low-pass of time constant TC / 2π, its
square-law height profile; SIM_Aircraft.cpp: the wind's "from" direction and turbulence, the shove;
SIM_Motor.cpp: PWM → command → thrust for SIM_ENGINE_MUL).
"""

from __future__ import annotations

import math
import statistics

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.config import load_mock_config
from sitl_mock.multirotor import MultirotorState, thrust_curve_factor
from sitl_mock.sim_params import engine_mul_map
from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle

NO_DRAG = {"plant": {"airframe": {"drag_coeff_frd_n_per_m_s": [0.0, 0.0, 0.0]}}}
ALT = (0.0, 0.0, -10.0)


def vehicle(personality: str, *layers: dict, vehicle_name: str | None = None) -> MockVehicle:
    """A mock vehicle (not started: its physics and personality, stepped by hand) hovering at 10 m."""
    over = [(layer, "test") for layer in layers]
    if vehicle_name:
        over.insert(0, ({"vehicle": vehicle_name}, "test"))
    veh = MockVehicle(load_mock_config(personality, overrides=over))
    veh.physics.reset(veh.physics.hover_state(ALT))
    return veh


def set_param(veh: MockVehicle, name: str, value: float | int) -> None:
    """What a PARAM_SET does in the personality (handle_param: the value, then its on_set)."""
    spec = veh.personality.params[name]
    spec.value = value
    assert spec.on_set is not None
    spec.on_set(value)


def step(veh: MockVehicle, thrust: float, n: int = 1) -> None:
    """*n* physics steps as the vehicle loop takes them: the simulator's step first (its wind, its shove)."""
    phys, sim = veh.physics, veh.personality.sim
    for _ in range(n):
        wind = sim.step(round(phys.t_s * 1e6)) if sim is not None and sim.active else None
        phys.step(thrust, (0.0, 0.0, 0.0), wind)


# ------------------------------------------------------------------------------------------------ PX4 SIH
def test_sih_parameters_exist_with_the_airframes_values_and_px4s_types() -> None:
    for name, m, t_max in (("px4-sih-quadx", 1.0, 5.0), ("quad-x", 2.0, 58.86 / 4)):
        veh = vehicle("px4", vehicle_name=name)
        p = veh.personality.params
        assert p["SIH_MASS"].value == m and p["SIH_T_MAX"].value == pytest.approx(t_max, rel=1e-15)
        assert {p[n].mav_type for n in ("SIH_MASS", "SIH_T_MAX", "SIH_KDV")} == {mavlink.MAV_PARAM_TYPE_REAL32}
        assert "SIH_WIND_N" not in p  # px4.sih.wind_params: false, as the recorded SITL
    veh = vehicle("px4", {"px4": {"sih": {"wind_params": True}}})
    assert veh.personality.params["SIH_WIND_N"].value == 0.0 and "SIH_WIND_E" in veh.personality.params


def test_sih_mass_1_to_1p3_at_the_old_hover_thrust_sinks_at_g_times_1_minus_m0_over_m1() -> None:
    veh = vehicle("px4", NO_DRAG, vehicle_name="px4-sih-quadx")
    phys, g = veh.physics, veh.physics.params.gravity_m_s2
    h = phys.params.hover_throttle  # m g / (4 T_MAX): exactly the weight of 1 kg
    step(veh, h)
    assert phys.accel_ned_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    j0 = phys.inertia_kg_m2
    set_param(veh, "SIH_MASS", 1.3)
    assert phys.mass_kg == pytest.approx(1.3, rel=1e-15)
    assert phys.inertia_kg_m2 == j0  # SIH keeps SIH_IXX ...: a set of SIH_MASS changes the mass only
    for _ in range(200):
        step(veh, h)
        assert phys.accel_ned_m_s2 == pytest.approx((0.0, 0.0, g * (1.0 - 1.0 / 1.3)), rel=1e-12, abs=1e-12)
    assert any(e.kind == "sim" and "SIH_MASS 1.3" in e.detail for e in veh.events)


def test_sih_t_max_scales_every_rotors_thrust_and_roll_torque_but_not_the_yaw_torque() -> None:
    """SIH: T_i = T_MAX u_i, M_roll = L T_MAX (…), M_yaw = Q_MAX (…): T_MAX 5 → 3.6 N scales the first two by
    0.72 and leaves the third. The rotors are given unequal speeds (a very slow motor lag keeps them) and the
    body starts at rest, so each angular acceleration is the torque over the inertia."""
    lag = {"plant": {"airframe": {"motor_time_constant_s": 1.0e6}}}
    omegas = (900.0, 1000.0, 950.0, 1020.0)
    accel = {}
    for t_max in (5.0, 3.6):
        veh = vehicle("px4", NO_DRAG, lag, vehicle_name="px4-sih-quadx")
        phys = veh.physics
        phys.reset(MultirotorState(pos_ned_m=ALT, rotor_rad_s=omegas))
        set_param(veh, "SIH_T_MAX", t_max)
        step(veh, 0.5)
        accel[t_max] = (phys.accel_ned_m_s2, phys.omega_frd_rad_s)
    p = phys.params
    b, d, lever = p.thrust_coeff_n_per_rad2_s2, p.drag_coeff_n_m_per_rad2_s2, p.arm_length_m / math.sqrt(2)
    sq = [w * w for w in omegas]
    g = p.gravity_m_s2
    for t_max, k in ((5.0, 1.0), (3.6, 0.72)):
        (_, _, az), (wx, wy, wz) = accel[t_max]
        thrust = k * b * sum(sq)
        assert az == pytest.approx(g - thrust / p.mass_kg, rel=1e-6)
        dt = 0.001
        assert wx / dt == pytest.approx(k * b * lever * (-sq[0] + sq[1] + sq[2] - sq[3]) / p.ixx_kg_m2, rel=1e-5)
        assert wy / dt == pytest.approx(k * b * lever * (sq[0] - sq[1] + sq[2] - sq[3]) / p.iyy_kg_m2, rel=1e-5)
        assert wz / dt == pytest.approx(d * (sq[0] + sq[1] - sq[2] - sq[3]) / p.izz_kg_m2, rel=1e-5)  # no k


def test_sih_kdv_is_an_isotropic_linear_drag() -> None:
    veh = vehicle("px4", vehicle_name="quad-x")  # anisotropic body drag [0.35, 0.35, 0.5] before the set
    phys = veh.physics
    phys.reset(MultirotorState(pos_ned_m=ALT, vel_ned_m_s=(3.0, -2.0, 1.0), rotor_rad_s=(phys.hover_rotor_rad_s,) * 4))
    set_param(veh, "SIH_KDV", 2.0)
    assert phys.drag_frd_n_per_m_s == (2.0, 2.0, 2.0)
    ref = vehicle("px4", NO_DRAG, vehicle_name="quad-x").physics
    ref.reset(phys.state)
    phys.step(0.5, (0.0, 0.0, 0.0))
    ref.step(0.5, (0.0, 0.0, 0.0))
    drag = tuple(a - r for a, r in zip(phys.accel_ned_m_s2, ref.accel_ned_m_s2))
    assert drag == pytest.approx((-2.0 * 3.0 / 2.0, 2.0 * 2.0 / 2.0, -2.0 * 1.0 / 2.0), rel=1e-9)


def test_sih_wind_blows_from_the_direction_its_parameters_name() -> None:
    """sih.cpp: v_apparent = v + (WIND_N, WIND_E, 0): the air moves at −(WIND_N, WIND_E); a vehicle at rest
    feels the drag KDV·(−WIND) / m."""
    veh = vehicle("px4", {"px4": {"sih": {"wind_params": True}}}, vehicle_name="px4-sih-quadx")
    set_param(veh, "SIH_WIND_N", 3.0)
    set_param(veh, "SIH_WIND_E", -1.0)
    assert veh.personality.sim.active and veh.personality.sim.step(0) == (-3.0, 1.0, 0.0)
    phys = veh.physics
    step(veh, phys.params.hover_throttle)
    assert phys.accel_ned_m_s2[:2] == pytest.approx((-3.0, 1.0), rel=1e-9)  # KDV 1 N/(m/s), 1 kg


# ------------------------------------------------------------------------------------------------ ArduPilot
def test_sim_parameters_exist_with_ardupilots_defaults_and_types() -> None:
    p = vehicle("ardupilot").personality.params
    assert p["SIM_WIND_DIR"].value == 180.0 and p["SIM_WIND_TC"].value == 5.0 and p["SIM_WIND_T_ALT"].value == 60.0
    assert p["SIM_ENGINE_MUL"].value == 0.0 and p["SIM_ENGINE_FAIL"].value == 0
    assert p["SIM_ENGINE_FAIL"].mav_type == mavlink.MAV_PARAM_TYPE_INT32
    assert p["SIM_SHOVE_TIME"].mav_type == mavlink.MAV_PARAM_TYPE_INT32
    assert p["SIM_WIND_T"].mav_type == mavlink.MAV_PARAM_TYPE_INT8
    assert p["SIM_WIND_SPD"].mav_type == mavlink.MAV_PARAM_TYPE_REAL32
    assert not vehicle("ardupilot").personality.sim.active  # nothing set: the vehicle skips it


def test_wind_rises_through_a_low_pass_of_tc_over_2_pi_and_blows_from_sim_wind_dir() -> None:
    veh = vehicle("ardupilot", NO_DRAG)
    sim, phys = veh.personality.sim, veh.physics
    set_param(veh, "SIM_WIND_T", 1)  # no height profile
    set_param(veh, "SIM_WIND_DIR", 45.0)
    t0_us = 20_000_000  # long after the 5 s start delay: the direction has settled on 45 deg by then
    phys.reset(phys.state, t0_s=t0_us * 1e-6)
    set_param(veh, "SIM_WIND_SPD", 6.0)
    rc = 5.0 / (2.0 * math.pi)  # calc_lowpass_alpha_dt(dt, 1 / TC): RC = 1 / (2 pi / TC)
    alpha = 0.001 / (0.001 + rc)
    n = round(rc / 0.001)
    for i in range(n):
        wind = sim.step(t0_us + 1000 * i)
    speed = 6.0 * (1.0 - (1.0 - alpha) ** n)
    assert speed == pytest.approx(6.0 * (1.0 - math.exp(-1.0)), rel=2e-3)  # the time constant is TC / 2 pi
    c = math.cos(math.radians(45.0))
    # From 45 deg (north-east): the air moves toward the south-west.
    assert wind == pytest.approx((-speed * c, -speed * c, 0.0), rel=1e-6)


def test_the_wind_force_is_the_airframes_drag_on_the_air_velocity() -> None:
    veh = vehicle("ardupilot")  # ardupilot-sitl-quad: 3 kg, SIM_Motor's momentum drag 0.724 N/(m/s)
    phys = veh.physics
    phys.reset(phys.hover_state(ALT), t0_s=30.0)
    for name, value in (("SIM_WIND_T", 1), ("SIM_WIND_TC", 0.1), ("SIM_WIND_DIR", 90.0), ("SIM_WIND_SPD", 5.0)):
        set_param(veh, name, value)
    step(veh, phys.params.hover_throttle, 1000)  # the 16 ms filter has long risen (a residual of e^-61)
    ax, ay, _ = phys.accel_ned_m_s2
    vx, vy, _ = (v - a * 0.001 for v, a in zip(phys.vel_ned_m_s, phys.accel_ned_m_s2))  # at the step start
    c, m = 0.724, 3.0
    assert ay == pytest.approx(c * (-5.0 - vy) / m, rel=1e-6)  # from the east: pushed west
    assert ax == pytest.approx(-c * vx / m, abs=1e-9)


def test_the_default_height_profile_weakens_the_wind_below_sim_wind_t_alt() -> None:
    veh = vehicle("ardupilot")
    sim = veh.personality.sim
    veh.physics.reset(veh.physics.hover_state((0.0, 0.0, -2.5)), t0_s=30.0)
    set_param(veh, "SIM_WIND_TC", 0.1)
    set_param(veh, "SIM_WIND_SPD", 6.0)
    for i in range(500):
        sim.step(30_000_000 + 1000 * i)
    assert sim.wind_speed_at(2.5) == pytest.approx(6.0 * math.sqrt(2.5 / 60.0), rel=1e-9)  # 1.22 m/s
    assert sim.wind_speed_at(80.0) == pytest.approx(6.0, rel=1e-9)


def test_turbulence_has_the_sitls_deviation_and_correlation_time() -> None:
    """SIM_Aircraft::update_wind: the vertical part is h ← 0.98 h + 10·TURB·N(0,1)·0.02 per step of the SITL's
    1200 Hz: a standard deviation of 10·TURB·√(0.02/1.98) = 1.005 TURB and a correlation time of
    −1 / (1200 ln 0.98) = 41.2 ms, which the mock keeps at its own step."""
    veh = vehicle("ardupilot")
    sim = veh.personality.sim
    set_param(veh, "SIM_WIND_TURB", 2.0)
    zs = [sim.step(1000 * i)[2] for i in range(60_000)]  # 60 s, in the air, no mean wind (before 5 s: none)
    sd = statistics.pstdev(zs)
    assert sd == pytest.approx(2.0 * 10.0 * math.sqrt(0.02 / 1.98), rel=0.1)
    tau_steps = round(-1.0 / (1200.0 * math.log(0.98)) / 0.001)  # 41 steps of 1 ms
    mean = statistics.fmean(zs)
    cov = statistics.fmean((a - mean) * (b - mean) for a, b in zip(zs, zs[tau_steps:]))
    assert cov / sd**2 == pytest.approx(math.exp(-1.0), abs=0.08)


def test_engine_mul_maps_the_pwm_as_sim_motor_does() -> None:
    """servo = (servo − 1000)·MUL + 1000 on AP_Motors' PWM; the motor's command c = (pwm − 1150)/800 and its
    thrust (1 − 0.65) c + 0.65 c², computed here by hand at the SITL quad's hover (thrust 0.3677)."""
    motor = load_mock_config("ardupilot").ardupilot.sitl.motor
    u = 0.3677
    c = (-0.35 + math.sqrt(0.35**2 + 4 * 0.65 * u)) / (2 * 0.65)
    pwm = 1150.0 + 800.0 * c
    c2 = ((pwm - 1000.0) * 0.75 + 1000.0 - 1150.0) / 800.0
    expected = 0.35 * c2 + 0.65 * c2 * c2
    assert engine_mul_map(u, 0.75, motor) == pytest.approx(expected, rel=1e-12)
    assert expected / u == pytest.approx(0.55, abs=0.005)  # "75 %" leaves 55 % of the thrust at hover
    assert engine_mul_map(u, 1.0, motor) == pytest.approx(u, rel=1e-12)
    assert engine_mul_map(u, 0.0, motor) == 0.0 and engine_mul_map(0.01, 0.75, motor) == 0.0  # below spin_min


def test_a_weak_motor_1_gives_the_roll_pitch_and_yaw_torque_of_its_lost_thrust() -> None:
    """SIM_ENGINE_MUL 0.75 on servo 1 (SIM_ENGINE_FAIL bit 0): motor 1 (front-right of the X) loses
    ΔT = (T_max/4)(u − u'); with the body at rest the angular accelerations are (l/√2) ΔT / Ixx about roll,
    −(l/√2) ΔT / Iyy about pitch and −(d/b) ΔT / Izz about yaw (its drag torque goes with its speed)."""
    veh = vehicle("ardupilot", NO_DRAG)
    phys = veh.physics
    p = phys.params
    u = p.hover_throttle
    set_param(veh, "SIM_ENGINE_MUL", 0.75)
    set_param(veh, "SIM_ENGINE_FAIL", 1)
    u1 = engine_mul_map(u, 0.75, veh.config.ardupilot.sitl.motor)
    f = thrust_curve_factor(p)  # ~1e-5: the airframe is linear in u up to the rounding of its hover throttle

    def thrust(x: float) -> float:
        return p.max_thrust_n / 4 * (f * x * x + (1 - f) * x)

    w = [math.sqrt(thrust(x) / p.thrust_coeff_n_per_rad2_s2) for x in (u1, u, u, u)]
    phys.reset(MultirotorState(pos_ned_m=ALT, rotor_rad_s=tuple(w)))  # the rotors already at their commands
    phys.step(u, (0.0, 0.0, 0.0))
    assert phys.motor_commands == pytest.approx((u, u, u, u), rel=1e-12)  # the mixer is not told
    d_t = thrust(u) - thrust(u1)
    lever, dt = p.arm_length_m / math.sqrt(2), 0.001
    wx, wy, wz = phys.omega_frd_rad_s
    assert wx / dt == pytest.approx(lever * d_t / p.ixx_kg_m2, rel=1e-9)
    assert wy / dt == pytest.approx(-lever * d_t / p.iyy_kg_m2, rel=1e-9)
    assert wz / dt == pytest.approx(-p.drag_coeff_n_m_per_rad2_s2 / p.thrust_coeff_n_per_rad2_s2 * d_t / p.izz_kg_m2,
                                    rel=1e-9)
    set_param(veh, "SIM_ENGINE_FAIL", 0)
    phys.reset(phys.hover_state(ALT))
    phys.step(u, (0.0, 0.0, 0.0))
    assert phys.omega_frd_rad_s == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_a_shove_pushes_in_the_body_frame_for_shove_time_then_resets_it() -> None:
    veh = vehicle("ardupilot", NO_DRAG)
    phys, sim = veh.physics, veh.personality.sim
    phys.reset(phys.hover_state(ALT, yaw_rad=math.pi / 2), t0_s=30.0)  # nose east: body x is NED y
    set_param(veh, "SIM_SHOVE_X", 4.0)
    set_param(veh, "SIM_SHOVE_TIME", 300)
    h = phys.params.hover_throttle
    for _ in range(300):
        step(veh, h)
        assert phys.accel_ned_m_s2 == pytest.approx((0.0, 4.0, 0.0), abs=1e-9)
    step(veh, h)
    assert phys.accel_ned_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert veh.personality.params["SIM_SHOVE_TIME"].value == 0  # the SITL sets it back itself
    assert not sim.active
    assert phys.vel_ned_m_s[1] == pytest.approx(4.0 * 0.3, rel=1e-9)


def test_a_shove_stopped_early_leaves_the_sitls_start_time_so_the_next_one_ends_at_once() -> None:
    veh = vehicle("ardupilot", NO_DRAG)
    phys = veh.physics
    phys.reset(phys.hover_state(ALT), t0_s=30.0)
    h = phys.params.hover_throttle
    set_param(veh, "SIM_SHOVE_X", 4.0)
    set_param(veh, "SIM_SHOVE_TIME", 1000)
    step(veh, h, 100)
    set_param(veh, "SIM_SHOVE_TIME", 0)  # stopped during the shove (what a restore does then)
    step(veh, h, 2000)
    set_param(veh, "SIM_SHOVE_TIME", 1000)
    step(veh, h)
    assert phys.accel_ned_m_s2[0] == pytest.approx(0.0, abs=1e-9)  # add_shove_forces: now − start ≥ TIME
    assert veh.personality.params["SIM_SHOVE_TIME"].value == 0


async def test_the_sim_parameters_answer_param_set_over_mavlink_with_their_types() -> None:
    cfg, p_vehicle, p_client = mock_config("ardupilot", vehicle="ardupilot-sitl-quad")
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, MockVehicle(cfg) as veh:
        v = await gcs.param_set("SIM_ENGINE_FAIL", 1.0, mavlink.MAV_PARAM_TYPE_INT32)
        assert v.param_value == 1.0 and v.param_type == mavlink.MAV_PARAM_TYPE_INT32
        v = await gcs.param_get("SIM_WIND_DIR")
        assert v.param_value == 180.0 and v.param_type == mavlink.MAV_PARAM_TYPE_REAL32
        assert veh.physics._cmd_map is not None  # SIM_ENGINE_FAIL set (with MUL 0: motor 1 cut, as the SITL)
    cfg, p_vehicle, p_client = mock_config("px4", vehicle="px4-sih-quadx")
    async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs, MockVehicle(cfg) as veh:
        v = await gcs.param_set("SIH_MASS", 1.3, mavlink.MAV_PARAM_TYPE_REAL32)
        assert v.param_value == pytest.approx(1.3, rel=1e-7) and veh.physics.mass_kg == pytest.approx(1.3, rel=1e-7)
