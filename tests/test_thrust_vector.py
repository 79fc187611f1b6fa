"""Paper eq. 2 and the tilt limit."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from offboard.control.thrust_vector import desired_angles, limit_tilt, virtual_inputs
from offboard.frames import body_rates_to_euler_rates, euler_rates_to_body_rates

tilt_angle = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)
yaw = st.floats(-math.pi, math.pi)
anything = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12)


@given(tilt_angle, tilt_angle, yaw)
def test_eq2_inverts_the_virtual_input_map(roll: float, pitch: float, psi: float) -> None:
    ux, uy = virtual_inputs(roll, pitch, psi)
    r, p = desired_angles(ux, uy, psi)
    assert abs(r - roll) < 1e-6 and abs(p - pitch) < 1e-6


@given(anything, anything, yaw)
def test_desired_angles_are_finite_for_any_finite_input(ux: float, uy: float, psi: float) -> None:
    r, p = desired_angles(ux, uy, psi)
    assert math.isfinite(r) and math.isfinite(p)
    assert abs(r) <= math.pi / 2 and abs(p) <= math.pi / 2


@given(anything, anything, yaw, st.floats(0.05, 1.5))
def test_tilt_limit_bounds_the_resulting_tilt(ux: float, uy: float, psi: float, max_tilt: float) -> None:
    lx, ly, limited = limit_tilt(ux, uy, max_tilt)
    r, p = desired_angles(lx, ly, psi)
    tilt = math.acos(max(-1.0, min(1.0, math.cos(r) * math.cos(p))))
    assert tilt <= max_tilt + 1e-9
    assert limited == (math.hypot(ux, uy) > math.sin(max_tilt))


@given(tilt_angle, tilt_angle, st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_euler_and_body_rates_round_trip(roll: float, pitch: float, a: float, b: float, c: float) -> None:
    if abs(math.cos(pitch)) < 1e-2:
        return
    p, q, r = euler_rates_to_body_rates(roll, pitch, a, b, c)
    back = body_rates_to_euler_rates(roll, pitch, p, q, r)
    assert all(abs(x - y) < 1e-6 * (1 + abs(y)) for x, y in zip(back, (a, b, c)))


def test_pure_yaw_rate_when_level() -> None:
    assert euler_rates_to_body_rates(0.0, 0.0, 0.0, 0.0, 0.4) == (0.0, 0.0, 0.4)
