"""The ArduPilot personality's flight model against ArduPilot's own equations: SITL's `quad` frame
(libraries/SITL/SIM_Frame.cpp, SIM_Motor.cpp), the rate loop (AC_PID::update_all, LowPassFilter2p), the
GUIDED body-rate input path (AC_AttitudeControl: input shaping, sqrt_controller) and GUIDED's take-off.

Reference numbers are computed here from the sources' formulas and FrameModel defaults, not read back
from the vehicle file: mass 3 kg, diagonal_size 0.35 m (each motor's distance from the centre),
hoverThrOut 0.39, propExpo 0.65, mdrag_coef 0.2, disc_area 0.385 m², air at CMAC (584 m).
"""

from __future__ import annotations

import math

import pytest

from offboard.vehicle import RateControlGains
from sitl_mock.ac_attitude import BodyRateInput, inv_sqrt_controller, sqrt_controller
from sitl_mock.multirotor import Multirotor, MultirotorState, load_vehicle, torque_per_unit_n_m
from sitl_mock.rate_control import ArduPilotRateControl, RateControl, _LowPass2p
from sitl_mock.testing import Gcs, mock_config
from sitl_mock.vehicle import MockVehicle

AP_QUAD = load_vehicle("ardupilot-sitl-quad")
G = 9.80665
MASS, DIAG, HOVER_OUT, EXPO = 3.0, 0.35, 0.39, 0.65
T_HOVER = MASS * G / 4.0  # N per motor
RHO_CMAC = 1.225 * (1.0 - 2.25577e-5 * 584.0) ** 4.25588  # ISA density at 584 m (SITL get_air_density)


def _zero3() -> tuple[float, float, float]:
    return (0.0, 0.0, 0.0)


def test_quad_inertia_and_roll_authority_are_sim_frames() -> None:
    # SIM_Frame::init: 50 % of the mass on a ring of radius diagonal_size / 2.
    assert AP_QUAD.ixx_kg_m2 == pytest.approx(MASS * 0.25 * (DIAG / 2) ** 2, rel=1e-3)
    assert AP_QUAD.izz_kg_m2 == pytest.approx(MASS * 0.5 * (DIAG / 2) ** 2, rel=1e-3)
    # "+" mixer: roll_factor +-0.5 on the two side motors (normalise_rpy_factors), each at SIM_Motor's lever
    # diagonal_size; thrust linear in ArduCopter's throttle, T_max = m g / hover throttle per 4 motors.
    t_max_motor = AP_QUAD.max_thrust_n / 4.0
    k_roll = 2 * 0.5 * t_max_motor * DIAG
    k_rp_mock, _, _ = torque_per_unit_n_m(AP_QUAD)
    assert k_rp_mock == pytest.approx(k_roll, rel=0.01)
    assert k_roll / AP_QUAD.ixx_kg_m2 == pytest.approx(305.0, rel=0.01)  # rad/s^2 per unit (the probe: 294 pitch)


def test_quad_yaw_torque_is_sim_motors_linearized_at_hover() -> None:
    # SIM_Motor: yaw torque 0.05 diagonal_size command thrust per motor; thrust = T_full g(c) with
    # g(c) = (1 - expo) c + expo c^2 and g(c_hover) = hoverThrOut. ArduCopter mixes yaw +-0.5 per motor on
    # a throttle t linear in thrust: dT/dt = m g / 4 / t_hover.
    c_h = (-(1 - EXPO) + math.sqrt((1 - EXPO) ** 2 + 4 * EXPO * HOVER_OUT)) / (2 * EXPO)
    dT_dc = T_HOVER * ((1 - EXPO) + 2 * EXPO * c_h) / HOVER_OUT
    dT_dt = T_HOVER / AP_QUAD.hover_throttle
    dQ_dt = 0.05 * DIAG * (T_HOVER * dT_dt / dT_dc + c_h * dT_dt)
    k_yaw = 4 * 0.5 * dQ_dt
    assert torque_per_unit_n_m(AP_QUAD)[2] == pytest.approx(k_yaw, rel=0.02)
    assert k_yaw / AP_QUAD.izz_kg_m2 == pytest.approx(14.0, rel=0.02)  # the probe identified 14.1 rad/s^2


