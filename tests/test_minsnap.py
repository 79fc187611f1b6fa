"""Minimum-snap waypoints (offboard/trajectory/minsnap.py) and their time allocation within the limits.

Reference values: the closed-form rest-to-rest polynomial of one segment, q0 + Δq (35s⁴ − 84s⁵ + 70s⁶ −
20s⁷); the Euler–Lagrange conditions of the optimum (p⁽⁴⁾, p⁽⁵⁾, p⁽⁶⁾ continuous at interior knots); the
snap cost integrated independently (Gauss–Legendre, exact for these degree-6 integrands)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as P

from offboard.control.types import Reference
from offboard.trajectory import Trajectory, TrajectoryError
from offboard.trajectory.minsnap import free_indices, hermite7, min_snap, min_snap_knots, snap_hessian
from offboard.trajectory.poly import PiecewisePolynomial
from tests.trajectory_cases import LIMITS

POINTS = np.array([[0.0, 0.0, 3.0], [3.0, 1.0, 3.0], [5.0, 4.0, 4.0], [2.0, 6.0, 3.5], [-1.0, 3.0, 3.0],
                   [0.0, 0.0, 3.0]])
TIMES = np.array([2.0, 1.5, 2.5, 1.8, 2.2])


def _derivative(pp: PiecewisePolynomial, piece: int, axis: int, order: int, u: float) -> float:
    """The *order*-th derivative of one piece at local time *u*, from its coefficients (numpy, independent)."""
    return float(P.polyval(u, P.polyder(pp.coeffs[piece, axis], order)))


def snap_cost(pp: PiecewisePolynomial) -> float:
    """Σ ∫ ‖p⁽⁴⁾‖² dt by 8-point Gauss–Legendre quadrature per piece (exact for degree ≤ 15)."""
    x, w = np.polynomial.legendre.leggauss(8)
    total = 0.0
    for i, t in enumerate(np.diff(pp.breaks_s)):
        u = 0.5 * t * (x + 1.0)
        for axis in range(3):
            snap = P.polyval(u, P.polyder(pp.coeffs[i, axis], 4))
            total += 0.5 * t * float(np.sum(w * snap * snap))
    return total


@settings(max_examples=40, deadline=None)
@given(q0=st.tuples(*[st.floats(-20, 20)] * 3), q1=st.tuples(*[st.floats(-20, 20)] * 3),
       t=st.floats(0.2, 30.0), s=st.floats(0.0, 1.0))
def test_one_segment_is_the_closed_form_rest_to_rest_polynomial(q0: tuple, q1: tuple, t: float, s: float) -> None:
    pp = min_snap(np.array([q0, q1]), np.array([t]))
    p = pp.at(s * t)[0]
    expected = np.array(q0) + (np.array(q1) - q0) * (35 * s ** 4 - 84 * s ** 5 + 70 * s ** 6 - 20 * s ** 7)
    assert np.allclose(p, expected, atol=1e-9 * (1 + np.max(np.abs(q1)) + np.max(np.abs(q0))))


def test_passes_every_waypoint_rest_to_rest_and_is_c6_at_interior_knots() -> None:
    pp = min_snap(POINTS, TIMES)
    knots = np.concatenate([[0.0], np.cumsum(TIMES)])
    for k, t in enumerate(knots):
        assert np.allclose(pp.at(float(t))[0], POINTS[k], atol=1e-9)
    for t in (0.0, knots[-1]):
        _, v, a, j = pp.at(float(t))
        assert np.allclose([v, a, j], 0.0, atol=1e-9)
    # At every interior knot: derivatives 0..3 are shared by construction, 4..6 by optimality (the
    # stationarity in the free ṗ, p̈, p⃛ zeroes the jumps of p⁽⁶⁾, p⁽⁵⁾, p⁽⁴⁾); p⁽⁷⁾ is free to jump.
    for i in range(len(TIMES) - 1):
        for axis in range(3):
            jumps = []
            for order in range(8):
                left = _derivative(pp, i, axis, order, TIMES[i])
                right = _derivative(pp, i + 1, axis, order, 0.0)
                scale = max(abs(left), abs(right), 1.0)
                jumps.append(abs(left - right) / scale)
            assert max(jumps[:4]) < 1e-9, (i, axis, jumps)
            assert max(jumps[4:7]) < 1e-7, (i, axis, jumps)
    assert max(abs(_derivative(pp, i, 0, 7, TIMES[i]) - _derivative(pp, i + 1, 0, 7, 0.0))
               for i in range(len(TIMES) - 1)) > 1e-3  # (so the check above could fail)


def test_the_optimum_has_the_least_snap() -> None:
    knots = min_snap_knots(POINTS, TIMES)
    best = snap_cost(hermite7(TIMES, knots))
    # The quadratic form of the closed form agrees with the independent integral.
    x = knots.reshape(-1, 3)
    assert float(np.einsum("ia,ij,ja->", x, snap_hessian(TIMES), x)) == pytest.approx(best, rel=1e-9)
    free = free_indices(len(TIMES))
    rng = np.random.default_rng(7)
    for scale in (1e-3, 1e-1, 1.0):
        for _ in range(20):
            other = x.copy()
            other[free] += scale * rng.standard_normal((len(free), 3))
            assert snap_cost(hermite7(TIMES, other.reshape(knots.shape))) > best
    # …and moving a fixed quantity (a waypoint) is not a free choice: the check above only moves free ones.
    assert all(i % 4 != 0 for i in free)


def test_uniform_time_scaling_gives_the_time_scaled_path() -> None:
    """Why the allocation may scale all times by k: the optimum for k T is p(τ / k)."""
    a, b = min_snap(POINTS, TIMES), min_snap(POINTS, 1.7 * TIMES)
    for tau in np.linspace(0.0, TIMES.sum(), 41):
        pa, va, aa, _ = a.at(float(tau))
        pb, vb, ab, _ = b.at(1.7 * float(tau))
        assert np.allclose(pb, pa, atol=1e-9) and np.allclose(vb, np.array(va) / 1.7, atol=1e-9)
        assert np.allclose(ab, np.array(aa) / 1.7 ** 2, atol=1e-9)


def test_waypoints_reach_their_limits_and_exceed_none() -> None:
    start = Reference(pos_enu_m=tuple(POINTS[0]), yaw_rad=0.0)  # type: ignore[arg-type]
    traj = Trajectory.waypoints(start, points_enu_m=[tuple(p) for p in POINTS[1:]], speed_m_s=2.5, acc_m_s2=2.0,
                                limits=LIMITS)
    s = traj.samples(traj.check_times())
    for k, q in enumerate(POINTS):  # through every point, in order
        d = np.linalg.norm(s.pos_enu_m.T - q, axis=1)
        assert np.min(d) < 0.02, k  # (sampled every 10 ms at ≤ 2.5 m/s)
    p = traj.peaks
    assert p.speed_xy_m_s <= 2.5 * (1 + 1e-6) and p.acc_xy_m_s2 <= 2.0 * (1 + 1e-6)
    assert p.speed_down_m_s <= 1.5 and p.tilt_ratio <= 1.0
    # Allocated from the limits: the path is as fast as one of them lets it be (not merely safe).
    assert max(p.speed_xy_m_s / 2.5, math.sqrt(p.acc_xy_m_s2 / 2.0)) > 0.99
    assert traj.end.pos_enu_m == pytest.approx(tuple(POINTS[-1]), abs=1e-9)


def test_waypoint_errors_name_the_point() -> None:
    start = Reference(pos_enu_m=(0.0, 0.0, 3.0), yaw_rad=0.0)
    with pytest.raises(TrajectoryError, match=r"points\[1\]"):
        Trajectory.waypoints(start, points_enu_m=[(1.0, 0.0, 3.0), (1.0, 0.0, 3.0)], speed_m_s=2.0, limits=LIMITS)
    with pytest.raises(TrajectoryError, match=r"points\[0\] is where the start is"):
        Trajectory.waypoints(start, points_enu_m=[(0.0, 0.0, 3.0)], speed_m_s=2.0, limits=LIMITS)
    with pytest.raises(TrajectoryError, match=r"points\[1\].*geofence"):
        Trajectory.waypoints(start, points_ned_m=[(1.0, 0.0, -3.0), (99.0, 0.0, -3.0)], speed_m_s=2.0, limits=LIMITS)
    with pytest.raises(TrajectoryError, match="no points"):
        Trajectory.waypoints(start, points_enu_m=[], speed_m_s=2.0, limits=LIMITS)
