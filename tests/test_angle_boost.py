"""ArduCopter's angle boost undone: GUIDED multiplies a thrust setpoint by 1/(cos φ cos θ)
(``AC_AttitudeControl_Multi::get_throttle_boosted``), so the daemon sends thrust × cos φ cos θ.

References: the cosines of known poses, and the mock's own boost (computed from the quaternion,
independently of the Euler angles the daemon uses), whose product with ours must be 1.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import pytest

from offboard import frames
from offboard.daemon.setpoint import angle_boost_scale, rate_setpoint
from offboard.demo import run_demo


@pytest.mark.parametrize(("roll", "pitch", "expected"), [
    (0.0, 0.0, 1.0),
    (math.radians(60), 0.0, 0.5),
    (0.0, math.radians(-60), 0.5),
    (math.radians(30), math.radians(30), 0.75),
    (math.radians(89), 0.0, 0.1),            # ArduCopter holds the boost at 10 (cos tilt clamped at 0.1)
    (math.radians(180), 0.0, 0.1),           # inverted: never a negative or zero scale
])
def test_scale_of_known_poses(roll: float, pitch: float, expected: float) -> None:
    assert angle_boost_scale((roll, pitch, 1.234)) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("euler", [(0.3, -0.2, 0.0), (-0.45, 0.1, 2.5), (0.05, 0.5, -1.0)])
def test_scale_cancels_the_boost_the_mock_applies(euler: tuple[float, float, float]) -> None:
    # sitl_mock/ardupilot.py: cos tilt = 1 - 2 (qx² + qy²) of the body-to-NED quaternion.
    _, qx, qy, _ = frames.quat_from_euler(*euler)
    cos_tilt_mock = 1.0 - 2.0 * (qx * qx + qy * qy)
    assert angle_boost_scale(euler) * (1.0 / cos_tilt_mock) == pytest.approx(1.0, abs=1e-12)


def test_setpoint_thrust_is_scaled_and_rates_are_not() -> None:
    out: Any = SimpleNamespace(thrust_norm=0.6, body_rates_flu_rad_s=(0.1, 0.2, -0.3))  # what rate_setpoint reads
    plain = rate_setpoint(out, (3.0, 3.0, 3.0))
    scaled = rate_setpoint(out, (3.0, 3.0, 3.0), (math.radians(60), 0.0, 0.3))  # cos 60° = 0.5
    assert scaled.thrust_norm == pytest.approx(0.3)
    assert scaled.body_rates_frd_rad_s == plain.body_rates_frd_rad_s


async def test_ardupilot_flight_replays_bit_for_bit_with_the_boost_undone(tmp_path) -> None:
    from offboard.replay.mcap_replay import replay_recording

    path = tmp_path / "ap.mcap"
    run = await run_demo("ardupilot", sets=["mission=hover-3m"], record=path)
    assert run.metrics["ok"], run.metrics["reason"]
    same = replay_recording(path)
    assert same["compared_setpoints"] > 500 and same["state_mismatches"] == 0
    assert same["max_abs_setpoint_diff"] == 0.0
    # The recorded thrust was the scaled one: replayed without the scaling, the thrust differs.
    unscaled = replay_recording(path, sets=["daemon.ardupilot_angle_boost=false"])
    assert unscaled["max_abs_setpoint_diff"] > 1e-4
