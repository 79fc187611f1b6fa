"""Trajectory files (offboard/trajectory/csvfile.py): the format, the interpolation against an analytic path
with its error bounds, NED against ENU, and every kind of bad input as an error naming file, line, column.

The analytic path, per ENU axis: f(t) = c + A (1 − cos ωt) / 2, ω = 2π / T, at rest at both ends (so the
clamped spline's end conditions ṗ = 0 are exact). Its cubic spline through rows h apart is within Hall &
Meyer's (1976) bounds: |f − s| ≤ 5/384 h⁴ M, |f' − s'| ≤ 1/24 h³ M, |f'' − s''| ≤ 3/8 h² M, M = max |f⁗|
= |A| ω⁴ / 2. Given p, ṗ, p̈ at the rows, each interval's quintic Hermite is within
max |f⁽⁶⁾| (h/2)⁶ / 6! of f."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from offboard.control.types import Reference
from offboard.trajectory import Trajectory, TrajectoryError
from offboard.trajectory.csvfile import read_csv
from tests.trajectory_cases import LIMITS, START

T_S = 10.0
H_S = 0.1
W = 2 * math.pi / T_S
#: ENU per axis: (centre c, amplitude A) of f(t) = c + A (1 − cos ωt) / 2.
AXES = ((1.0, 4.0), (-2.0, -3.0), (3.0, 1.0))


def f(t: np.ndarray, order: int = 0) -> np.ndarray:
    """The analytic path (3 × n, ENU) or its *order*-th derivative: −(A/2) ωⁿ cos(ωt + nπ/2) for n ≥ 1."""
    if order == 0:
        return np.array([c + a * (1 - np.cos(W * t)) / 2 for c, a in AXES])
    return np.array([-a / 2 * W ** order * np.cos(W * t + order * math.pi / 2) for _, a in AXES])


def write_ned(path: Path, t: np.ndarray, with_v: bool = False, with_a: bool = False, yaw: np.ndarray | None = None,
              comment: bool = True) -> Path:
    """*path* as a NED file (MAVSDK's names) of the analytic path at times *t*."""
    p, v, a = f(t), f(t, 1), f(t, 2)
    cols = {"t_s": t, "north_m": p[1], "east_m": p[0], "down_m": -p[2]}
    if with_v:
        cols.update({"vn_m_s": v[1], "ve_m_s": v[0], "vd_m_s": -v[2]})
    if with_a:
        cols.update({"an_m_s2": a[1], "ae_m_s2": a[0], "ad_m_s2": -a[2]})
    if yaw is not None:
        cols["yaw_rad"] = math.pi / 2 - yaw  # an ENU heading as MAVSDK's (from north, clockwise)
    lines = ["# the analytic path of tests/test_trajectory_csv.py", ""] if comment else []
    lines.append(",".join(cols))
    lines += [",".join(repr(float(c[k])) for c in cols.values()) for k in range(len(t))]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_positions_only_are_splined_within_the_cubic_spline_bounds(tmp_path: Path) -> None:
    t = np.arange(0.0, T_S + 1e-9, H_S)
    data = read_csv(write_ned(tmp_path / "p.csv", t))
    assert data.frame == "ned" and data.lines[0] == 4  # two comment lines and a blank one skipped, then the header
    tau = np.linspace(0.0, T_S, 20001)
    d = data.path.many(tau)
    for axis, (_, a) in enumerate(AXES):
        m4 = abs(a) * W ** 4 / 2
        assert np.max(np.abs(d[0, axis] - f(tau)[axis])) <= 5 / 384 * H_S ** 4 * m4
        assert np.max(np.abs(d[1, axis] - f(tau, 1)[axis])) <= H_S ** 3 / 24 * m4
        assert np.max(np.abs(d[2, axis] - f(tau, 2)[axis])) <= 3 / 8 * H_S ** 2 * m4
    rows = data.path.many(data.t_s)
    assert np.allclose(rows[0], f(t), atol=1e-12)  # exact at the rows
    assert np.allclose(rows[1][:, [0, -1]], 0.0, atol=1e-15)  # clamped: at rest at both ends


def test_given_velocities_and_accelerations_are_met_and_interpolated_by_quintics(tmp_path: Path) -> None:
    t = np.arange(0.0, T_S + 1e-9, H_S)
    data = read_csv(write_ned(tmp_path / "pva.csv", t, with_v=True, with_a=True))
    tau = np.linspace(0.0, T_S, 20001)
    d = data.path.many(tau)
    m6 = max(abs(a) for _, a in AXES) * W ** 6 / 2
    assert np.max(np.abs(d[0] - f(tau))) <= max(m6 * (H_S / 2) ** 6 / 720, 1e-11)
    rows = data.path.many(data.t_s)
    assert np.allclose(rows[1], f(t, 1), atol=1e-12) and np.allclose(rows[2], f(t, 2), atol=1e-12)
    # Velocities alone: p̈ at the rows is a spline's slope of ṗ (exact to O(h²) ≈ 3e-3 m/s² here), which
    # moves the quintic's position by at most max|H₂| h² δa ≈ 0.017 · 0.01 · 3e-3 per end: 1e-5 m covers it.
    dv = read_csv(write_ned(tmp_path / "pv.csv", t, with_v=True)).path.many(tau)
    assert np.max(np.abs(dv[0] - f(tau))) <= 1e-5
    assert np.max(np.abs(dv[1] - f(tau, 1))) <= 1e-4


def test_a_ned_and_an_enu_file_of_the_same_path_are_the_same_trajectory(tmp_path: Path) -> None:
    t = np.arange(0.0, T_S + 1e-9, H_S)
    heading = 0.3 + 0.1 * np.sin(W * t) + 2.0 * (1 - np.cos(W * t))  # ENU, passing ±π on the way
    ned = read_csv(write_ned(tmp_path / "ned.csv", t, with_v=True, yaw=np.remainder(heading, 2 * np.pi)))
    p, v = f(t), f(t, 1)
    cols = {"yaw_rad": heading, "up_m": p[2], "vu_m_s": v[2], "t_s": t, "east_m": p[0], "vn_m_s": v[1],
            "north_m": p[1], "ve_m_s": v[0]}  # any column order
    lines = [",".join(cols)] + [",".join(repr(float(c[k])) for c in cols.values()) for k in range(len(t))]
    (tmp_path / "enu.csv").write_text("\n".join(lines) + "\n")
    enu = read_csv(tmp_path / "enu.csv")
    assert (ned.frame, enu.frame) == ("ned", "enu")
    tau = np.linspace(0.0, T_S, 5001)
    assert np.allclose(ned.path.many(tau), enu.path.many(tau), atol=1e-9)
    assert ned.yaw is not None and enu.yaw is not None
    yn, ye = ned.yaw.many(tau), enu.yaw.many(tau)
    # Each file's yaw_rad in its own convention (NED: from north, clockwise; ENU: from east, counter-
    # clockwise) gives one ENU heading, continuous through ±π, equal up to a whole number of turns.
    shift = (ye[0, 0, 0] - yn[0, 0, 0]) / (2 * math.pi)
    assert shift == pytest.approx(round(shift), abs=1e-12)
    assert np.allclose(yn[0] + 2 * math.pi * round(shift), ye[0], atol=1e-9)
    assert np.allclose(yn[1:3], ye[1:3], atol=1e-9)
    assert np.allclose(enu.yaw.many(t)[0, 0], heading, atol=1e-12)  # through every row's value


def test_a_file_flies_as_a_trajectory_with_a_lead_in_and_its_yaw(tmp_path: Path) -> None:
    t = np.arange(0.0, T_S + 1e-9, H_S)
    heading = 1.0 - 0.5 * (1 - np.cos(W * t))
    path = write_ned(tmp_path / "y.csv", t, yaw=heading)
    traj = Trajectory.from_csv(path, start=START, limits=LIMITS)  # yaw from the file by default
    assert traj.start.pos_enu_m == START.pos_enu_m and traj.start.yaw_rad == START.yaw_rad
    lead = traj.duration_s - T_S
    assert lead > 0.0  # the file starts at (1, −2, 3) ENU, not at the start (0, 0, 3)
    for tau in np.linspace(0.0, T_S, 11):
        r = traj.sample(lead + float(tau))
        assert np.allclose(r.pos_enu_m, f(np.array([tau]))[:, 0], atol=1e-6)
        assert math.cos(r.yaw_rad - float(np.interp(tau, t, heading))) == pytest.approx(1.0, abs=1e-6)
    # (yaw="velocity" would be refused: this path runs out and straight back, a half turn at rest.)
    alone = Trajectory.from_csv(path, yaw_enu_rad=0.0, limits=LIMITS)
    assert alone.duration_s == pytest.approx(T_S) and alone.start.pos_enu_m == pytest.approx((1.0, -2.0, 3.0))


#: Tight limits for the files below, so that the one broken is the one meant: a fence at 0.2 m east,
#: 1 m/s horizontally and 0.4 m/s up.
TIGHT = dataclasses.replace(LIMITS, geofence_max_enu_m=(0.2, 50.0, 30.0), max_speed_xy_m_s=1.0, max_speed_up_m_s=0.4)


def _bad(tmp_path: Path, text: str, *needles: str) -> str:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(TrajectoryError) as exc:
        Trajectory.from_csv(p, yaw_enu_rad=0.0, limits=TIGHT)
    msg = str(exc.value)
    assert str(p) in msg, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


GOOD = "t_s,north_m,east_m,down_m\n0,0,0,-3\n1,0.5,0,-3\n2,1,0,-3\n"


@pytest.mark.parametrize(("text", "needles"), [
    (GOOD.replace("2,1,0,-3", "1,1,0,-3"), ("line 4, column t_s", "does not increase")),
    (GOOD.replace("1,0.5,0,-3", "1,nan,0,-3"), ("line 3, column north_m", "finite")),
    (GOOD.replace("1,0.5,0,-3", "1,inf,0,-3"), ("line 3, column north_m", "finite")),
    (GOOD.replace("1,0.5,0,-3", "1,abc,0,-3"), ("line 3, column north_m", "not a number")),
    (GOOD.replace("1,0.5,0,-3", "1,0.5,0"), ("line 3", "expected 4 values")),
    (GOOD.replace("east_m,", "").replace(",0,-3", ",-3"), ("header", "missing column east_m")),
    (GOOD.replace("down_m", "z_m"), ("header, column 'z_m'", "unknown column")),
    (GOOD.replace("down_m", "z_m").replace("east_m", "ve_m_s"), ("header, column 'z_m'", "unknown column")),
    (GOOD.replace("north_m", "north"), ("column 'north'", "did you mean 'north_m'")),
    (GOOD.replace("down_m", "down_m,vu_m_s").replace("-3\n", "-3,0\n"), ("vu_m_s", "ENU", "NED")),
    (GOOD.replace("down_m", "down_m,up_m").replace("-3\n", "-3,3\n"), ("header", "one frame")),
    (GOOD.replace("down_m", "down_m,vn_m_s,ve_m_s").replace("-3\n", "-3,0,0\n"), ("header", "missing vd_m_s")),
    (GOOD.replace("down_m", "down_m,vn_m_s,ve_m_s,vd_m_s,an_m_s2").replace("-3\n", "-3,0,0,0,0\n"),
     ("header", "missing ae_m_s2")),
    (GOOD.replace("down_m", "down_m,an_m_s2,ae_m_s2,ad_m_s2").replace("-3\n", "-3,0,0,0\n"),
     ("header", "need the velocity columns")),
    (GOOD.replace("down_m", "down_m,north_m").replace("-3\n", "-3,0\n"), ("header", "twice")),
    (GOOD.replace("2,1,0,-3", "2,1,0.4,-3"), ("between lines 3 and 4", "column east_m", "geofence")),
    (GOOD.replace("2,1,0,-3", "2,2,0,-3"), ("between lines 2 and 3", "column north_m, east_m", "horizontal speed")),
    (GOOD.replace("1,0.5,0,-3", "1,0.5,0,-3.5").replace("2,1,0,-3", "2,1,0,-4"),
     ("between lines 2 and 3", "column down_m", "climb speed")),
    ("t_s,north_m,east_m,down_m,vn_m_s,ve_m_s,vd_m_s\n0,0,0,-3,0.5,0,0\n1,0.5,0,-3,0,0,0\n",
     ("line 2, columns vn_m_s, ve_m_s, vd_m_s", "starts at rest")),
    ("", ("empty", "header")),
    ("# only a comment\n\n", ("empty",)),
    ("t_s,north_m,east_m,down_m\n", ("0 data row",)),
    ("t_s,north_m,east_m,down_m\n0,0,0,-3\n", ("1 data row",)),
])
def test_bad_files_are_errors_naming_the_file_the_line_and_the_column(tmp_path: Path, text: str,
                                                                      needles: tuple[str, ...]) -> None:
    _bad(tmp_path, text, *needles)


def test_a_missing_file_and_a_missing_yaw_column(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryError, match="not found") as exc:
        Trajectory.from_csv(tmp_path / "nowhere.csv", yaw="velocity", limits=LIMITS)
    assert str(tmp_path / "nowhere.csv") in str(exc.value)
    p = tmp_path / "ok.csv"
    p.write_text(GOOD)
    with pytest.raises(TrajectoryError, match="no yaw_rad column"):
        Trajectory.from_csv(p, yaw="file", limits=LIMITS)
    with pytest.raises(TrajectoryError, match="hold needs start"):
        Trajectory.from_csv(p, limits=LIMITS)
    held = Trajectory.from_csv(p, start=Reference(pos_enu_m=(0.0, 0.0, 3.0), yaw_rad=0.7), limits=LIMITS)
    assert {round(held.sample(t).yaw_rad, 12) for t in np.linspace(0, held.duration_s, 30)} == {0.7}
