"""The mission runner (offboard/daemon/mission.py): segment sequence, its log, and the end hold."""

from __future__ import annotations

import math

from offboard.control.types import VehicleState
from offboard.daemon.mission import Figure8, Hover, Mission, MissionRunner
from offboard.trajectory import ReferenceSource


def _at(pos: tuple[float, float, float]) -> VehicleState:
    return VehicleState(pos_enu_m=pos, vel_enu_m_s=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, 0.0),
                        euler_rate_rad_s=(0.0, 0.0, 0.0))


def _hover(enu: tuple[float, float, float], hold_s: float) -> Hover:
    return Hover(kind="hover", hold_s=hold_s, position_enu_m=enu, yaw_enu_rad=0.0, acceptance_m=0.1)


def test_two_hovers_log_each_start_arrival_and_end_once_then_hold_the_last_point() -> None:
    r = MissionRunner(Mission("m", [_hover((0.0, 0.0, 1.0), 1.0), _hover((2.0, 0.0, 1.0), 0.5)]))
    assert isinstance(r, ReferenceSource)
    at = [(0.0, 0.0, 1.0)] * 11 + [(2.0, 0.0, 1.0)] * 30  # at the first point, then at the second
    refs = [r.reference(k * 0.1, _at(p)) for k, p in enumerate(at)]
    assert [text for _, text in r.log] == ["segment 0 (hover) started", "segment 0 reached (0.000 m)",
                                           "segment 0 done", "segment 1 (hover) started",
                                           "segment 1 reached (0.000 m)", "segment 1 done"]
    assert r.done and refs[-1].pos_enu_m == (2.0, 0.0, 1.0) and refs[-1].vel_enu_m_s == (0.0, 0.0, 0.0)
    n = len(r.log)
    for k in range(100):  # the hand-over keeps asking: the same held point, nothing more logged
        assert r.reference(10.0 + k, _at((5.0, 5.0, 5.0))).pos_enu_m == (2.0, 0.0, 1.0)
    assert len(r.log) == n


def test_a_finished_trajectory_holds_its_end_point_at_rest() -> None:
    seg = Figure8(kind="figure8", amplitude_m=2.0, period_s=4.0, cycles=1.25, center_enu_m=(0.0, 0.0, 3.0),
                  yaw_enu_rad=0.0)
    r = MissionRunner(Mission("f8", [seg]))
    end = seg.reference(5.0)
    assert math.hypot(*end.vel_enu_m_s) > 1.0  # the trajectory ends moving (a quarter lap in)
    for k in range(60):
        ref = r.reference(k * 0.1, _at((0.0, 0.0, 3.0)))
    assert r.done
    for t in (6.0, 7.3, 40.0):  # not started over, not moving
        ref = r.reference(t, _at((0.0, 0.0, 3.0)))
        assert ref.pos_enu_m == end.pos_enu_m and ref.vel_enu_m_s == (0.0, 0.0, 0.0)
        assert ref.acc_enu_m_s2 == (0.0, 0.0, 0.0)
    assert [text for _, text in r.log] == ["segment 0 (figure8) started", "segment 0 done"]
