"""Trajectories (offboard/trajectory): goto S-curves, circles, yaw profiles, the limits, TrajectorySource.

Reference values are closed forms: the smootherstep ramp (peak acceleration 1.875 V / T_a, ramp distance
V T_a / 2), the circle's v²/r, atan2 of the velocity; derivatives are checked against central differences of
the trajectory's own position (an independent computation)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.control.types import Reference, VehicleState
from offboard.trajectory import Limits, ReferenceSource, Trajectory, TrajectoryError, TrajectorySource
from offboard.trajectory.poly import PiecewisePolynomial
from offboard.trajectory.profile import s_curve
from offboard.trajectory.yaw import VelocityYaw
from tests.trajectory_cases import LIMITS, START


def _speed_xy(r: Reference) -> float:
    return math.hypot(r.vel_enu_m_s[0], r.vel_enu_m_s[1])


def _acc(r: Reference) -> float:
    return math.sqrt(sum(a * a for a in r.acc_enu_m_s2))


# -- goto ------------------------------------------------------------------------------------------
def test_a_long_goto_cruises_at_its_speed_and_arrives_at_rest() -> None:
    v, a = 3.0, 2.0
    traj = Trajectory.goto(START, position_ned_m=(10.0, 0.0, -3.0), speed_m_s=v, acc_m_s2=a, limits=LIMITS)
    ta = 1.875 * v / a  # the smootherstep ramp reaching V at peak acceleration A
    cruise = (10.0 - v * ta) / v  # the ramps take V T_a of the 10 m
    assert traj.duration_s == pytest.approx(2 * ta + cruise, rel=1e-12)
    assert _speed_xy(traj.sample(ta / 2)) == pytest.approx(v / 2, rel=1e-12)  # mid-ramp: half the speed …
    assert _acc(traj.sample(ta / 2)) == pytest.approx(a, rel=1e-12)  # … at the peak acceleration
    for tau in np.linspace(ta, ta + cruise, 7):
        r = traj.sample(float(tau))
        assert _speed_xy(r) == pytest.approx(v, rel=1e-12) and _acc(r) == pytest.approx(0.0, abs=1e-9)
    assert traj.peaks.speed_xy_m_s == pytest.approx(v, rel=1e-12)
    assert traj.peaks.acc_xy_m_s2 <= a * (1 + 1e-9)
    end = traj.sample(traj.duration_s)
    assert end.pos_enu_m == pytest.approx((0.0, 10.0, 3.0), abs=1e-12)  # NED north 10 m = ENU y 10 m
    for later in (traj.duration_s, traj.duration_s + 5.0):
        r = traj.sample(later)
        assert r.vel_enu_m_s == (0.0, 0.0, 0.0) and r.acc_enu_m_s2 == (0.0, 0.0, 0.0)
    before = traj.sample(-1.0)
    assert before.pos_enu_m == START.pos_enu_m and before.vel_enu_m_s == (0.0, 0.0, 0.0)


def test_a_short_goto_never_reaches_cruise_but_keeps_the_acceleration() -> None:
    v, a, length = 3.0, 2.0, 1.0
    traj = Trajectory.goto(START, position_enu_m=(length, 0.0, 3.0), speed_m_s=v, acc_m_s2=a, limits=LIMITS)
    peak = math.sqrt(a * length / 1.875)  # V' T_a' = L with T_a' = 1.875 V' / A
    assert peak < v
    assert traj.peaks.speed_xy_m_s == pytest.approx(peak, rel=1e-6)
    ta = 1.875 * peak / a
    assert traj.duration_s == pytest.approx(2 * ta, rel=1e-12)
    assert _acc(traj.sample(ta / 2)) == pytest.approx(a, rel=1e-12)  # mid-ramp, still at the peak acceleration
    assert traj.peaks.acc_xy_m_s2 <= a * (1 + 1e-9)


def test_goto_acceleration_is_continuous_and_bounded() -> None:
    traj = Trajectory.goto(START, position_ned_m=(10.0, 0.0, -3.0), speed_m_s=3.0, acc_m_s2=2.0, limits=LIMITS)
    tau = np.linspace(-0.5, traj.duration_s + 0.5, 20001)
    acc = traj.samples(tau).acc_enu_m_s2
    step = np.max(np.abs(np.diff(acc, axis=1)))
    # Jerk is bounded by (10/√3) V / T_a² = 2.46 m/s³: over 0.35 ms no jump beyond that (plus rounding).
    jerk_max = 10 / math.sqrt(3) * 3.0 / (1.875 * 3.0 / 2.0) ** 2
    assert step <= jerk_max * (tau[1] - tau[0]) * 1.01
    assert np.max(np.linalg.norm(acc, axis=0)) <= 2.0 * (1 + 1e-9)


def test_vertical_legs_keep_the_separate_climb_and_descent_limits() -> None:
    up = Trajectory.goto(START, position_enu_m=(0.0, 0.0, 13.0), speed_m_s=5.0, limits=LIMITS)
    assert up.peaks.speed_up_m_s == pytest.approx(3.0, rel=1e-9) and up.peaks.speed_xy_m_s == 0.0
    down = Trajectory.goto(up.end, position_enu_m=(0.0, 0.0, 3.0), speed_m_s=5.0, limits=LIMITS)
    assert down.peaks.speed_down_m_s == pytest.approx(1.5, rel=1e-9)
    # 45° down: the descent limit binds, so the horizontal speed is 1.5 m/s too, below the 5 m/s asked.
    slant = Trajectory.goto(up.end, position_enu_m=(10.0, 0.0, 3.0), speed_m_s=5.0, limits=LIMITS)
    assert slant.peaks.speed_down_m_s == pytest.approx(1.5, rel=1e-9)
    assert slant.peaks.speed_xy_m_s == pytest.approx(1.5, rel=1e-9)
    for t in (up, down, slant):  # the vertical acceleration limits and the tilt hold too
        assert t.peaks.acc_up_m_s2 <= 4.0 * (1 + 1e-9) and t.peaks.acc_down_m_s2 <= 3.0 * (1 + 1e-9)
        assert t.peaks.tilt_ratio <= 1.0


def test_goto_yaw_modes() -> None:
    east = (10.0, 0.0, 3.0)  # ENU: 10 m east
    hold = Trajectory.goto(START, position_enu_m=east, speed_m_s=3.0, limits=LIMITS)
    assert {hold.sample(t).yaw_rad for t in np.linspace(0, hold.duration_s, 50)} == {START.yaw_rad}
    # A fixed heading is turned to on the way, the short way round (north to east: ENU π/2 → 0), over the leg.
    fixed = Trajectory.goto(START, position_enu_m=east, speed_m_s=3.0, yaw_ned_rad=math.pi / 2, limits=LIMITS)
    assert fixed.end.yaw_rad == pytest.approx(0.0, abs=1e-12)
    assert fixed.duration_s == hold.duration_s  # the leg (5.2 s) is longer than the turn needs (3.75 s)
    assert fixed.peaks.yaw_rate_rad_s == pytest.approx(1.875 * (math.pi / 2) / hold.duration_s, rel=1e-4)
    # Velocity: turn on the spot to the leg's heading (east, ENU 0), then fly it facing east.
    vel = Trajectory.goto(START, position_enu_m=east, speed_m_s=3.0, yaw="velocity", limits=LIMITS)
    turn = 1.875 * (math.pi / 2) / LIMITS.max_yaw_rate_rad_s  # the minimum-jerk turn at the rate limit
    assert vel.duration_s == pytest.approx(turn + hold.duration_s, rel=1e-9)
    assert vel.sample(turn / 2).pos_enu_m == START.pos_enu_m  # still turning, not moving
    for t in np.linspace(turn, vel.duration_s, 20):
        assert math.cos(vel.sample(float(t)).yaw_rad) == pytest.approx(1.0, abs=1e-12)
    assert vel.peaks.yaw_rate_rad_s == pytest.approx(LIMITS.max_yaw_rate_rad_s, rel=1e-5)  # sampled every 10 ms


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"speed_m_s": 6.0}, "limits.max_speed_xy_m_s"),
    ({"speed_m_s": 3.0, "acc_m_s2": 4.0}, "acc_m_s2"),
    ({"speed_m_s": 3.0, "position_enu_m": (60.0, 0.0, 3.0)}, "geofence"),
    ({"speed_m_s": 3.0, "position_ned_m": (1.0, 0.0, -3.0)}, "exactly one"),
    ({"speed_m_s": 3.0, "yaw": "velocity", "yaw_ned_rad": 0.0}, "at most one"),
])
def test_goto_refuses_what_the_limits_do_not_allow(kwargs: dict, needle: str) -> None:
    args = {"position_enu_m": (5.0, 0.0, 3.0), **kwargs}
    if "position_ned_m" in kwargs:
        args["position_enu_m"] = (5.0, 0.0, 3.0)
    with pytest.raises(TrajectoryError, match=needle.replace(".", r"\.")):
        Trajectory.goto(START, limits=LIMITS, **args)


# -- circle ----------------------------------------------------------------------------------------
def test_circle_radius_speed_centripetal_acceleration_and_sense() -> None:
    r, v = 3.0, 2.0
    for direction, sense in (("counter-clockwise", 1.0), ("clockwise", -1.0)):
        traj = Trajectory.circle(center_enu_m=(3.0, 0.0, 3.0), radius_m=r, speed_m_s=v, direction=direction,
                                 turns=1.0, start=START, yaw="velocity", limits=LIMITS)
        s = traj.samples(traj.check_times())
        rel = s.pos_enu_m[:2] - np.array([[3.0], [0.0]])
        assert np.allclose(np.hypot(rel[0], rel[1]), r, atol=1e-9)  # on the circle all along (no lead-in needed)
        assert np.allclose(s.pos_enu_m[2], 3.0)
        cross = rel[0] * s.vel_enu_m_s[1] - rel[1] * s.vel_enu_m_s[0]  # (p − c) × v, z: + = counter-clockwise
        moving = np.hypot(s.vel_enu_m_s[0], s.vel_enu_m_s[1]) > 1e-6
        assert np.all(np.sign(cross[moving]) == sense)
        speed = np.hypot(s.vel_enu_m_s[0], s.vel_enu_m_s[1])
        cruise = speed > v * (1 - 1e-9)
        assert cruise.sum() > 100 and traj.peaks.speed_xy_m_s == pytest.approx(v, rel=1e-9)
        # At cruise the acceleration is v²/r, toward the centre.
        inward = -(rel[0] * s.acc_enu_m_s2[0] + rel[1] * s.acc_enu_m_s2[1]) / r
        assert np.allclose(inward[cruise], v * v / r, rtol=1e-6)
        assert np.allclose(np.hypot(s.acc_enu_m_s2[0], s.acc_enu_m_s2[1])[cruise], v * v / r, rtol=1e-6)
        assert traj.peaks.acc_xy_m_s2 <= LIMITS.max_acc_xy_m_s2 * (1 + 1e-9)  # spin-up on top: still within
        angle = np.unwrap(np.arctan2(rel[1], rel[0]))
        assert angle[-1] - angle[0] == pytest.approx(sense * 2 * math.pi, abs=1e-9)  # exactly one turn
        assert traj.end.vel_enu_m_s == (0.0, 0.0, 0.0)


def test_helix_climbs_at_its_rate_and_a_duration_is_kept() -> None:
    traj = Trajectory.circle(center_enu_m=(0.0, 0.0, 5.0), radius_m=4.0, speed_m_s=2.0,
                             direction="clockwise", duration_s=20.0, climb_rate_m_s=0.5, yaw_enu_rad=0.0,
                             limits=LIMITS)
    assert traj.duration_s == pytest.approx(20.0, rel=1e-12)
    s = traj.samples(traj.check_times())
    cruise = np.hypot(s.vel_enu_m_s[0], s.vel_enu_m_s[1]) > 2.0 * (1 - 1e-9)
    assert np.allclose(s.vel_enu_m_s[2][cruise], 0.5, rtol=1e-9)
    # Climb per metre of arc is 0.5 / 2: z rises by a quarter of the arc length flown.
    arc = np.sum(np.hypot(np.diff(s.pos_enu_m[0]), np.diff(s.pos_enu_m[1])))
    assert s.pos_enu_m[2][-1] - 5.0 == pytest.approx(arc / 4.0, rel=1e-4)
    assert set(np.round(s.yaw_rad, 12)) == {0.0}


def test_circle_refuses_a_centripetal_acceleration_over_the_limit() -> None:
    with pytest.raises(TrajectoryError, match="centripetal"):  # 3²/2 = 4.5 m/s² > 3 m/s²
        Trajectory.circle(center_enu_m=(0.0, 0.0, 5.0), radius_m=2.0, speed_m_s=3.0, direction="clockwise",
                          turns=1.0, yaw_enu_rad=0.0, limits=LIMITS)
    with pytest.raises(TrajectoryError, match="yaw rate"):  # the tangent at 2/2 = 1 rad/s > 0.785 rad/s
        Trajectory.circle(center_enu_m=(0.0, 0.0, 5.0), radius_m=2.0, speed_m_s=2.0, direction="clockwise",
                          turns=1.0, yaw="velocity", limits=LIMITS)
    with pytest.raises(TrajectoryError, match="geofence"):
        Trajectory.circle(center_enu_m=(48.0, 0.0, 5.0), radius_m=4.0, speed_m_s=2.0, direction="clockwise",
                          turns=1.0, yaw_enu_rad=0.0, limits=LIMITS)


def test_a_circle_away_from_the_start_gets_a_lead_in_within_the_limits() -> None:
    traj = Trajectory.circle(center_enu_m=(10.0, 10.0, 4.0), radius_m=3.0, speed_m_s=2.0,
                             direction="counter-clockwise", turns=0.5, start=START, yaw="velocity", limits=LIMITS)
    assert traj.start.pos_enu_m == START.pos_enu_m and traj.start.yaw_rad == START.yaw_rad
    # The lead-in ends at the circle's point nearest the start, at rest, facing along the tangent.
    d = 1 / math.sqrt(2)
    entry = (10.0 - 3.0 * d, 10.0 - 3.0 * d, 4.0)
    s = traj.samples(traj.check_times())
    k = int(np.argmin(np.linalg.norm(s.pos_enu_m.T - np.array(entry), axis=1)))
    assert np.linalg.norm(s.pos_enu_m[:, k] - entry) < 1e-3
    assert np.linalg.norm(s.vel_enu_m_s[:, k]) < 1e-2
    assert math.cos(s.yaw_rad[k] - (math.atan2(-d, -d) + math.pi / 2)) == pytest.approx(1.0, abs=1e-5)
    p = traj.peaks
    assert p.speed_xy_m_s <= 2.0 * (1 + 1e-9) and p.acc_xy_m_s2 <= 3.0 * (1 + 1e-9)
    assert p.yaw_rate_rad_s <= 0.785 * (1 + 1e-6) and p.yaw_acc_rad_s2 <= 1.047 * (1 + 1e-6)


def test_within_checks_a_trajectory_against_another_vehicles_limits() -> None:
    traj = Trajectory.goto(START, position_enu_m=(10.0, 0.0, 4.0), speed_m_s=3.0, limits=LIMITS)
    assert traj.within(LIMITS) is traj  # its own limits: itself, unchecked again
    slower = dataclasses.replace(LIMITS, max_speed_xy_m_s=2.0)
    with pytest.raises(TrajectoryError, match="speed"):
        traj.within(slower)  # cruises at 3 m/s: more than the other vehicle may
    fenced = dataclasses.replace(LIMITS, geofence_min_enu_m=(-5.0, -5.0, -1.0), geofence_max_enu_m=(5.0, 5.0, 10.0))
    with pytest.raises(TrajectoryError):
        traj.within(fenced)  # ends 10 m east: outside that fence
    looser = dataclasses.replace(LIMITS, max_speed_xy_m_s=8.0)
    same = traj.within(looser)
    assert same.limits == looser and same.duration_s == traj.duration_s and same.end == traj.end


# -- every kind: derivatives against finite differences of the trajectory itself ---------------------
def _kinds() -> dict[str, Trajectory]:
    T = Trajectory
    return {
        "goto-fixed-yaw": T.goto(START, position_ned_m=(4.0, 6.0, -5.0), speed_m_s=3.0, yaw_ned_rad=2.5,
                                 limits=LIMITS),
        "goto-velocity": T.goto(START, position_ned_m=(-4.0, 6.0, -2.0), speed_m_s=3.0, yaw="velocity",
                                limits=LIMITS),
        "circle-tangent": T.circle(center_enu_m=(2.0, 2.0, 4.0), radius_m=3.0, speed_m_s=2.0,
                                   direction="clockwise", turns=1.3, climb_rate_m_s=0.3, start=START,
                                   yaw="velocity", limits=LIMITS),
        "waypoints-velocity": T.waypoints(START, points_enu_m=[(3.0, 1.0, 3.0), (5.0, 4.0, 4.0), (2.0, 6.0, 3.5),
                                                                (-1.0, 3.0, 3.0)], speed_m_s=2.5, yaw="velocity",
                                          limits=LIMITS),
    }


KINDS = _kinds()


@pytest.mark.parametrize("name", sorted(KINDS))
@settings(max_examples=60, deadline=None)
@given(frac=st.floats(0.0, 1.0))
def test_velocity_acceleration_and_yaw_rates_are_the_derivatives(name: str, frac: float) -> None:
    traj = KINDS[name]
    h = 1e-4
    tau = frac * traj.duration_s
    if np.min(np.abs(traj.breaks_s - tau)) < 3 * h:
        tau = min(tau + 7 * h, traj.duration_s - 7 * h)  # central differences across a joint would straddle it
    lo, mid, hi = traj.sample(tau - h), traj.sample(tau), traj.sample(tau + h)
    fd_v = (np.array(hi.pos_enu_m) - lo.pos_enu_m) / (2 * h)
    fd_a = (np.array(hi.vel_enu_m_s) - lo.vel_enu_m_s) / (2 * h)
    # Central differences are exact to h² |third derivative| / 6: with jerk ≤ 20 m/s³, 4e-8; 1e-6 of room.
    assert np.allclose(fd_v, mid.vel_enu_m_s, atol=1e-6)
    assert np.allclose(fd_a, mid.acc_enu_m_s2, atol=1e-6)
    assert (hi.yaw_rad - lo.yaw_rad) / (2 * h) == pytest.approx(mid.yaw_rate_rad_s, abs=1e-5)
    assert (hi.yaw_rate_rad_s - lo.yaw_rate_rad_s) / (2 * h) == pytest.approx(mid.yaw_acc_rad_s2, abs=1e-4)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_every_kind_keeps_its_limits_starts_and_ends_at_rest_and_samples_like_sample(name: str) -> None:
    traj = KINDS[name]
    p = traj.peaks
    for field, limit in (("speed_xy_m_s", 5.0), ("speed_up_m_s", 3.0), ("speed_down_m_s", 1.5),
                         ("acc_xy_m_s2", 3.0), ("acc_up_m_s2", 4.0), ("acc_down_m_s2", 3.0), ("tilt_ratio", 1.0),
                         ("yaw_rate_rad_s", 0.785), ("yaw_acc_rad_s2", 1.047)):
        assert getattr(p, field) <= limit * (1 + 1e-6), field
    for r in (traj.start, traj.end, traj.sample(0.0), traj.sample(traj.duration_s)):
        assert r.vel_enu_m_s == (0.0, 0.0, 0.0) and r.yaw_rate_rad_s == 0.0
    tau = np.linspace(-1.0, traj.duration_s + 1.0, 997)
    s = traj.samples(tau)
    for i, t in enumerate(tau):  # the vectorized checks evaluate the same formulas as the per-tick path
        r = traj.sample(float(t))
        assert np.allclose(s.pos_enu_m[:, i], r.pos_enu_m, atol=1e-12)
        assert np.allclose(s.vel_enu_m_s[:, i], r.vel_enu_m_s, atol=1e-12)
        assert np.allclose(s.acc_enu_m_s2[:, i], r.acc_enu_m_s2, atol=1e-12)
        assert np.allclose((s.yaw_rad[i], s.yaw_rate_rad_s[i], s.yaw_acc_rad_s2[i]),
                           (r.yaw_rad, r.yaw_rate_rad_s, r.yaw_acc_rad_s2), atol=1e-12)


# -- yaw that follows the velocity -----------------------------------------------------------------
@pytest.mark.parametrize("name", ["circle-tangent", "waypoints-velocity", "goto-velocity"])
def test_yaw_follows_the_velocity_continuously(name: str) -> None:
    traj = KINDS[name]
    s = traj.samples(np.linspace(0.0, traj.duration_s, 40001))
    vx, vy = s.vel_enu_m_s[0], s.vel_enu_m_s[1]
    fast = np.hypot(vx, vy) >= 0.5  # above the blend band: the heading is the velocity's
    assert fast.sum() > 1000
    # tan ψ = vy / vx, in the velocity's own quadrant: (cos ψ, sin ψ) ∥ (vx, vy).
    assert np.allclose(np.cos(s.yaw_rad[fast]) * vy[fast] - np.sin(s.yaw_rad[fast]) * vx[fast], 0.0, atol=1e-9)
    assert np.all(np.cos(s.yaw_rad[fast]) * vx[fast] + np.sin(s.yaw_rad[fast]) * vy[fast] > 0.0)
    # Continuous (unwrapped): no sample-to-sample step beyond what the peak rate allows.
    dt = s.tau_s[1] - s.tau_s[0]
    assert np.max(np.abs(np.diff(s.yaw_rad))) <= 1.01 * np.max(np.abs(s.yaw_rate_rad_s)) * dt + 1e-12


def test_yaw_turns_through_plus_minus_pi_without_a_jump() -> None:
    traj = Trajectory.circle(center_enu_m=(0.0, 0.0, 5.0), radius_m=4.0, speed_m_s=2.0,
                             direction="counter-clockwise", turns=1.5, yaw="velocity", limits=LIMITS)
    s = traj.samples(np.linspace(0.0, traj.duration_s, 20001))
    assert np.max(np.abs(np.diff(s.yaw_rad))) < 0.01
    assert s.yaw_rad[-1] - s.yaw_rad[0] == pytest.approx(1.5 * 2 * math.pi, abs=1e-9)  # it kept turning
    assert np.any(np.abs(np.remainder(s.yaw_rad, 2 * np.pi) - np.pi) < 0.01)  # …through ±π


#: The stop-and-go legs: 4 m at up to 1 m/s, 0.5 m/s².
LEG = (4.0, 1.0, 0.5)


def _stop_and_go() -> PiecewisePolynomial:
    """East 4 m, a 2 s stop, then north 4 m: two rest-to-rest S-curves in one path (ENU)."""
    leg = s_curve(*LEG).profile
    assert leg is not None
    t1 = leg.duration_s
    c = leg.coeffs[:, 0, :]
    east = np.zeros((len(c), 3, 7))
    east[:, 0] = c
    hold = np.zeros((1, 3, 7))
    hold[0, 0, 0] = 4.0
    north = np.zeros((len(c), 3, 7))
    north[:, 0, 0] = 4.0
    north[:, 1] = c
    breaks = np.concatenate([leg.breaks_s, [t1 + 2.0], t1 + 2.0 + leg.breaks_s[1:]])
    return PiecewisePolynomial(breaks, np.concatenate([east, hold, north]))


def test_velocity_yaw_holds_the_last_heading_at_rest_and_blends_into_the_next() -> None:
    path = _stop_and_go()
    yaw = VelocityYaw(path, start_rad=0.3)
    t1 = s_curve(*LEG).duration_s
    tau = np.linspace(0.0, path.duration_s, 30001)
    d = path.many(tau)
    psi = yaw.many(tau, d)
    assert psi[0, 0] == 0.3  # before it moves: the start heading
    east = (tau > 0.3 * t1) & (tau < 0.7 * t1)
    assert np.allclose(psi[0][east], 0.0, atol=1e-12)  # moving east: ψ = atan2(0, +) = 0
    stopped = (tau > t1) & (tau < t1 + 2.0)
    assert np.allclose(psi[0][stopped], 0.0, atol=1e-12) and np.all(psi[1][stopped] == 0.0)  # held
    north = tau > t1 + 2.0 + 0.4 * t1
    assert np.allclose(psi[0][north], math.pi / 2, atol=1e-12)
    # The blends (from 0.3 to east, from east to north) have no jump: steps within the rates' bound.
    assert np.max(np.abs(np.diff(psi[0]))) <= 1.01 * np.max(np.abs(psi[1])) * (tau[1] - tau[0]) + 1e-12
    # ψ̇, ψ̈ are the derivatives of ψ: central differences of the profile itself, h = 10 µs. ψ̈ is continuous
    # but has corners where the speed crosses the band's ends (σ''' is not 0 there): the error is at most
    # h |Δψ⃛| ≈ 1e-5 · 200 rad/s³ on these legs.
    h = 1e-5
    t = np.random.default_rng(1).uniform(h, path.duration_s - h, 3000)
    lo, mid, hi = (yaw.many(x, path.many(x)) for x in (t - h, t, t + h))
    assert np.allclose((hi[0] - lo[0]) / (2 * h), mid[1], atol=1e-6)
    assert np.allclose((hi[1] - lo[1]) / (2 * h), mid[2], atol=5e-3)


# -- the source, the export, the limits ------------------------------------------------------------
def _state(p: tuple[float, float, float]) -> VehicleState:
    return VehicleState(pos_enu_m=p, vel_enu_m_s=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, 0.0),
                        euler_rate_rad_s=(0.0, 0.0, 0.0))


def test_trajectory_source_flies_from_its_first_tick_then_holds_the_end_at_rest() -> None:
    traj = Trajectory.goto(START, position_enu_m=(3.0, 0.0, 3.0), speed_m_s=2.0, limits=LIMITS)
    src = TrajectorySource(traj)
    assert isinstance(src, ReferenceSource) and not src.done
    t0 = 12.34
    ticks = [t0 + 0.01 * k for k in range(int(traj.duration_s / 0.01) + 50)]
    refs = [src.reference(t, _state((0.0, 0.0, 3.0))) for t in ticks]
    for t, r in zip(ticks, refs):
        if t - t0 < traj.duration_s:
            assert r == traj.sample(t - t0)
        else:
            assert r == traj.end and r.vel_enu_m_s == (0.0, 0.0, 0.0)
    assert src.done and src.t0_s == t0
    assert len(src.log) == 2  # started, done — once each
    src.reference(ticks[-1] + 100.0, _state((9.0, 9.0, 9.0)))
    assert len(src.log) == 2


def test_offboard_trajectory_is_a_lazy_export() -> None:
    import offboard
    import offboard.trajectory

    assert offboard.Trajectory is offboard.trajectory.Trajectory and offboard.Limits is Limits
    with pytest.raises(AttributeError):
        offboard.NoSuchThing  # noqa: B018
    code = "import sys, offboard; print('offboard.trajectory' in sys.modules, 'numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]  # `import offboard` stays light


def test_limits_from_the_daemon_settings() -> None:
    from offboard.daemon.config import load_daemon_settings

    settings = load_daemon_settings(sets=["daemon.limits.max_speed_xy_m_s=2.0", "controller.limits.max_tilt_rad=0.4",
                                          "daemon.geofence.max_enu_m=[10, 10, 10]"])
    lim = Limits.from_settings(settings)
    assert lim.max_speed_xy_m_s == 2.0 and lim.max_tilt_rad == 0.4 and lim.geofence_max_enu_m == (10.0, 10.0, 10.0)
    assert lim.tilt_acc_m_s2 == pytest.approx(settings.controller.model.gravity_m_s2 * math.tan(0.4))
    assert lim.acc_xy_m_s2 == min(lim.max_acc_xy_m_s2, lim.tilt_acc_m_s2)
    old = dataclasses.replace(settings, daemon=dataclasses.replace(settings.daemon, limits=None))
    assert Limits.from_settings(old).max_speed_xy_m_s == Limits.defaults().max_speed_xy_m_s  # recorded before it


def test_the_trajectory_package_loads_no_io_layer() -> None:
    """Pure math and the CSV reader: importing every module of offboard.trajectory loads no asyncio, sockets,
    pymavlink or daemon (only Limits.defaults() reads the daemon's configuration, when it is called)."""
    code = ("import sys, offboard.trajectory, offboard.trajectory.csvfile, offboard.trajectory.minsnap\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('asyncio', 'socket', 'pymavlink', 'mcap')"
            " or m.startswith('offboard.daemon')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


finite = st.floats(-60.0, 60.0, allow_nan=False)
point = st.tuples(finite, finite, st.floats(-2.0, 35.0))


def _within(traj: Trajectory) -> None:
    p = traj.peaks
    for field, limit in (("speed_xy_m_s", 5.0), ("speed_up_m_s", 3.0), ("speed_down_m_s", 1.5),
                         ("acc_xy_m_s2", 3.0), ("acc_up_m_s2", 4.0), ("acc_down_m_s2", 3.0), ("tilt_ratio", 1.0),
                         ("yaw_rate_rad_s", 0.785), ("yaw_acc_rad_s2", 1.047)):
        assert getattr(p, field) <= limit * (1 + 1e-6), field
    # The fence as the planner checks it (offboard/trajectory/limits.py): 1 nm of slack for the float rounding
    # of a plan that ends exactly on it (a goto to y = 50.0 peaked at 50.00000000000001).
    lo, hi = LIMITS.geofence_min_enu_m, LIMITS.geofence_max_enu_m
    assert lo is not None and hi is not None
    assert all(a - 1e-9 <= x for a, x in zip(lo, p.min_enu_m)) and all(x <= b + 1e-9 for b, x in zip(hi, p.max_enu_m))
    assert traj.end.vel_enu_m_s == (0.0, 0.0, 0.0)


@settings(max_examples=40, deadline=None)
@given(target=point, speed=st.floats(0.05, 8.0), acc=st.none() | st.floats(0.05, 4.0),
       yaw=st.sampled_from([None, "velocity", 2.0]))
def test_any_goto_is_refused_or_within_the_limits(target: tuple, speed: float, acc: float | None,
                                                  yaw: object) -> None:
    kw = {"yaw_enu_rad": yaw} if isinstance(yaw, float) else {"yaw": yaw}
    try:
        traj = Trajectory.goto(START, position_enu_m=target, speed_m_s=speed, acc_m_s2=acc, limits=LIMITS, **kw)
    except TrajectoryError:
        assert speed > 5.0 or (acc or 0.0) > 3.0 or not LIMITS.inside(target)  # refused only for a reason
        return
    _within(traj)
    assert traj.end.pos_enu_m == pytest.approx(target, abs=1e-9)


@settings(max_examples=25, deadline=None)
@given(points=st.lists(point, min_size=1, max_size=5), speed=st.floats(0.3, 5.0))
def test_any_waypoints_path_is_refused_or_within_the_limits(points: list, speed: float) -> None:
    try:
        traj = Trajectory.waypoints(START, points_enu_m=points, speed_m_s=speed, limits=LIMITS)
    except TrajectoryError as exc:
        assert "geofence" in str(exc) or "where" in str(exc) or "more than" in str(exc), str(exc)
        return
    _within(traj)