def test_quad_momentum_drag_and_its_angular_damping() -> None:
    # SIM_Motor: momentum drag mdrag_coef sqrt(rho disc_area / 4) v sqrt(T) per motor, on the air speed of
    # each motor — the body's, plus omega x r as the frame turns.
    per_motor = 0.2 * math.sqrt(RHO_CMAC * 0.385 / 4) * math.sqrt(T_HOVER)  # N/(m/s)
    af = AP_QUAD.airframe
    assert af is not None
    assert af.drag_coeff_frd_n_per_m_s == pytest.approx((4 * per_motor,) * 3, rel=0.01)
    assert af.angular_damping_n_m_per_rad_s[0] == pytest.approx(2 * per_motor * DIAG**2, rel=0.01)
    assert af.angular_damping_n_m_per_rad_s[2] == pytest.approx(4 * per_motor * DIAG**2, rel=0.01)
    # The yaw decay the probe of the real SITL showed: 1.9-2.0 1/s.
    assert af.angular_damping_n_m_per_rad_s[2] / AP_QUAD.izz_kg_m2 == pytest.approx(1.95, abs=0.05)


def test_lowpass2p_is_a_butterworth_at_its_cutoff() -> None:
    fs, fc = 1000.0, 20.0
    lpf = _LowPass2p(fs, fc)
    assert lpf.apply(3.0) == pytest.approx(3.0)  # starts at its input (ArduPilot's DC initialisation)
    lpf = _LowPass2p(fs, fc)
    out = [lpf.apply(math.sin(2 * math.pi * fc * k / fs)) for k in range(2000)]
    amp = max(abs(v) for v in out[1000:])
    assert amp == pytest.approx(math.sqrt(0.5), rel=0.02)  # -3 dB at the cutoff (bilinear: tan prewarped)


def _gains(**kw: object) -> RateControlGains:
    base: dict[str, object] = dict(p=(0.0, 0.0, 0.0), i=(0.0, 0.0, 0.0), d=(0.0, 0.0, 0.0), int_lim=(0.5,) * 3,
                                   style="ardupilot")
    base.update(kw)
    return RateControlGains(**base)  # type: ignore[arg-type]


def test_acpid_d_term_acts_on_the_filtered_error_so_a_target_step_kicks_it() -> None:
    dt = 0.001
    ap = ArduPilotRateControl(_gains(d=(0.01, 0.0, 0.0), derivative_cutoff_hz=(20.0, 0.0, 0.0)))
    ap.update(_zero3(), _zero3(), _zero3(), dt, False)
    out = ap.update(_zero3(), (0.1, 0.0, 0.0), _zero3(), dt, False)
    alpha = dt / (dt + 1 / (2 * math.pi * 20.0))
    assert out[0] == pytest.approx(0.01 * alpha * 0.1 / dt, rel=1e-9)  # d · α_D · Δe / dt
    px4 = RateControl(RateControlGains(p=(0.0,) * 3, i=(0.0,) * 3, d=(0.01, 0.0, 0.0)))
    px4.update(_zero3(), _zero3(), _zero3(), dt, False)
    assert px4.update(_zero3(), (0.1, 0.0, 0.0), _zero3(), dt, False)[0] == 0.0  # PX4: D on the measurement only


def test_acpid_target_and_error_filters_and_the_gyro_filter() -> None:
    dt = 0.001
    ap = ArduPilotRateControl(_gains(p=(1.0, 1.0, 1.0), target_cutoff_hz=(20.0, 0.0, 0.0),
                                     error_cutoff_hz=(0.0, 0.0, 2.5), gyro_cutoff_hz=20.0))
    ap.update(_zero3(), _zero3(), _zero3(), dt, False)
    out = ap.update(_zero3(), (1.0, 1.0, 1.0), _zero3(), dt, False)
    a20, a25 = dt / (dt + 1 / (2 * math.pi * 20.0)), dt / (dt + 1 / (2 * math.pi * 2.5))
    assert out == pytest.approx((a20, 1.0, a25), rel=1e-9)  # FLTT on roll, none on pitch, FLTE on yaw
    assert ap.gyro == (0.0, 0.0, 0.0)
    for _ in range(200):  # a rate step seen through INS_GYRO_FILTER: 2-pole, settles in ~30 ms
        ap.update((1.0, 0.0, 0.0), _zero3(), _zero3(), dt, False)
    assert ap.gyro is not None and ap.gyro[0] == pytest.approx(1.0, abs=1e-3)


