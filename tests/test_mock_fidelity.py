"""The fidelity check (sitl_mock.fidelity, ``sitl-mock fidelity``): its estimators against known
answers, then the mock against the real SITL recordings when ../shared/sitl is present."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main as offboard_main
from offboard.fidelity import TOLERANCES, Tolerance
from sitl_mock.cli import main
from sitl_mock.fidelity import fit_rate_response, replay_error, stream_rate_hz

SITL = Path(__file__).resolve().parents[1] / ".." / "shared" / "sitl"


def test_rate_fit_recovers_a_known_first_order_plus_delay_response() -> None:
    # Given w' = (w_sp(t − 30 ms) − w) / 80 ms, simulated exactly at 1 kHz from a random step setpoint.
    rng = np.random.default_rng(1)
    t_sp = np.arange(0.0, 20.0, 0.05)
    w_sp = rng.normal(0.0, 0.5, len(t_sp))
    t = np.arange(0.0, 20.0, 0.001)
    held = w_sp[np.clip(np.searchsorted(t_sp, t - 0.030, side="right") - 1, 0, None)]
    w = np.zeros_like(t)
    a = math.exp(-0.001 / 0.080)
    for k in range(1, len(t)):
        w[k] = a * w[k - 1] + (1 - a) * held[k - 1]
    fit = fit_rate_response(t[::10], w[::10], t_sp, w_sp, 1.0, 19.0)
    assert fit.delay_s + fit.tau_s == pytest.approx(0.110, abs=0.012)  # the lag, to about a grid step
    assert fit.gain == pytest.approx(1.0, abs=0.05) and fit.r2 > 0.99


def test_stream_rate_from_intervals_is_not_biased_by_the_window() -> None:
    times = list(np.arange(0.3, 30.0, 3.0))  # every 3 s
    assert stream_rate_hz(times, 0.0, 16.0) == pytest.approx(1 / 3)
    assert stream_rate_hz(times, 0.0, 2.0) == 0.0  # one frame: no interval


def test_replay_error_of_two_equal_sinusoids_is_twice_the_sine_of_half_their_phase_difference() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    real = np.sin(2 * np.pi * 2.0 * t)
    for phase_deg in (0.0, 5.0, 11.5, 30.0):
        mock = np.sin(2 * np.pi * 2.0 * t - np.radians(phase_deg))
        assert replay_error(t, real, t, mock, 0.0, 10.0) == pytest.approx(2 * math.sin(np.radians(phase_deg) / 2),
                                                                          abs=1e-3)
    assert replay_error(t, real, t, 1.2 * real, 0.0, 10.0) == pytest.approx(0.2)  # a gain error of 20 %


def test_closed_loop_tolerances() -> None:
    assert Tolerance(rel=0.3, abs_=2.0).within(1.4, 3.3) and not Tolerance(rel=0.3, abs_=2.0).within(1.4, 3.5)
    assert Tolerance(rel=0.3, abs_=2.0).within(19.9, 25.8) and not Tolerance(rel=0.3, abs_=2.0).within(19.9, 26.0)
    assert Tolerance(ratio=2.0).within(225.0, 449.0) and not Tolerance(ratio=2.0).within(225.0, 451.0)
    assert Tolerance(ratio=2.0).within(225.0, 113.0) and not Tolerance(ratio=2.0).within(225.0, 112.0)
    assert not Tolerance(ratio=2.0).within(225.0, math.nan) and not Tolerance(rel=0.3).within(1.0, math.nan)
    # The mock before this fix (docs/mock-fidelity.md): 3880 mm, 4.5 rad/s, 62 % of the ticks at the limit.
    assert not TOLERANCES[("ardupilot", "cl_hover_rms_mm")].within(19.9, 3880.0)
    assert not TOLERANCES[("ardupilot", "cl_rate_effort_rad_s")].within(0.0276, 4.5)
    assert not TOLERANCES[("ardupilot", "cl_rate_limit_pct")].within(0.0, 62.5)


def test_missing_recordings_are_an_error_of_both_commands() -> None:
    assert main(["fidelity", "--recordings", str(SITL / "nowhere")]) == 2
    assert offboard_main(["fidelity", "--recordings", str(SITL / "nowhere")]) == 2


@pytest.mark.skipif(not SITL.is_dir(), reason="../shared/sitl (real SITL recordings) not present")
def test_the_mock_matches_the_real_sitl_recordings_open_and_closed_loop(capsys: pytest.CaptureFixture[str]) -> None:
    """``offboard fidelity``: sitl-mock fidelity's rows (the same evaluate()) plus the closed loop."""
    code = offboard_main(["fidelity", "--recordings", str(SITL)])
    out = capsys.readouterr().out
    print(out)  # the table, for the log (pytest -s)
    rows = [line for line in out.splitlines() if line.startswith(("px4", "ardupilot", "spec"))]
    observables = {line.split()[1] for line in rows}
    assert {"hover_thrust", "rate_lag_roll_ms", "rate_lag_yaw_ms", "rate_replay_error_roll", "rate_replay_error_yaw",
            "telemetry_ATTITUDE_hz", "telemetry_LINK_NODE_STATUS_hz", "telemetry_CURRENT_MODE_hz",
            "climb_2s_at_0.75_m", "mavsdk_turn_deg", "heartbeat_after_land_disarm", "est_position_std_m",
            "est_velocity_corr_time_s", "est_attitude_mean_deg", "messages_extra", "mode_sequence",
            "cl_hover_rms_mm", "cl_hover_offset_mm", "cl_track_rms_mm", "cl_rate_effort_rad_s",
            "cl_rate_limit_pct"} <= observables
    assert sum(1 for line in rows if line.split()[1] == "hover_thrust") == 4  # the four hover recordings
    assert sum(1 for line in rows if line.split()[1] == "cl_rate_effort_rad_s") == 8  # every recording, flown
    ap_hover = [line for line in rows if line.startswith("ardupilot-takeoff-hover-robust ")]
    assert all(line.split()[-1] == "yes" for line in ap_hover), ap_hover  # the flight the fix is about
    assert code == 0, out  # every row within tolerance or a listed known deviation, none listed in error
    assert " NO" not in out and "FIXED" not in out
