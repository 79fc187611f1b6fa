"""Flight metrics computed from recorded time series (one module for every runner).

All inputs are numpy arrays sampled at the recording times ``t_s``. Definitions:

* ``settle_time_s``: the first time after which the position-error norm stays below the tolerance
  (0.05 m) until the end; None if it never does, or if the run diverged.
* ``rms_position_error_m``: RMS of the error norm over the last ``window_s`` (10 s).
* ``u1_mean_last_period_n``: mean thrust over the last disturbance period 4π s (ω = 0.5 rad/s).
* ``max_tilt_rad``: max of arccos(cos φ cos θ), the angle between body z and world z.
* ``ndo_max_abs_error_after_5s``: per channel max |d − d̂| for t ≥ 5 s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from offboard.simulate import CH, SimResult

SETTLE_TOL_M = 0.05
RMS_WINDOW_S = 10.0
DIST_PERIOD_S = 4.0 * math.pi
NDO_AFTER_S = 5.0


def settle_time(t: np.ndarray, err: np.ndarray, tol: float = SETTLE_TOL_M,
                t_from: float | None = None) -> float | None:
    """First time (relative to *t_from* if given) after which |err| < tol holds to the end."""
    if len(t) == 0:
        return None
    outside = np.nonzero(~(err < tol))[0]
    if len(outside) == 0:
        k = 0
    elif outside[-1] + 1 >= len(t):
        return None
    else:
        k = outside[-1] + 1
    t0 = t[0] if t_from is None else t_from
    return float(max(t[k] - t0, 0.0))


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def tilt_rad(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def paper_metrics(res: SimResult) -> dict[str, Any]:
    """The metrics of ``offboard paper`` (keys listed in the README)."""
    s, t = res.series, res.t
    sc = res.scenario
    tx, ty, tz = sc.target.position_m
    err = np.sqrt((s["x_m"] - tx) ** 2 + (s["y_m"] - ty) ** 2 + (s["z_m"] - tz) ** 2)
    yaw_err = np.remainder(s["yaw_rad"] - sc.target.yaw_rad + np.pi, 2 * np.pi) - np.pi
    end = t[-1] if len(t) else 0.0
    last = t >= end - RMS_WINDOW_S
    period = t >= end - DIST_PERIOD_S
    after = t >= NDO_AFTER_S

    def fin(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    ndo_err = [fin(float(np.max(np.abs(s[f"d_{c}"][after] - s[f"d_hat_{c}"][after])))) if after.any() else None
               for c in CH]
    return {
        "scenario": sc.name,
        "variant": sc.controller.variant,
        "diverged": res.diverged,
        "diverged_reason": res.diverged_reason or None,
        "settle_time_s": None if res.diverged else settle_time(t, err),
        "final_position_error_m": fin(float(err[-1])),
        "rms_position_error_m": fin(rms(err[last])),
        "max_position_error_last_10s_m": fin(float(np.max(err[last]))),
        "final_yaw_error_rad": fin(float(yaw_err[-1])),
        "u1_mean_last_period_n": fin(float(np.mean(s["u1_n"][period]))),
        "u1_min_n": fin(float(np.min(s["u1_n"]))),
        "u1_max_n": fin(float(np.max(s["u1_n"]))),
        "max_tilt_rad": fin(float(np.max(tilt_rad(s["roll_rad"], s["pitch_rad"])))),
        "ndo_max_abs_error_after_5s": ndo_err,
        "delta_hat_final": [fin(float(s[f"delta_hat_{c}"][-1])) for c in CH],
        "delta_hat_max": [fin(float(np.max(s[f"delta_hat_{c}"]))) for c in CH],
        "saturated_fraction": {
            "thrust": fin(float(np.mean(s["thrust_sat"]))),
            "tilt": fin(float(np.mean(s["tilt_sat"]))),
            "attitude": fin(float(np.mean(s["att_sat"]))),
        },
        "sim_time_s": float(end),
        "wall_time_s": res.wall_time_s,
    }
