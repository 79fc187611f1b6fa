"""The paper's Section 4 scenario on the paper's plant (30 s at 1 kHz), per variant.

Reference numbers: the issue's acceptance bounds, the observer floor ω/√(ω² + a²) = 0.0499 for
d = cos(0.5 t), a = 10 (analytic), and m·g = 19.62 N for the mean thrust over one period of d.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.metrics import paper_metrics, tilt_rad
from offboard.scenario import load_scenario
from offboard.simulate import simulate

M_G = 2.0 * 9.81
FLOOR = 0.5 / math.sqrt(0.5**2 + 10.0**2)


def _assert_robust_hover(m: dict, settle_s: float = 8.0, rms_m: float = 0.005) -> None:
    assert not m["diverged"]
    assert m["settle_time_s"] is not None and m["settle_time_s"] <= settle_s
    assert m["rms_position_error_m"] <= rms_m
    assert abs(m["final_yaw_error_rad"]) <= 0.005
    assert 0.0 <= m["u1_min_n"] and m["u1_max_n"] <= 4 * M_G
    assert m["max_tilt_rad"] <= math.radians(35)
    assert all(d is not None and d < 100 for d in m["delta_hat_max"])


def test_robust_meets_the_paper_scenario_targets(paper_runs) -> None:
    res, m = paper_runs("robust")
    _assert_robust_hover(m)
    assert abs(m["u1_mean_last_period_n"] - M_G) <= 0.3
    ndo = m["ndo_max_abs_error_after_5s"]
    for err in ndo[:3]:
        assert err <= 0.06
        assert err >= FLOOR * 0.95  # the observer cannot beat its own lag floor: a check that can fail
    for err in ndo[3:]:
        assert err <= 0.1
    assert all(0.0 <= d <= res.scenario.controller.adaptation.delta_max for d in m["delta_hat_max"])


@pytest.mark.parametrize("sets", [
    ("plant.mass_kg=2.5",),
    ("plant.ixx_kg_m2=0.0079482", "plant.iyy_kg_m2=0.0079482", "plant.izz_kg_m2=0.015899"),
    ("plant.mass_kg=2.5", "plant.ixx_kg_m2=0.0079482", "plant.iyy_kg_m2=0.0079482",
     "plant.izz_kg_m2=0.015899"),
    ("plant.mass_kg=1.6",),
], ids=["mass+25%", "inertia+30%", "both", "mass-20%"])
def test_robust_under_model_mismatch(paper_runs, sets) -> None:
    _, m = paper_runs("robust", *sets)
    _assert_robust_hover(m)


@pytest.mark.parametrize("disturbance,settle_s", [
    ("[{kind: constant, channels: [x, y, z], value: 2.0}]", 12.0),
    ("[{kind: step, channels: [x], value: 1.5, t_s: 12.0}, {kind: constant, channels: [roll, pitch, yaw], value: 0.8}]",
     20.0),
    ("[{kind: gust, channels: [x, y], value: 3.0, t_s: 10.0, duration_s: 2.0},"
     " {kind: noise, channels: [all], sigma: 0.3, seed: 7}]", 15.0),
    ("[{kind: sinusoid, channels: [all], amplitude: 1.5, omega_rad_s: 1.0, phase_rad: 0.5}]", 8.0),
], ids=["constant", "step+attitude-bias", "gust+noise", "faster-sinusoid"])
def test_robust_under_other_disturbances(paper_runs, disturbance, settle_s) -> None:
    _, m = paper_runs("robust", f"disturbance={disturbance}")
    # Settling is counted to the last 5 cm excursion: a mid-flight gust or step restarts it.
    _assert_robust_hover(m, settle_s=settle_s, rms_m=0.01)


def test_observer_is_what_makes_the_difference(paper_runs) -> None:
    """robust NDO-SBC vs sbc (no observer) vs PX4-style PID on the paper scenario (RMS, last 10 s)."""
    robust = paper_runs("robust")[1]["rms_position_error_m"]
    sbc = paper_runs("sbc")[1]["rms_position_error_m"]
    pid = paper_runs("pid")[1]["rms_position_error_m"]
    print(f"\nRMS hover error: robust {robust * 1e3:.2f} mm, sbc {sbc * 1e3:.2f} mm, pid {pid * 1e3:.1f} mm")
    assert robust * 3 <= sbc
    assert robust * 3 <= pid
    assert sbc < pid


def test_paper_variant_documented_behaviour(paper_runs) -> None:
    """The paper's exact law (sign, unbounded δ̂, no limits): see docs/paper.md, "The `paper` variant"."""
    res, m = paper_runs("paper")
    s, t = res.series, res.t
    # δ̂ never decreases under δ̂̇ = γ|s| and s chatters around 0, so δ̂ keeps growing: in the
    # hundreds or thousands on x, y by 30 s and still rising over the last 10 s.
    i20 = int(np.searchsorted(t, 20.0))
    for c in ("x", "y"):
        assert s[f"delta_hat_{c}"][-1] > 500
        assert s[f"delta_hat_{c}"][-1] > s[f"delta_hat_{c}"][i20] + 20
    # The ideal plant accepts any input: thrust goes negative and far beyond 4 m g, tilt chatters
    # past 60°, and the position never settles to 5 cm within 30 s, though it stays bounded.
    assert m["u1_min_n"] < -1000 and m["u1_max_n"] > 1000
    assert m["max_tilt_rad"] > math.radians(60)
    late_tilt = tilt_rad(s["roll_rad"], s["pitch_rad"])[t > 20]
    assert np.max(late_tilt) > math.radians(45)
    assert m["settle_time_s"] is None
    assert not m["diverged"] and m["final_position_error_m"] < 0.5


def test_control_rate_250_hz_on_the_paper_plant() -> None:
    res = simulate(load_scenario(sets=["sim.control_dt_s=0.004"]))
    m = paper_metrics(res)
    _assert_robust_hover(m)
