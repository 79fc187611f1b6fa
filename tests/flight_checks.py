"""Shared checks of a flown trajectory, from a flight's per-tick series (the daemon's record, or a recording's):
the reference flown is the plan, the plan keeps the limits, the law commanded nothing outside its own."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from offboard.trajectory import Limits, Trajectory


def assert_flew_the_plan(s: dict[str, np.ndarray], plan: Trajectory, t_start_s: float,
                         t_end_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference of every tick in [t_start_s, t_end_s] is *plan* at that time (to 1e-9), flown to its end;
    (the window's mask, the flown reference positions 3 × n)."""
    t = s["t_s"]
    win = (t >= t_start_s - 1e-9) & (t <= t_end_s + 1e-9)
    tau = t[win] - t_start_s
    assert tau[-1] == pytest.approx(plan.duration_s, abs=0.011)  # flown to its end (one 10 ms tick)
    planned = plan.samples(tau)
    flown = np.array([s["target_x"][win], s["target_y"][win], s["target_z"][win]])
    assert np.max(np.abs(flown - planned.pos_enu_m)) < 1e-9  # the very plan, tick by tick
    assert np.max(np.abs(s["target_yaw"][win] - planned.yaw_rad)) < 1e-9
    return win, flown


def assert_plan_within(plan: Trajectory, limits: Limits) -> None:
    p = plan.peaks
    assert p.speed_xy_m_s <= limits.max_speed_xy_m_s and p.acc_xy_m_s2 <= limits.acc_xy_m_s2 * (1 + 1e-6)
    assert p.speed_up_m_s <= limits.max_speed_up_m_s and p.speed_down_m_s <= limits.max_speed_down_m_s
    assert p.yaw_rate_rad_s <= limits.max_yaw_rate_rad_s * (1 + 1e-6) and p.tilt_ratio <= 1.0


def assert_commands_within(s: dict[str, np.ndarray], lim: Any) -> None:
    """Nothing outside the law's limits (*lim*: ``controller.limits``) commanded while flying: the tilt
    (roll/pitch desired) and the body-rate setpoints."""
    flying = s["flying"] > 0.5
    tilt = np.arccos(np.cos(s["roll_des_rad"][flying]) * np.cos(s["pitch_des_rad"][flying]))
    assert np.max(tilt) <= lim.max_tilt_rad + 1e-9
    for col, mx in (("p_rad_s", lim.max_roll_rate_rad_s), ("q_rad_s", lim.max_pitch_rate_rad_s),
                    ("r_rad_s", lim.max_yaw_rate_rad_s)):
        assert np.max(np.abs(s[col][flying])) <= mx + 1e-9
