"""Planned mission segments (goto, circle, waypoints, trajectory files): loading, checking before flight,
the runner flying them from the previous segment's end, errors naming file, segment and key."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main
from offboard.conf import ConfigError, Layers, build
from offboard.control.types import Reference, VehicleState
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.mission import (
    Circle,
    Goto,
    Hover,
    Mission,
    MissionRunner,
    TrajectoryFile,
    Waypoints,
    check_mission,
    load_mission,
    mission_from_json,
    mission_to_json,
)
from offboard.hil.scenario import load_scenario
from offboard.trajectory import Limits, ReferenceSource, Trajectory
from tests.trajectory_cases import LIMITS

EXAMPLES = ("goto-10m", "circle-r3", "waypoints-6", "ellipse-csv")


def _state(p: tuple[float, float, float], yaw: float = 0.0) -> VehicleState:
    return VehicleState(pos_enu_m=p, vel_enu_m_s=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, yaw),
                        euler_rate_rad_s=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_missions_load_and_plan_within_the_daemon_limits(name: str) -> None:
    settings = load_daemon_settings()
    mission = load_mission(name)
    plans = check_mission(mission, settings)
    planned = [(i, t) for i, t in enumerate(plans) if t is not None]
    assert len(planned) == 1
    i, traj = planned[0]
    before = mission.segments[i - 1]
    assert isinstance(before, Hover)
    # It starts where the hover before it ends, at rest, with its heading.
    assert traj.start.pos_enu_m == pytest.approx(before.target_enu_m, abs=1e-9)
    assert math.cos(traj.start.yaw_rad - before.yaw_rad) == pytest.approx(1.0, abs=1e-12)
    lim = Limits.from_settings(settings)
    p = traj.peaks
    assert p.speed_xy_m_s <= lim.max_speed_xy_m_s and p.acc_xy_m_s2 <= lim.acc_xy_m_s2 * (1 + 1e-6)
    assert p.yaw_rate_rad_s <= lim.max_yaw_rate_rad_s * (1 + 1e-6)
    assert all(lim.inside(c) for c in (p.min_enu_m, p.max_enu_m))


def test_the_goto_example_cruises_at_3_m_s_for_10_m() -> None:
    traj = check_mission(load_mission("goto-10m"), load_daemon_settings())[1]
    assert traj is not None
    assert math.dist(traj.start.pos_enu_m, traj.end.pos_enu_m) == pytest.approx(10.0, abs=1e-9)
    assert traj.peaks.speed_xy_m_s == pytest.approx(3.0, rel=1e-9)


def _mission(tmp_path: Path, seg: str, name: str = "m.yaml") -> Path:
    p = tmp_path / name
    p.write_text("name: m\nsegments:\n  - {kind: hover, position_enu_m: [0, 0, 3], yaw_enu_rad: 0, hold_s: 1}\n"
                 f"  - {seg}\n")
    return p


@pytest.mark.parametrize(("seg", "needle"), [
    ("{kind: goto, position_enu_m: [5, 0, 3], speed_m_s: 3, sped: 1}", "segments[1].sped: unknown key 'sped'"),
    ("{kind: goto, position_enu_m: [5, 0, 3], position_ned_m: [0, 5, -3], speed_m_s: 3}", "exactly one of position"),
    ("{kind: goto, position_enu_m: [5, 0, 3], speed_m_s: -3}", "segments[1].speed_m_s: must be > 0"),
    ("{kind: goto, position_enu_m: [5, 0, 3], speed_m_s: 3, yaw: velocity, yaw_enu_rad: 1}", "at most one of yaw"),
    ("{kind: goto, position_enu_m: [5, 0, 3], speed_m_s: 3, yaw: sideways}", "segments[1].yaw: 'sideways'"),
    ("{kind: circle, center_enu_m: [0, 3, 3], radius_m: 3, speed_m_s: 2, direction: clockwise, turns: 1, "
     "duration_s: 9}", "exactly one of turns or duration_s"),
    ("{kind: circle, center_enu_m: [0, 3, 3], radius_m: 3, speed_m_s: 2, direction: cw, turns: 1}",
     "segments[1].direction: 'cw' is not one of"),
    ("{kind: waypoints, speed_m_s: 2}", "exactly one of points_ned_m or points_enu_m"),
    ("{kind: waypoints, points_enu_m: [[1, 2]], speed_m_s: 2}", "segments[1].points_enu_m[0]: expected 3 values"),
    ("{kind: trajectory}", "missing key 'file'"),
    ("{kind: spiral}", "unknown kind 'spiral'"),
])
def test_bad_segments_are_config_errors_naming_the_file_and_key(tmp_path: Path, seg: str, needle: str) -> None:
    p = _mission(tmp_path, seg)
    with pytest.raises(ConfigError) as exc:
        load_mission(str(p))
    assert str(p) in str(exc.value) and needle in str(exc.value), str(exc.value)


@pytest.mark.parametrize(("seg", "needles"), [
    ("{kind: goto, position_enu_m: [500, 0, 3], speed_m_s: 3}", ("segments[1] (goto)", "geofence")),
    ("{kind: goto, position_enu_m: [5, 0, 3], speed_m_s: 9}", ("segments[1] (goto)", "limits.max_speed_xy_m_s")),
    ("{kind: circle, center_enu_m: [0, 3, 3], radius_m: 1, speed_m_s: 2, direction: clockwise, turns: 1}",
     ("segments[1] (circle)", "centripetal")),
    ("{kind: waypoints, points_enu_m: [[2, 0, 3], [2, 0, 3]], speed_m_s: 2}", ("segments[1] (waypoints)", "points[1]")),
    ("{kind: trajectory, file: paths/none.csv}", ("segments[1] (trajectory)", "paths/none.csv", "not found")),
    ("{kind: trajectory, file: bad.csv}", ("segments[1] (trajectory)", "bad.csv: line 3, column east_m")),
])
def test_check_mission_refuses_what_cannot_be_flown_before_anything_flies(tmp_path: Path, seg: str,
                                                                          needles: tuple[str, ...]) -> None:
    (tmp_path / "bad.csv").write_text("t_s,north_m,east_m,down_m\n0,0,0,-3\n1,0,x,-3\n")
    p = _mission(tmp_path, seg)
    mission = load_mission(str(p))  # loads: the keys are right
    with pytest.raises(ConfigError) as exc:
        check_mission(mission, load_daemon_settings(), str(p))
    msg = str(exc.value)
    assert msg.startswith(f"{p}: segments[1]"), msg
    for n in needles:
        assert n in msg, (n, msg)


def test_offboard_run_refuses_a_bad_mission_with_exit_code_2_before_connecting(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _mission(tmp_path, "{kind: goto, position_enu_m: [500, 0, 3], speed_m_s: 3}")
    assert main(["run", "--connect", "udpin:127.0.0.1:1", "--mission", str(p), "--no-record"]) == 2
    err = capsys.readouterr().err
    assert f"{p}: segments[1] (goto)" in err and "geofence" in err


def test_a_hil_scenario_with_a_bad_inline_path_is_refused_at_load(tmp_path: Path) -> None:
    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "p.csv").write_text("t_s,north_m,east_m,down_m\n0,0,0,-3\n10,0,999,-3\n")
    s = tmp_path / "s.yaml"
    s.write_text("name: s\nmission: {name: m, segments: [{kind: trajectory, file: paths/p.csv, yaw: velocity}]}\n"
                 "criteria: {landed: {equals: true, why: x}}\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(s)
    assert f"{s}: mission: segments[0] (trajectory): {tmp_path / 'paths' / 'p.csv'}" in str(exc.value)


def test_new_kinds_survive_the_recordings_json() -> None:
    for name in EXAMPLES:
        m = load_mission(name)
        again = mission_from_json(mission_to_json(m), "test")
        assert again == m


def _fly(runner: MissionRunner, states: list[VehicleState], dt: float = 0.01, t0: float = 5.0) -> list[Reference]:
    return [runner.reference(t0 + k * dt, st) for k, st in enumerate(states)]


def test_the_runner_flies_each_planned_segment_from_the_previous_end_then_holds_the_last() -> None:
    a = Goto(kind="goto", speed_m_s=2.0, position_enu_m=(4.0, 0.0, 3.0))
    b = Waypoints(kind="waypoints", speed_m_s=2.0, points_enu_m=[(4.0, 3.0, 3.0), (1.0, 3.0, 4.0)])
    c = Circle(kind="circle", radius_m=2.0, speed_m_s=1.5, direction="clockwise", center_enu_m=(1.0, 5.0, 4.0),
               turns=0.5, yaw="velocity")
    runner = MissionRunner(Mission("m", [a, b, c]), limits=LIMITS)
    assert isinstance(runner, ReferenceSource)
    here = _state((0.0, 0.0, 3.0), yaw=0.4)  # where the take-off left it: the first segment starts there
    ticks: list[tuple[float, int, Reference]] = []
    starts: dict[int, float] = {}
    plans: dict[int, Trajectory] = {}
    t = 5.0
    while not runner.done and t < 200.0:
        i = runner.index
        ticks.append((t, i, runner.reference(t, here)))
        if i not in starts:
            starts[i] = t
            assert runner.trajectory is not None
            plans[i] = runner.trajectory
        t = round(t + 0.01, 9)
    assert runner.done and runner.error is None and sorted(plans) == [0, 1, 2]
    assert plans[0].start.pos_enu_m == here.pos_enu_m and plans[0].start.yaw_rad == 0.4
    for i in (1, 2):  # each starts, at rest, where the one before ended (position and heading)
        assert plans[i].start.pos_enu_m == pytest.approx(plans[i - 1].end.pos_enu_m, abs=1e-12)
        assert plans[i].start.yaw_rad == pytest.approx(plans[i - 1].end.yaw_rad, abs=1e-12)
    # The circle passes through the waypoints' end (1, 3, 4), so it starts there; its tangent heading there
    # (clockwise at −π/2: −π) is turned to on the spot first, from the held 0.4 rad, at the yaw limits.
    alone = Trajectory.circle(radius_m=2.0, speed_m_s=1.5, direction="clockwise", center_enu_m=(1.0, 5.0, 4.0),
                              turns=0.5, yaw="velocity", start_angle_enu_rad=-math.pi / 2, limits=LIMITS)
    turn = 1.875 * abs(math.remainder(-math.pi - 0.4, 2 * math.pi)) / LIMITS.max_yaw_rate_rad_s
    assert plans[2].duration_s == pytest.approx(turn + alone.duration_s, rel=1e-9)
    # Every tick's reference is its plan's at τ = t − (the segment's start); the tick that ends it, its end.
    for t, i, ref in ticks:
        tau = t - starts[i]
        assert ref == (plans[i].sample(tau) if tau < plans[i].duration_s else plans[i].end), (t, i)
    end = runner.reference(t + 50.0, _state((9.0, 9.0, 9.0)))
    assert end == plans[2].end and end.vel_enu_m_s == (0.0, 0.0, 0.0)
    texts = [text for _, text in runner.log]
    assert texts.count("segment 2 done") == 1 and texts[-1] == "segment 2 done"


def test_a_segment_that_cannot_be_flown_from_where_it_begins_is_not_flown() -> None:
    """A waypoints path from an unforeseen start that would leave the geofence: the runner holds and is done
    (with ``error`` set) rather than fly it or raise inside the control loop."""
    tight = dataclasses.replace(LIMITS, geofence_min_enu_m=(-1.0, -1.0, -1.0), geofence_max_enu_m=(6.0, 6.0, 10.0))
    seg = Waypoints(kind="waypoints", speed_m_s=3.0, points_enu_m=[(5.9, 0.0, 3.0), (5.9, 5.9, 3.0)])
    runner = MissionRunner(Mission("m", [seg]), limits=tight)
    ref = runner.reference(1.0, _state((-0.9, 5.9, 3.0)))  # the overshoot round the corner crosses x = 6
    assert runner.done and runner.error is not None and "geofence" in runner.error
    assert ref.pos_enu_m == (-0.9, 5.9, 3.0) and ref.vel_enu_m_s == (0.0, 0.0, 0.0)
    assert runner.reference(2.0, _state((0.0, 0.0, 0.0))) == ref


def test_a_trajectory_file_is_read_when_the_runner_is_built(tmp_path: Path) -> None:
    seg = TrajectoryFile(kind="trajectory", file=str(tmp_path / "missing.csv"), yaw="velocity")
    with pytest.raises(ValueError, match="not found"):
        MissionRunner(Mission("m", [seg]), limits=LIMITS)
    # …and a mission file's relative path is the mission file's folder's.
    m = build(Mission, {"name": "m", "segments": [{"kind": "trajectory", "file": "paths/ellipse.csv"}]}, Layers())
    assert m.segments[0].file == "paths/ellipse.csv"  # type: ignore[union-attr]
    loaded = load_mission("ellipse-csv").segments[1]
    assert isinstance(loaded, TrajectoryFile) and Path(loaded.file).is_file()


def test_hover_and_figure8_end_where_they_always_did() -> None:
    """The end held after a mission of the old kinds, as before the new ones (the runner's _next)."""
    m = load_mission("figure8")
    runner = MissionRunner(m)
    fig = m.segments[1]
    t, st = 0.0, _state((0.0, 0.0, 5.0))
    while not runner.done:
        runner.reference(t, st)
        t += 0.01
    end = runner.reference(t, st)
    hover = m.segments[2]
    assert isinstance(hover, Hover)
    assert end == Reference(pos_enu_m=hover.target_enu_m, yaw_rad=hover.yaw_rad)
    assert np.allclose(fig.reference(0.0).pos_enu_m, hover.target_enu_m)  # type: ignore[union-attr]


def test_reference_peaks_are_the_differences_of_the_recorded_reference() -> None:
    from offboard.metrics import reference_peaks

    t = np.arange(0.0, 4.0, 0.01)
    x = 0.5 * 1.5 * t ** 2  # 1.5 m/s² east: speed 1.5 t, at most 1.5 · 3.99
    z = 3.0 - 0.2 * t  # down at 0.2 m/s
    series = {"t_s": np.concatenate([t[:200], [t[199]], t[200:]]),  # one tick logged twice (a real link does)
              "target_x": np.concatenate([x[:200], [x[199]], x[200:]]), "target_y": np.zeros(len(t) + 1),
              "target_z": np.concatenate([z[:200], [z[199]], z[200:]])}
    p = reference_peaks(series, np.ones(len(t) + 1, dtype=bool))
    # The last row's one-sided difference is the speed half a tick earlier: 1.5 (t_end − 5 ms).
    assert p["reference_max_speed_xy_m_s"] == pytest.approx(1.5 * (t[-1] - 0.005), rel=1e-9)
    assert p["reference_max_acc_xy_m_s2"] == pytest.approx(1.5, rel=1e-9)  # exact for a parabola
    assert p["reference_max_speed_z_m_s"] == pytest.approx(0.2, rel=1e-9)
    assert p["reference_max_acc_z_m_s2"] == pytest.approx(0.0, abs=1e-9)
