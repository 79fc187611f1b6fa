"""Rigid-body quadrotor mock (sitl_mock.multirotor): reference numbers derived in closed form.

Every expected value below comes from the equations in the docstrings (free fall, constant
acceleration, first-order motor lag, the linearized rate loop), not from a run of the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.conf import ConfigError
from offboard.frames import euler_from_quat
from sitl_mock.disturbances import Constant, DisturbanceSet, Noise
from sitl_mock.multirotor import (
    Multirotor,
    MultirotorState,
    NonFiniteCommandError,
    load_vehicle,
    thrust_curve_factor,
    torque_per_unit_n_m,
)
from sitl_mock.rate_control import RateControl, mix_quad_x

kDt = 0.001  # s, the default physics step
kAltitude = (0.0, 0.0, -10.0)  # NED m: 10 m above the ground
NO_DRAG = "airframe.drag_coeff_frd_n_per_m_s=[0, 0, 0]"
S = math.sqrt(0.5)


def quad(*sets: str, **kw) -> Multirotor:
    return Multirotor(load_vehicle("quad-x", sets), **kw)


def hovering(*sets: str, yaw_rad: float = 0.0, **kw) -> Multirotor:
    m = quad(*sets, **kw)
    m.reset(m.hover_state(kAltitude, yaw_rad))
    return m


# ---------------------------------------------------------------------------------------- config
def test_quad_x_yaml_matches_table_1_and_px4_defaults() -> None:
    p = load_vehicle("quad-x")
    assert (p.mass_kg, p.ixx_kg_m2, p.izz_kg_m2) == (2.0, 6.114e-3, 1.223e-2)
    assert (p.thrust_coeff_n_per_rad2_s2, p.drag_coeff_n_m_per_rad2_s2) == (3.16e-5, 7.32e-7)
    assert p.hover_throttle == 0.5
    assert p.airframe is not None
    assert p.airframe.rate_control.p[:2] == (0.15, 0.15) and p.airframe.rate_control.d[:2] == (0.003, 0.003)
    # max_thrust_n = 3 m g with hover at 0.5: f = (h − w)/(h − h²) = (1/2 − 1/3)/(1/4) = 2/3.
    assert thrust_curve_factor(p) == pytest.approx(2.0 / 3.0, rel=1e-12)
    # ω_max from b ω_max² = T_max/4.
    assert quad().max_rotor_rad_s == pytest.approx(math.sqrt(58.86 / 4 / 3.16e-5), rel=1e-12)


def test_torque_per_unit_is_the_hover_linearization() -> None:
    # f = 2/3, h = 1/2 → slope s = 2 f h + 1 − f = 1; roll/pitch l T_max s / 2, yaw (d/b) T_max s
    k = torque_per_unit_n_m(load_vehicle("quad-x"))
    assert k == pytest.approx((0.25 * 58.86 / 2, 0.25 * 58.86 / 2, 7.32e-7 / 3.16e-5 * 58.86), rel=1e-12)


def test_paper_quad_still_loads_without_airframe_and_is_refused_by_the_rigid_body() -> None:
    p = load_vehicle("paper-quad")
    assert p.airframe is None
    with pytest.raises(ValueError, match="airframe"):
        Multirotor(p)


def test_a_hover_throttle_no_thrust_curve_can_meet_is_a_clear_error() -> None:
    # m g / T_max = 19.62/30 = 0.654 > h = 0.5: even a linear curve cannot hover at 0.5.
    with pytest.raises(ValueError, match="thrust curve factor"):
        quad("max_thrust_n=30.0")


def test_unknown_airframe_key_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="motor_tau"):
        load_vehicle("quad-x", ["airframe.motor_tau=0.1"])


# ---------------------------------------------------------------------------------------- hover, fall
def test_hover_throttle_holds_altitude_from_hover_rotor_speed() -> None:
    # Given rotors at the hover speed √(m g / 4b), level, at rest in the air
    m = hovering()
    # When the hover throttle is held for 10 s with zero rates
    m.run(10.0, 0.5)
    # Then T = (T_max/4)·4·(f h² + (1 − f) h) = m g exactly: no drift (a few mm allowed)
    assert abs(m.pos_ned_m[2] - kAltitude[2]) < 2e-3
    assert max(abs(v) for v in m.vel_ned_m_s) < 1e-4
    assert not m.landed and not m.on_ground


def test_spin_up_from_stopped_rotors_costs_the_motor_lag_sink_rate() -> None:
    # Given stopped rotors in the air and hover throttle: ω(t) = ω_h (1 − e^(−t/τ)), T = m g (1 − e^(−t/τ))²
    m = quad(NO_DRAG)
    m.reset(MultirotorState(pos_ned_m=kAltitude))
    tau = m.params.airframe.motor_time_constant_s
    # When held for 20 τ
    m.run(20 * tau, 0.5)
    # Then the lost vertical speed is ∫ g (1 − (1 − e)²) dt = g τ (2 − 1/2) = 1.5 g τ, now constant
    assert m.vel_ned_m_s[2] == pytest.approx(1.5 * 9.81 * tau, rel=5e-3)
    assert m.rotor_rad_s[0] == pytest.approx(m.hover_rotor_rad_s, rel=1e-6)


def test_free_fall_without_drag_is_g_t2_over_2() -> None:
    m = quad(NO_DRAG)
    m.reset(MultirotorState(pos_ned_m=(0.0, 0.0, -100.0)))
    m.run(2.0, 0.0)
    # constant acceleration integrates exactly: z = z0 + g t²/2, v = g t
    assert m.pos_ned_m[2] == pytest.approx(-100.0 + 0.5 * 9.81 * 2.0**2, abs=1e-9)
    assert m.vel_ned_m_s[2] == pytest.approx(9.81 * 2.0, abs=1e-9)
    assert m.specific_force_frd_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)  # an accelerometer reads 0


def test_free_fall_with_linear_drag_matches_the_closed_form() -> None:
    m = quad()
    c = m.params.airframe.drag_coeff_frd_n_per_m_s[2]
    m.reset(MultirotorState(pos_ned_m=(0.0, 0.0, -100.0)))
    t = 3.0
    m.run(t, 0.0)
    # m v̇ = m g − c v: v = v_∞ (1 − e^(−t/T)), z − z0 = v_∞ (t − T (1 − e^(−t/T))), v_∞ = m g/c, T = m/c
    v_inf, big_t = 2.0 * 9.81 / c, 2.0 / c
    assert m.vel_ned_m_s[2] == pytest.approx(v_inf * (1 - math.exp(-t / big_t)), rel=1e-3)
    assert m.pos_ned_m[2] + 100.0 == pytest.approx(v_inf * (t - big_t * (1 - math.exp(-t / big_t))), rel=1e-3)


@pytest.mark.parametrize(("yaw_rad", "axis"), [(0.0, 1), (math.pi / 2, 0)])
def test_wind_drags_along_the_body_axis_it_meets(yaw_rad: float, axis: int) -> None:
    # Given drag (0.2, 0.4, 0.6) N/(m/s) and a 5 m/s east wind (NED y)
    m = hovering("airframe.drag_coeff_frd_n_per_m_s=[0.2, 0.4, 0.6]", yaw_rad=yaw_rad)
    m.step(0.5, (0.0, 0.0, 0.0), wind_ned_m_s=(0.0, 5.0, 0.0))
    # Then the first step's acceleration east is c·5/m: body y (c = 0.4) at yaw 0, body x (0.2) at yaw 90°
    c = (0.2, 0.4)[axis]
    assert m.accel_ned_m_s2[1] == pytest.approx(c * 5.0 / 2.0, rel=1e-9)
    assert m.accel_ned_m_s2[0] == pytest.approx(0.0, abs=1e-9)


# ---------------------------------------------------------------------------------------- disturbances
def test_enu_x_disturbance_of_1_m_s2_accelerates_east() -> None:
    dist = DisturbanceSet([Constant(kind="constant", channels=["x"], value=1.0)])
    m = quad(NO_DRAG, disturbances=dist)
    m.reset(m.hover_state(kAltitude))
    m.run(2.0, 0.5)
    # ENU x is east = NED y; y = a t²/2 = 2 m, nothing else moves
    assert m.pos_ned_m[1] == pytest.approx(2.0, abs=1e-6)
    assert m.pos_ned_m[0] == pytest.approx(0.0, abs=1e-9)
    assert m.pos_ned_m[2] == pytest.approx(kAltitude[2], abs=1e-6)


def test_enu_z_disturbance_pushes_up_and_flu_yaw_disturbance_turns_negative_frd_yaw() -> None:
    dist = DisturbanceSet([Constant(kind="constant", channels=["z"], value=2.0),
                           Constant(kind="constant", channels=["yaw"], value=3.0)])
    m = quad(NO_DRAG, disturbances=dist)
    m.reset(m.hover_state(kAltitude))
    m.step(0.5, (0.0, 0.0, 0.0))
    # ENU z up → NED z accel −2; FLU yaw 3 rad/s² → FRD r̈ = −3 (rate controller still at zero torque)
    assert m.accel_ned_m_s2[2] == pytest.approx(-2.0, abs=1e-9)
    assert m.omega_frd_rad_s[2] == pytest.approx(-3.0 * kDt, rel=1e-9)


# ---------------------------------------------------------------------------------------- rate loop
def _linear_rate_step_response(m: Multirotor, axis: int, t: np.ndarray) -> np.ndarray:
    """Step response of the rate loop linearized at hover (motor lag τ, PID gains, J, K per unit).

    (τ s + 1) J s Ω = K [(P + I/s)(R − Ω) − D s Ω]
    ⇒  Ω/R = a (P s + I) / (τ s³ + (1 + a D) s² + a P s + a I),  a = K/J.
    Step response y(t) = 1 + Σ_i Res_i e^(p_i t) over the roots p_i of the denominator.
    """
    p = m.params
    g = p.airframe.rate_control
    # K, derived here from the raw parameters (not taken from the code under test): the mixer moves
    # each command by τ/√2 (roll, pitch) or τ (yaw); thrust per command is (T_max/4)·s, s the slope
    # 2 f h + 1 − f of the thrust curve at hover; lever l/√2, yaw torque d/b per newton.
    h = p.hover_throttle
    f = (h - p.weight_n / p.max_thrust_n) / (h - h * h)
    slope = 2 * f * h + 1 - f
    k_rp = p.arm_length_m * p.max_thrust_n * slope / 2
    k = (k_rp, k_rp, p.drag_coeff_n_m_per_rad2_s2 / p.thrust_coeff_n_per_rad2_s2 * p.max_thrust_n * slope)
    a = k[axis] / (p.ixx_kg_m2, p.iyy_kg_m2, p.izz_kg_m2)[axis]
    tau = p.airframe.motor_time_constant_s
    den = np.array([tau, 1.0 + a * g.d[axis], a * g.p[axis], a * g.i[axis]])
    roots = np.roots(den)
    dden = np.polyder(den)
    y = np.ones_like(t, dtype=complex)
    for r in roots:
        res = a * (g.p[axis] * r + g.i[axis]) / (r * np.polyval(dden, r))
        y += res * np.exp(r * t)
    return y.real


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize(("dt_s", "tol"), [(0.001, 0.03), (0.0002, 0.008)])
def test_rate_step_response_matches_the_linearized_loop(axis: int, dt_s: float, tol: float) -> None:
    # Given hover and a small rate step (0.2 rad/s: normalized torque ≤ 0.03, far from saturation)
    m = hovering(NO_DRAG, dt_s=dt_s)
    step = 0.2
    sp = tuple(step if k == axis else 0.0 for k in range(3))
    n = round(0.6 / dt_s)
    t = np.arange(1, n + 1) * dt_s
    y = np.empty(n)
    for k in range(n):
        m.step(0.5, sp)
        y[k] = m.omega_frd_rad_s[axis] / step
    # Then it follows the linear model; the gap is the one-step delays of the discrete loop
    # (D on the previous step's ω̇, forces from the command of the step), ~|ẏ|max·dt ≈ 30/s · dt,
    # which shrinks with dt, as the two tolerances check.
    assert np.max(np.abs(y - _linear_rate_step_response(m, axis, t))) < tol


def test_rate_loop_is_well_damped_on_the_shipped_airframe() -> None:
    # PD part τ s² + (1 + a D) s + a P: damping (1 + a D)/(2 √(τ a P)) = 0.99 (roll, pitch), 0.86 (yaw)
    p = load_vehicle("quad-x")
    g, tau = p.airframe.rate_control, p.airframe.motor_time_constant_s
    zetas = []
    for axis, j in enumerate((p.ixx_kg_m2, p.iyy_kg_m2, p.izz_kg_m2)):
        a = torque_per_unit_n_m(p)[axis] / j
        zetas.append((1 + a * g.d[axis]) / (2 * math.sqrt(tau * a * g.p[axis])))
    assert zetas == pytest.approx([0.99, 0.99, 0.86], abs=0.01)
    # and the full PID loop (with the integrator) at 1 kHz overshoots a rate step by only ~3-5 %
    for axis in range(3):
        m = hovering(NO_DRAG)
        m.run(0.5, 0.5, tuple(0.2 if k == axis else 0.0 for k in range(3)))
        peak = m.omega_frd_rad_s[axis] / 0.2
        assert 1.0 < peak < 1.06


def test_yaw_rate_command_turns_at_that_rate() -> None:
    m = hovering()
    rate = 0.5  # rad/s, nose right (FRD +z)
    m.run(1.0, 0.5, (0.0, 0.0, rate))  # let the loop settle
    yaw0 = euler_from_quat(m.q_ned_frd)[2]
    duration = 2.0
    m.run(duration, 0.5, (0.0, 0.0, rate))
    turned = (euler_from_quat(m.q_ned_frd)[2] - yaw0) % (2 * math.pi)
    # Heading change = rate × time, up to the PI loop's slow mode (pole −I/P = −0.5/s, amplitude
    # ≈ (I/P)/(a P) = 4.5 %), which still adds ≈ 0.045·2·(e^(−0.5) − e^(−1.5)) = 1.7 % here ...
    assert turned == pytest.approx(rate * duration, rel=0.025)
    # ... and exactly what the linearized loop predicts: rate·∫ y(t) dt over [1 s, 3 s]
    t = np.linspace(1.0, 1.0 + duration, 20001)
    y = _linear_rate_step_response(m, 2, t)
    predicted = rate * float(np.sum((y[1:] + y[:-1]) * 0.5 * np.diff(t)))
    assert turned == pytest.approx(predicted, rel=2e-3)
    roll, pitch, _ = euler_from_quat(m.q_ned_frd)
    assert abs(roll) < 1e-6 and abs(pitch) < 1e-6


def test_positive_roll_rate_banks_right_and_drifts_east() -> None:
    m = hovering(NO_DRAG)
    m.run(0.2, 0.5, (0.5, 0.0, 0.0))
    m.run(0.5, 0.5, (0.0, 0.0, 0.0))
    roll, pitch, _ = euler_from_quat(m.q_ned_frd)
    assert roll > 0.05 and abs(pitch) < 1e-6
    assert m.vel_ned_m_s[1] > 0.0  # thrust tilted toward +y (east)


def test_quaternion_stays_unit_norm_through_aggressive_manoeuvres() -> None:
    m = hovering()
    for k in range(5000):
        t = k * kDt
        m.step(0.55, (2.0 * math.sin(3 * t), 1.5 * math.cos(2 * t), 1.0))
        q = m.q_ned_frd
        assert abs(math.fsum(c * c for c in q) - 1.0) < 1e-12


# ---------------------------------------------------------------------------------------- ground
def test_zero_thrust_on_the_ground_stays_put_and_is_landed() -> None:
    dist = DisturbanceSet([Constant(kind="constant", channels=["x", "y"], value=1.0)])  # friction holds it
    m = quad(disturbances=dist)
    assert m.on_ground and m.landed
    m.run(2.0, 0.0, (0.3, 0.0, 0.5))
    assert m.state.pos_ned_m == (0.0, 0.0, 0.0)
    assert m.state.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert m.state.omega_frd_rad_s == (0.0, 0.0, 0.0)
    assert m.state.q_ned_frd == (1.0, 0.0, 0.0, 0.0)
    assert m.landed
    assert m.rate_integral == (0.0, 0.0, 0.0)  # frozen while landed, as PX4


def test_full_thrust_lifts_off_and_clears_landed() -> None:
    m = quad(NO_DRAG)
    m.run(0.5, 1.0)
    assert m.pos_ned_m[2] < -0.1 and m.vel_ned_m_s[2] < 0.0
    assert not m.on_ground and not m.landed


def test_thrust_below_weight_does_not_lift() -> None:
    m = quad()
    m.run(1.0, 0.45)  # T = T_max (f u² + (1 − f) u) = 58.86·(0.135 + 0.15) = 16.8 N < m g = 19.6 N
    assert m.on_ground and m.pos_ned_m[2] == 0.0


def test_touchdown_stops_without_bounce_and_land_detector_triggers_after_its_time() -> None:
    m = quad(NO_DRAG)
    m.reset(MultirotorState(pos_ned_m=(0.0, 0.0, -1.0)))
    lowest = -1.0
    fall_s = math.sqrt(2 * 1.0 / 9.81)  # 0.4515 s
    for _ in range(round((fall_s + 0.5) / kDt)):
        m.step(0.0, (0.0, 0.0, 0.0))
        lowest = max(lowest, m.pos_ned_m[2])
    assert lowest == 0.0  # never below the ground
    assert m.on_ground and m.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert m.touchdown_speed_m_s == pytest.approx(9.81 * fall_s, rel=5e-3)  # v = √(2 g h)
    assert not m.landed  # 0.5 s on the ground < LNDMC_TRIG_TIME
    m.run(0.6, 0.0)
    assert m.landed


# ---------------------------------------------------------------------------------------- inputs
@pytest.mark.parametrize(("thrust", "rates", "wind"), [
    (math.nan, (0.0, 0.0, 0.0), None),
    (0.5, (0.0, math.inf, 0.0), None),
    (0.5, (0.0, 0.0, -math.inf), None),
    (0.5, (0.0, 0.0, 0.0), (math.nan, 0.0, 0.0)),
])
def test_non_finite_inputs_raise_and_leave_the_state_untouched(thrust, rates, wind) -> None:
    m = hovering()
    m.run(0.1, 0.5, (0.1, 0.0, 0.0))
    before, t_before, integ = m.state, m.t_s, m.rate_integral
    with pytest.raises(NonFiniteCommandError):
        m.step(thrust, rates, wind)
    assert isinstance(NonFiniteCommandError("x"), ValueError)
    assert m.state == before and m.t_s == t_before and m.rate_integral == integ


def test_thrust_outside_0_1_is_clipped() -> None:
    a, b = hovering(), hovering()
    a.run(0.2, 1.7)
    b.run(0.2, 1.0)
    assert a.state == b.state


# ---------------------------------------------------------------------------------------- mixer, PID
def test_mixer_is_linear_when_nothing_saturates() -> None:
    u, sat = mix_quad_x(0.1, -0.2, 0.05, 0.5)
    r, q = 0.1 * S, -0.2 * S
    expected = (0.5 - r + q + 0.05, 0.5 + r - q + 0.05, 0.5 + r + q - 0.05, 0.5 - r - q - 0.05)
    assert u == pytest.approx(expected)
    assert sat == (0, 0, 0)


def test_mixer_never_raises_thrust_to_make_room_airmode_off() -> None:
    # At zero thrust no torque can be made without raising thrust: all motors stay at 0.
    u, sat = mix_quad_x(0.5, 0.3, 0.2, 0.0)
    assert u == (0.0, 0.0, 0.0, 0.0)
    assert sat == (1, 1, 1)


def test_mixer_lowers_thrust_at_the_top_to_keep_roll() -> None:
    # thrust 1 + roll 0.2: motors 2, 3 would need 1 + 0.2/√2; thrust drops by 0.2/√2 instead.
    u, sat = mix_quad_x(0.2, 0.0, 0.0, 1.0)
    assert u == pytest.approx((1 - 0.4 * S, 1.0, 1.0, 1 - 0.4 * S))
    assert sat == (0, 0, 0)


def test_mixer_gives_up_yaw_before_roll() -> None:
    # Roll alone fits at thrust 0.5 (0.5 ± 0.4/√2); adding yaw 0.5 cannot fit: yaw is cut, roll kept.
    u, sat = mix_quad_x(0.4 / S, 0.0, 0.5, 0.5)
    roll_got = S * (-u[0] + u[1] + u[2] - u[3]) / 2
    yaw_got = (u[0] + u[1] - u[2] - u[3]) / 4
    assert roll_got == pytest.approx(0.4 / S)
    assert 0.0 < yaw_got < 0.5
    assert sat == (0, 0, 1)
    assert all(0.0 <= c <= 1.0 for c in u)


def test_rate_integrator_limits_antiwindup_and_landed_freeze() -> None:
    gains = load_vehicle("quad-x").airframe.rate_control
    rc = RateControl(gains)
    zero = (0.0, 0.0, 0.0)
    # landed: the integrator does not move
    rc.update(zero, (1.0, 1.0, 1.0), zero, 0.01, landed=True)
    assert rc.integral == zero
    # in flight: ∫ += I e dt·(1 − (e/400°/s)²)
    rc.update(zero, (1.0, 0.0, 0.0), zero, 0.01, landed=False)
    fade = 1 - (1.0 / math.radians(400)) ** 2
    assert rc.integral[0] == pytest.approx(gains.i[0] * 1.0 * 0.01 * fade)
    # a positive saturation stops further positive winding, not unwinding
    rc.set_saturation((1, 0, 0))
    before = rc.integral[0]
    rc.update(zero, (1.0, 0.0, 0.0), zero, 0.01, landed=False)
    assert rc.integral[0] == before
    rc.update(zero, (-1.0, 0.0, 0.0), zero, 0.01, landed=False)
    assert rc.integral[0] < before
    # clamp at int_lim
    rc.set_saturation((0, 0, 0))
    for _ in range(10_000):
        rc.update(zero, (1.0, 0.0, 0.0), zero, 0.01, landed=False)
    assert rc.integral[0] == pytest.approx(gains.int_lim[0])
    # output is clipped to [−1, 1]
    assert rc.update(zero, (100.0, -100.0, 0.0), zero, 0.01, landed=True)[:2] == (1.0, -1.0)


def test_reset_makes_a_run_exactly_repeatable() -> None:
    dist = DisturbanceSet([Noise(kind="noise", channels=["all"], sigma=0.5, seed=3)])
    m = hovering(disturbances=dist)
    start = m.state
    m.run(0.3, 0.6, (0.3, -0.2, 0.1))
    first = m.state
    m.reset(start)
    m.run(0.3, 0.6, (0.3, -0.2, 0.1))
    assert m.state == first


def _px4_mix_airmode_disabled(roll: float, pitch: float, yaw: float, thrust: float) -> np.ndarray:
    """Straight transcription of PX4 ControlAllocationSequentialDesaturation::mixAirmodeDisabled."""
    mix = np.array([[-S, S, 1.0, -1.0], [S, -S, 1.0, -1.0], [S, S, -1.0, -1.0], [-S, -S, -1.0, -1.0]])
    lo, hi = np.zeros(4), np.ones(4)

    def gain(vec, u, hi):
        k_min = k_max = 0.0
        for i in range(4):
            if abs(vec[i]) < 0.2:
                continue
            for bound, bad in ((lo[i], u[i] < lo[i]), (hi[i], u[i] > hi[i])):
                if bad:
                    k = (bound - u[i]) / vec[i]
                    k_min, k_max = min(k_min, k), max(k_max, k)
        return k_min + k_max

    def desaturate(u, vec, increase_only=False, hi=hi):
        g = gain(vec, u, hi)
        if increase_only and g < 0:
            return u
        u = u + g * vec
        return u + 0.5 * gain(vec, u, hi) * vec

    u = mix[:, 0] * roll + mix[:, 1] * pitch + mix[:, 3] * -thrust
    u = desaturate(u, mix[:, 3], True)
    u = desaturate(u, mix[:, 0])
    u = desaturate(u, mix[:, 1])
    u = u + mix[:, 2] * yaw
    u = desaturate(u, mix[:, 2], hi=hi + 0.15)
    u = desaturate(u, mix[:, 3], True)
    return np.clip(u, 0.0, 1.0)


def test_mixer_matches_a_plain_transcription_of_px4() -> None:
    rng = np.random.default_rng(7)
    for _ in range(3000):
        roll, pitch, yaw = rng.uniform(-1.0, 1.0, 3)
        thrust = rng.choice([0.0, 1.0, rng.uniform(0.0, 1.0)])
        u, _ = mix_quad_x(roll, pitch, yaw, thrust)
        assert np.allclose(u, _px4_mix_airmode_disabled(roll, pitch, yaw, thrust), atol=1e-12)
