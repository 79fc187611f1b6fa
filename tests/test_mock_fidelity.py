"""The fidelity check (sitl_mock.fidelity, ``sitl-mock fidelity``): its estimators against known
answers, then the mock against the real SITL recordings when ../shared/sitl is present."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sitl_mock.cli import main
from sitl_mock.fidelity import fit_rate_response, stream_rate_hz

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


@pytest.mark.skipif(not SITL.is_dir(), reason="../shared/sitl (real SITL recordings) not present")
def test_the_mock_matches_the_real_sitl_recordings(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["fidelity", "--recordings", str(SITL)])
    out = capsys.readouterr().out
    print(out)  # the table, for the log (pytest -s)
    rows = [line for line in out.splitlines() if line.startswith(("px4", "ardupilot", "spec"))]
    observables = {line.split()[1] for line in rows}
    assert {"hover_thrust", "rate_lag_roll_ms", "rate_lag_yaw_ms", "telemetry_ATTITUDE_hz",
            "telemetry_LINK_NODE_STATUS_hz", "telemetry_CURRENT_MODE_hz", "climb_2s_at_0.75_m", "mavsdk_turn_deg",
            "heartbeat_after_land_disarm", "est_position_std_m", "est_velocity_corr_time_s", "est_attitude_mean_deg",
            "messages_extra", "mode_sequence"} <= observables
    assert sum(1 for line in rows if line.split()[1] == "hover_thrust") == 4  # the four hover recordings
    assert code == 0, out  # every row within tolerance or a listed known deviation, none listed in error
    assert " NO" not in out and "FIXED" not in out
    assert main(["fidelity", "--recordings", str(SITL / "nowhere")]) == 2
