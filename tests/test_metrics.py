"""Flight metrics against analytic signals."""

from __future__ import annotations

import math

import numpy as np

from offboard.metrics import event_response_metrics


def _series(t: np.ndarray, x: np.ndarray) -> dict[str, np.ndarray]:
    z = np.zeros_like(t)
    return {"t_s": t, "x_m": x, "y_m": z + 1.0, "z_m": z + 3.0, "target_x": z, "target_y": z + 1.0,
            "target_z": z + 3.0}


def test_event_response_of_an_exponential_decay() -> None:
    """error = a·exp(−(t − te)/τ) after te: recovery below tol at τ·ln(a/tol), peak a at te,
    RMS a·sqrt(τ/(2T)·(1 − exp(−2T/τ))) over the window of length T."""
    a, tau, te, t_end, tol = 0.06, 0.5, 20.0, 30.0, 0.02
    t = np.arange(0.0, 40.0, 1e-3)
    x = np.where(t >= te, a * np.exp(-(t - te) / tau), 0.0)
    m = event_response_metrics(_series(t, x), te, t_end, tol_m=tol)
    assert abs(m["recovery_time_s"] - tau * math.log(a / tol)) <= 1.5e-3
    assert m["peak_error_after_event_m"] == a and m["peak_error_time_after_event_s"] < 1e-3
    T = t_end - te
    expected = a * math.sqrt(tau / (2 * T) * (1 - math.exp(-2 * T / tau)))
    assert abs(m["rms_error_after_event_m"] / expected - 1) < 0.01


def test_event_response_that_never_recovers_or_has_no_data() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    m = event_response_metrics(_series(t, 0.1 + 0 * t), 5.0, 10.0, tol_m=0.02)
    assert m["recovery_time_s"] is None and abs(m["peak_error_after_event_m"] - 0.1) < 1e-12
    empty = event_response_metrics(_series(t, 0 * t), 50.0, 60.0)
    assert empty["recovery_time_s"] is None and empty["rms_error_after_event_m"] is None


def test_payload_response_uses_the_segment_the_change_falls_in() -> None:
    from offboard.hil.runner import payload_response

    t = np.arange(0.0, 40.0, 1e-3)
    x = np.where(t >= 20.0, 0.06 * np.exp(-(t - 20.0) / 0.5), 0.0)
    m = {"segments": [{"flown": True, "t_start_s": 0.0, "t_end_s": 15.0},
                      {"flown": True, "t_start_s": 15.0, "t_end_s": 30.0}, {"flown": False}]}
    r = payload_response(m, _series(t, x), [20.0])
    assert r["payload_event_t_s"] == 20.0 and abs(r["payload_recovery_time_s"] - 0.5 * math.log(3)) <= 1.5e-3
    none = payload_response(m, _series(t, x), [])
    assert set(none) == set(r) and all(v is None for v in none.values())
    assert payload_response(m, _series(t, x), [35.0])["payload_recovery_time_s"] is None  # after every segment