def test_acpid_integrator_only_shrinks_on_a_saturated_axis() -> None:
    dt = 0.01
    ap = ArduPilotRateControl(_gains(i=(1.0, 1.0, 1.0)))
    for _ in range(10):
        ap.update(_zero3(), (1.0, 1.0, 1.0), _zero3(), dt, False)
    assert ap.integral == pytest.approx((0.1, 0.1, 0.1))
    ap.set_saturation((1, 0, -1))
    ap.update(_zero3(), (1.0, 1.0, 1.0), _zero3(), dt, False)
    assert ap.integral == pytest.approx((0.1, 0.11, 0.1))  # limited axes hold (either sign of saturation)
    ap.update(_zero3(), (-1.0, -1.0, -1.0), _zero3(), dt, False)
    assert ap.integral == pytest.approx((0.09, 0.10, 0.09))  # ... but may shrink
    ap.set_saturation((0, 0, 0))
    ap.update(_zero3(), _zero3(), _zero3(), dt, True)
    assert ap.integral == pytest.approx((0.09, 0.10, 0.09))  # frozen on the ground


def test_sqrt_controller_is_p_near_zero_and_a_square_root_beyond() -> None:
    p, lim = 4.5, 2.0
    linear = lim / p**2
    assert sqrt_controller(0.5 * linear, p, lim, 0.0) == pytest.approx(0.5 * linear * p)
    far = 4.0 * linear
    assert sqrt_controller(far, p, lim, 0.0) == pytest.approx(math.sqrt(2 * lim * (far - linear / 2)))
    assert sqrt_controller(-far, p, lim, 0.0) == pytest.approx(-math.sqrt(2 * lim * (far - linear / 2)))
    assert sqrt_controller(linear, p, lim, 0.0) == pytest.approx(math.sqrt(2 * lim * (linear / 2)))  # continuous
    assert sqrt_controller(1.0, p, 0.0, 0.01) == pytest.approx(4.5)  # no limit: pure P, within error / dt
    assert sqrt_controller(1.0, p, 0.0, 0.5) == pytest.approx(2.0)  # never past the error in one step
    for out in (0.1, 1.0, 5.0):
        assert sqrt_controller(inv_sqrt_controller(out, p, lim), p, lim, 0.0) == pytest.approx(out)


def test_body_rate_input_feeds_the_shaped_rate_forward_and_integrates_the_target() -> None:
    accel = (math.radians(1100.0), math.radians(1100.0), math.radians(270.0))  # ATC_ACCEL_*_MAX, as logged
    bri = BodyRateInput((4.5, 4.5, 4.5), accel, 0.3)
    q = (1.0, 0.0, 0.0, 0.0)
    bri.reset(q, (0.0, 0.0, 0.0))
    dt = 0.001
    outs = [bri.update((0.0, 0.0, 1.0), q, (0.0, 0.0, 0.0), dt) for _ in range(100)]
    # The yaw rate target rises at ATC_ACCEL_Y_MAX (4.71 rad/s^2): 0.471 rad/s after 0.1 s ...
    assert bri.ang_vel_target[2] == pytest.approx(0.1 * accel[2], rel=1e-6)
    # ... and the vehicle held still falls behind the integrated target by its integral, 0.5 a t^2 less a step:
    lag = 0.5 * accel[2] * (0.1 - dt) ** 2
    expected = 4.5 * lag + bri.ang_vel_target[2]  # P on the heading error (linear region) + feed-forward
    assert outs[-1][2] == pytest.approx(expected, rel=0.02)
    assert outs[-1][0] == pytest.approx(0.0, abs=1e-9) and outs[-1][1] == pytest.approx(0.0, abs=1e-9)


