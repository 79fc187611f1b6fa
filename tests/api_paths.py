"""The four example paths of docs/trajectories.md (config/scenarios/paths/) flown through the Python API on the
mock, as their missions fly them: the take-off, the mission's first hover point (its heading, held 2 s once
within its 0.1 m acceptance), then the path planned from that point, then the land (shared by
tests/test_api_paths.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import offboard
from offboard.api.commands import LegResult
from offboard.conf import CONFIG_DIR
from offboard.daemon.config import DaemonSettings
from offboard.daemon.mission import Circle, Goto, Hover, TrajectoryFile, Waypoints
from offboard.daemon.outcome import DaemonResult
from offboard.hil.scenario import HilScenario, load_scenario
from offboard.trajectory import Trajectory

PATHS_DIR = CONFIG_DIR / "scenarios" / "paths"
NAMES = ("goto", "circle", "waypoints", "trajectory-file")


@dataclass
class ApiFlight:
    scenario: HilScenario
    leg: LegResult
    result: DaemonResult
    series: dict[str, np.ndarray]
    settings: DaemonSettings


def scenario(name: str) -> HilScenario:
    return load_scenario(PATHS_DIR / f"{name}.yaml")


async def fly_path(name: str, url: str = "mock:px4", **connect: Any) -> ApiFlight:
    sc = scenario(name)
    hover, seg = sc.mission.segments[0], sc.mission.segments[1]
    assert isinstance(hover, Hover)
    north, east, down = hover.position_ned_m or (0.0, 0.0, 0.0)
    async with offboard.connect(url, **connect) as vehicle:
        await vehicle.takeoff(altitude_m=-down)
        yaw_ned = hover.yaw_ned_rad if hover.yaw_ned_rad is not None else math.pi / 2 - hover.yaw_rad
        await vehicle.goto(north, east, down, yaw_deg=math.degrees(yaw_ned), speed_m_s=1.0)
        await vehicle.hold(hover.hold_s)
        lim = vehicle.limits
        if isinstance(seg, Goto):
            assert seg.position_ned_m is not None
            leg = await vehicle.goto(*seg.position_ned_m, speed_m_s=seg.speed_m_s, acc_m_s2=seg.acc_m_s2,
                                     yaw=seg.yaw)
        elif isinstance(seg, Circle):
            leg = await vehicle.follow(Trajectory.circle(
                radius_m=seg.radius_m, speed_m_s=seg.speed_m_s, center_ned_m=seg.center_ned_m,
                direction=seg.direction, turns=seg.turns, start=vehicle.reference, yaw=seg.yaw, limits=lim))
        elif isinstance(seg, Waypoints):
            leg = await vehicle.follow(Trajectory.waypoints(vehicle.reference, points_ned_m=seg.points_ned_m,
                                                            speed_m_s=seg.speed_m_s, acc_m_s2=seg.acc_m_s2,
                                                            yaw=seg.yaw, limits=lim))
        else:
            assert isinstance(seg, TrajectoryFile)
            leg = await vehicle.follow(Trajectory.from_csv(seg.file, start=vehicle.reference, yaw=seg.yaw,
                                                           limits=lim))
        result = await vehicle.land()
    series = {k: np.asarray(v, dtype=float) for k, v in result.record.rows.items()}
    return ApiFlight(sc, leg, result, series, vehicle.settings)
