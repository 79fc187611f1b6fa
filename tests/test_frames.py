"""Frame conversions against known poses (NED/FRD on the wire, ENU/FLU in the law)."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from offboard import frames as F

angle = st.floats(-math.pi, math.pi)
tilt = st.floats(-1.5, 1.5)


def close(a, b, tol=1e-12):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def test_position_ned_to_enu_known_point() -> None:
    # 1 m north, 2 m east, 3 m up (z_ned = −3) is x_east = 2, y_north = 1, z_up = 3.
    assert F.ned_to_enu((1.0, 2.0, -3.0)) == (2.0, 1.0, 3.0)
    assert F.enu_to_ned((2.0, 1.0, 3.0)) == (1.0, 2.0, -3.0)


def test_headings() -> None:
    # Facing north (NED yaw 0) is ENU yaw +90°; facing east (NED yaw 90°) is ENU yaw 0.
    assert close(F.euler_ned_frd_to_enu_flu(0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2))
    assert close(F.euler_ned_frd_to_enu_flu(0.0, 0.0, math.pi / 2), (0.0, 0.0, 0.0))
    # Facing west (NED yaw −90°) is ENU yaw 180°, wrapped into (−π, π].
    assert close(F.euler_ned_frd_to_enu_flu(0.0, 0.0, -math.pi / 2), (0.0, 0.0, math.pi))


def test_nose_up_and_right_roll_in_both_frames() -> None:
    # NED pitch +10° is nose up: the body x axis points up, i.e. z_ned < 0 and z_enu > 0.
    q_ned = F.quat_from_euler(0.0, math.radians(10), 0.0)
    nose_ned = F.rotate(q_ned, (1.0, 0.0, 0.0))
    assert nose_ned[2] < 0
    r, p, y = F.euler_ned_frd_to_enu_flu(0.0, math.radians(10), 0.0)
    nose_enu = F.rotate(F.quat_from_euler(r, p, y), (1.0, 0.0, 0.0))
    assert close(nose_enu, F.ned_to_enu(nose_ned))
    assert p < 0  # FLU pitch is positive nose-down
    # Right wing down (NED roll +) lowers the right wing: body +y_frd gets z_ned > 0.
    q = F.quat_from_euler(math.radians(20), 0.0, 0.0)
    assert F.rotate(q, (0.0, 1.0, 0.0))[2] > 0


def test_body_rates() -> None:
    assert F.frd_to_flu((0.1, 0.2, 0.3)) == (0.1, -0.2, -0.3)
    assert F.flu_to_frd(F.frd_to_flu((0.1, 0.2, 0.3))) == (0.1, 0.2, 0.3)


@given(tilt, tilt, angle)
def test_euler_conversion_matches_rotation_matrices(roll: float, pitch: float, yaw: float) -> None:
    q_ned = F.quat_from_euler(roll, pitch, yaw)
    q_enu = F.quat_from_euler(*F.euler_ned_frd_to_enu_flu(roll, pitch, yaw))
    # Every FRD body vector, converted to FLU and rotated in ENU, equals the NED result converted.
    for v in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
        lhs = F.rotate(q_enu, F.frd_to_flu(v))
        rhs = F.ned_to_enu(F.rotate(q_ned, v))
        assert close(lhs, rhs, 1e-9)
    # The quaternion route agrees with the Euler route.
    q_conv = F.quat_ned_frd_to_enu_flu(q_ned)
    assert min(sum(abs(a - b) for a, b in zip(q_conv, q_enu)), sum(abs(a + b) for a, b in zip(q_conv, q_enu))) < 1e-9
    back = F.euler_enu_flu_to_ned_frd(*F.euler_ned_frd_to_enu_flu(roll, pitch, yaw))
    assert close(back, (roll, pitch, math.remainder(yaw, math.tau)), 1e-9) or abs(abs(yaw) - math.pi) < 1e-9


@given(tilt, tilt, angle)
def test_quaternion_euler_round_trip(roll: float, pitch: float, yaw: float) -> None:
    q = F.quat_from_euler(roll, pitch, yaw)
    assert abs(sum(c * c for c in q) - 1.0) < 1e-12
    assert close(F.euler_from_quat(q), (roll, pitch, yaw), 1e-9) or abs(abs(yaw) - math.pi) < 1e-9
    q2 = F.quat_enu_flu_to_ned_frd(F.quat_ned_frd_to_enu_flu(q))
    assert close(q2, q, 1e-12) or close(q2, tuple(-c for c in q), 1e-12)


def test_logged_units_to_si() -> None:
    assert F.unit_scale("deg", "rad") == math.pi / 180 and F.unit_scale("degheading", "rad") == math.pi / 180
    assert F.unit_scale("deg/s", "rad/s") == math.pi / 180 and F.unit_scale("rad/s", "rad/s") == 1.0
    assert F.unit_scale("m/s", "m/s") == 1.0  # a whole name first: metres per second, not milli-(s)
    assert F.unit_scale("cm/s", "m/s") == 0.01 and F.unit_scale("mm", "m") == 0.001
    assert F.unit_scale("cm/s/s", "m/s/s") == 0.01 and abs(F.unit_scale("cdeg", "rad") - math.pi / 18000) < 1e-18
    assert F.unit_scale("us", "s") == 1e-6 and F.unit_scale("µs", "s") == 1e-6
    for unit, si in (("deg", "m"), ("m", "m/s"), ("furlong", "m"), ("", "m"), ("xm", "m")):
        try:
            F.unit_scale(unit, si)
        except ValueError as exc:
            assert repr(unit) in str(exc)
        else:
            raise AssertionError(f"{unit!r} accepted as {si}")


def test_geodetic_offsets_known_points() -> None:
    # ArduPilot's scaling: 1e-7 deg of latitude is 0.011131884502145034 m (LOCATION_SCALING_FACTOR).
    n, e, d = F.geodetic_to_ned(-35.363251, 149.1652299, 584.09, -35.363261, 149.1652299, 584.09)
    assert abs(n - 100 * 0.011131884502145034) < 1e-9 and e == 0.0 and d == 0.0
    # Longitude shrinks with cos(latitude): at 60° one degree east is half a degree of latitude.
    _, e, _ = F.geodetic_to_ned(60.0, 10.00001, 0.0, 60.0, 10.0, 0.0)
    assert abs(e - 0.5 * 100 * 0.011131884502145034) < 1e-6
    # 2 m higher is 2 m less down; across the antimeridian the short way round.
    assert F.geodetic_to_ned(0.0, 0.0, 2.0, 0.0, 0.0, 0.0)[2] == -2.0
    _, e, _ = F.geodetic_to_ned(0.0, -179.99999, 0.0, 0.0, 179.99999, 0.0)
    assert abs(e - 2 * 100 * 0.011131884502145034) < 1e-6