def test_body_rate_input_limits_the_heading_error() -> None:
    bri = BodyRateInput((4.5, 4.5, 4.5), (19.2, 19.2, 4.71), 0.3)
    q = (1.0, 0.0, 0.0, 0.0)
    bri.reset(q, (0.0, 0.0, 0.0))
    for _ in range(3000):  # 3 s of 1 rad/s commanded, the vehicle not turning at all
        bri.update((0.0, 0.0, 1.0), q, (0.0, 0.0, 0.0), 0.001)
    w, _, _, z = bri.att_target
    assert 2.0 * math.atan2(z, w) == pytest.approx(math.radians(45.0), abs=0.01)  # AC_ATTITUDE_YAW_MAX_ERROR


async def test_guided_take_off_waits_the_arming_delay_and_the_spool_up() -> None:
    cfg, port, _ = mock_config("ardupilot", ["ardupilot.params.GUID_OPTIONS=8"], udp=False, tcp=True,
                               vehicle="ardupilot-sitl-quad")
    veh, gcs = MockVehicle(cfg), Gcs(f"tcp:127.0.0.1:{port}")
    await veh.start()
    await gcs.__aenter__()
    try:
        await veh.clock.sleep_until(5.1)
        assert await gcs.set_mode(4) == 0 and await gcs.arm() == 0
        t_arm = veh.personality._arm_us * 1e-6
        await gcs.start_stream(veh.clock, 0.01, (0.0, 0.0, 0.0), 0.6)
        await veh.clock.sleep_until(t_arm + 2.45)  # ARMING_DELAY_SEC 2 s + MOT_SPOOL_TIME 0.5 s, less a margin
        assert veh.truth.on_ground
        await veh.clock.sleep_until(t_arm + 2.7)
        assert not veh.truth.on_ground and veh.truth.vel_ned_m_s[2] < -0.3
    finally:
        await gcs.__aexit__()
        await veh.stop()


def test_guided_thrust_is_angle_boosted() -> None:
    cfg, _, _ = mock_config("ardupilot", ["ardupilot.params.GUID_OPTIONS=8"], vehicle="ardupilot-sitl-quad")
    veh = MockVehicle(cfg)  # not started: the personality is driven directly
    pers = veh.personality
    tilt = math.radians(20.0)
    veh.physics.reset(MultirotorState(pos_ned_m=(0.0, 0.0, -10.0), q_ned_frd=(math.cos(tilt / 2), math.sin(tilt / 2),
                                                                              0.0, 0.0)))
    pers.ekf_ready, pers.mode = True, "GUIDED"
    pers.set_armed(True, "test")
    pers.guided_sub, pers._angle_q, pers._angle_rates = "angle", None, (0.0, 0.0, 0.0)
    pers._angle_value, pers._angle_use_thrust = 0.4, True
    pers._rate_input.reset(veh.physics.q_ned_frd, (0.0, 0.0, 0.0))
    thrust, _ = pers._fly_angle(veh.t_us)
    assert thrust == pytest.approx(0.4 / math.cos(tilt), rel=1e-9)  # get_throttle_boosted
    pers.params["ATC_ANGLE_BOOST"].value = 0
    assert pers._fly_angle(veh.t_us)[0] == pytest.approx(0.4)


def test_physics_reports_the_filtered_gyro_for_ardupilot_and_truth_for_px4() -> None:
    phys = Multirotor(AP_QUAD)
    phys.reset(phys.hover_state((0.0, 0.0, -5.0)))
    phys.reset(MultirotorState(pos_ned_m=(0.0, 0.0, -5.0), omega_frd_rad_s=(0.0, 0.0, 0.5),
                               rotor_rad_s=phys.hover_state((0.0, 0.0, -5.0)).rotor_rad_s))
    phys.step(AP_QUAD.hover_throttle, (0.0, 0.0, 0.5))
    assert phys.gyro_frd_rad_s[2] == pytest.approx(0.5, abs=1e-3)  # the filter starts at its first input
    px4 = Multirotor(load_vehicle("px4-sih-quadx"))
    px4.step(0.5, (0.0, 0.0, 0.0))
    assert px4.gyro_frd_rad_s == px4.omega_frd_rad_s
