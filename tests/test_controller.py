"""Controller-level guarantees: bad input rejected, limits never exceeded, deterministic."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.control import make_controller
from offboard.control.thrust_vector import desired_angles
from offboard.control.types import NonFiniteInputError, Reference, VehicleState
from offboard.scenario import load_scenario

ROBUST = load_scenario().controller
PAPER = load_scenario(sets=["controller.variant=paper"]).controller
PID = load_scenario(sets=["controller.variant=pid"]).controller
REF = Reference((5.0, 5.0, 10.0), 0.1)
HOVER = VehicleState((5.0, 5.0, 10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.1), (0.0, 0.0, 0.0))

big = st.floats(-1e6, 1e6, allow_nan=False)
ang = st.floats(-1.5, 1.5)
rate = st.floats(-50, 50)
vec = st.tuples(big, big, big)
state_st = st.builds(VehicleState, vec, vec, st.tuples(ang, ang, st.floats(-math.pi, math.pi)),
                     st.tuples(rate, rate, rate))


@pytest.mark.parametrize("cfg", [ROBUST, PAPER, PID], ids=["robust", "paper", "pid"])
@pytest.mark.parametrize("field,value", [("pos_enu_m", (math.nan, 0.0, 0.0)),
                                         ("vel_enu_m_s", (0.0, math.inf, 0.0)),
                                         ("euler_rad", (0.0, 0.0, -math.inf)),
                                         ("euler_rate_rad_s", (math.nan,) * 3)])
def test_non_finite_state_is_rejected_by_name(cfg, field, value) -> None:
    ctrl = make_controller(cfg, "rates")
    ctrl.step(0.0, HOVER, REF)
    bad = VehicleState(**{**{f: getattr(HOVER, f) for f in HOVER.__slots__}, field: value})
    with pytest.raises(NonFiniteInputError, match=rf"VehicleState\.{field} is not finite"):
        ctrl.step(0.01, bad, REF)
    out = ctrl.step(0.02, HOVER, REF)  # a rejected state leaves the controller usable
    assert math.isfinite(out.thrust_norm) and all(map(math.isfinite, out.body_rates_flu_rad_s))


def test_non_finite_reference_is_rejected() -> None:
    ctrl = make_controller(ROBUST, "rates")
    with pytest.raises(NonFiniteInputError, match=r"Reference\.yaw_rad"):
        ctrl.step(0.0, HOVER, Reference((0.0, 0.0, 1.0), math.nan))


def test_time_going_backwards_is_an_error() -> None:
    ctrl = make_controller(ROBUST, "torque")
    ctrl.step(1.0, HOVER, REF)
    with pytest.raises(ValueError, match="time went backwards"):
        ctrl.step(0.5, HOVER, REF)
    ctrl.reset()
    ctrl.step(0.5, HOVER, REF)


def _check_limits(cfg, out) -> None:
    lim = cfg.limits
    t_max = lim.max_thrust_n or cfg.model.max_thrust_n
    assert lim.min_thrust_n <= out.thrust_n <= t_max
    assert 0.0 <= out.thrust_norm <= 1.0
    p, q, r = out.body_rates_flu_rad_s
    if out.u_attitude is None:
        assert abs(p) <= lim.max_roll_rate_rad_s and abs(q) <= lim.max_pitch_rate_rad_s
        assert abs(r) <= lim.max_yaw_rate_rad_s
    else:
        u2, u3, u4 = out.u_attitude
        assert max(abs(u2), abs(u3)) <= cfg.model.max_thrust_n / 4 + 1e-12
        m = cfg.model
        assert abs(u4) <= m.drag_coeff_n_m_per_rad2_s2 / m.thrust_coeff_n_per_rad2_s2 * m.max_thrust_n / 2 + 1e-12
    ux, uy = out.signals.u_xy_cmd
    roll_d, pitch_d = desired_angles(ux, uy, 0.3)
    assert math.acos(min(1.0, math.cos(roll_d) * math.cos(pitch_d))) <= lim.max_tilt_rad + 1e-9


@settings(max_examples=150, deadline=None)
@given(st.lists(state_st, min_size=1, max_size=6), st.sampled_from(["torque", "rates"]))
def test_robust_limits_hold_for_any_state_sequence(states, output) -> None:
    ctrl = make_controller(ROBUST, output)
    for k, s in enumerate(states):
        out = ctrl.step(0.004 * k, s, REF)
        _check_limits(ROBUST, out)


@settings(max_examples=150, deadline=None)
@given(st.lists(state_st, min_size=1, max_size=6), st.sampled_from(["torque", "rates"]))
def test_every_variant_gives_finite_commands_for_any_finite_state(states, output) -> None:
    for cfg in (ROBUST, PAPER, PID):
        ctrl = make_controller(cfg, output)
        for k, s in enumerate(states):
            out = ctrl.step(0.004 * k, s, REF)
            values = [out.thrust_n, out.thrust_norm, *out.body_rates_flu_rad_s, *(out.u_attitude or ())]
            assert all(math.isfinite(v) for v in values), values


def test_same_inputs_give_bit_identical_outputs_after_reset() -> None:
    ctrl = make_controller(ROBUST, "rates")
    states = [VehicleState((0.1 * k, 0.0, 0.05 * k), (0.1, 0.0, 0.2), (0.01 * k, -0.02, 0.1), (0.0, 0.1, 0.0))
              for k in range(50)]
    first = [ctrl.step(0.01 * k, s, REF) for k, s in enumerate(states)]
    ctrl.reset()
    second = [ctrl.step(0.01 * k, s, REF) for k, s in enumerate(states)]
    assert first == second


def test_rates_mode_sends_what_the_observer_sees() -> None:
    # In rate-output mode the thrust reported (and fed to the z observer) is the one sent.
    ctrl = make_controller(ROBUST, "rates")
    out = ctrl.step(0.0, HOVER, REF)
    assert out.u_attitude is None
    assert out.thrust_n == pytest.approx(ctrl.thrust_model.newtons(out.thrust_norm))
    # At hover with zero error, thrust ≈ m g and normalized thrust ≈ hover throttle.
    m = ROBUST.model
    assert out.thrust_n == pytest.approx(m.weight_n, rel=1e-6)
    assert out.thrust_norm == pytest.approx(m.hover_throttle, rel=1e-6)


def test_thrust_curve_map_passes_through_hover_and_inverts() -> None:
    from offboard.control.thrust_model import ThrustModel
    from offboard.vehicle import vehicle_file
    from sitl_mock.multirotor import load_vehicle

    quad = load_vehicle(str(vehicle_file("quad-x")))
    tm = ThrustModel.from_vehicle("curve", quad)
    # f = (m g / T_max − h)/(h² − h) = (1/3 − 1/2)/(1/4 − 1/2) = 2/3 for quad-x (3 m g, hover 0.5).
    assert tm.curve_factor == pytest.approx(2.0 / 3.0)
    assert tm.newtons(quad.hover_throttle) == pytest.approx(quad.weight_n)
    assert tm.normalize(quad.weight_n) == pytest.approx(quad.hover_throttle)
    for n in (0.0, 0.1, 0.37, 0.8, 1.0):
        assert tm.normalize(tm.newtons(n)) == pytest.approx(n, abs=1e-12)


def test_observer_sees_the_lagged_thrust_average() -> None:
    # A thrust step from T0 to T1 through a first-order lag τ, held for a step h, averages
    # T1 + (T0 − T1)(τ/h)(1 − e^(−h/τ)) over that step (analytic).
    cfg = load_scenario(sets=["controller.thrust_lag_s=0.03"]).controller
    ctrl = make_controller(cfg, "rates")
    tau, h = 0.03, 0.01
    ctrl._delivered_thrust(10.0, 0.0)  # type: ignore[attr-defined]
    ctrl._h = h  # type: ignore[attr-defined]
    got = ctrl._delivered_thrust(20.0, h)  # type: ignore[attr-defined]  # the lag has settled at 10 N
    expected = 20.0 + (10.0 - 20.0) * (tau / h) * (1 - math.exp(-h / tau))
    assert got == pytest.approx(expected, rel=1e-12)
