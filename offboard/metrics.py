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


def flight_metrics(series: dict[str, np.ndarray], target_enu_m: tuple[float, float, float], target_yaw_rad: float,
                   t_offboard_s: float, hover_end_s: float | None = None,
                   d_true: dict[str, np.ndarray] | None = None, max_tilt_limit_rad: float | None = None,
                   ) -> dict[str, Any]:
    """Metrics of a flight flown by the daemon (keys as :func:`paper_metrics` where they apply).

    *series* are the daemon's per-tick rows (vehicle time ``t_s``, ENU). ``settle_time_s`` counts
    from the switch into offboard (*t_offboard_s*); the RMS and the "final" values are taken over
    the last 10 s of the hover, ending at *hover_end_s* (default: the last ``flying`` row).
    """
    t = series["t_s"]
    flying = series.get("flying", np.ones_like(t)) > 0.5
    if not flying.any():
        return {"flown": False}
    end = float(hover_end_s if hover_end_s is not None else t[flying][-1])
    hover = flying & (t <= end + 1e-9)
    tx, ty, tz = target_enu_m
    err = np.sqrt((series["x_m"] - tx) ** 2 + (series["y_m"] - ty) ** 2 + (series["z_m"] - tz) ** 2)
    yaw_err = np.remainder(series["yaw_rad"] - target_yaw_rad + np.pi, 2 * np.pi) - np.pi
    last = hover & (t >= end - RMS_WINDOW_S)
    period = hover & (t >= end - DIST_PERIOD_S)
    idx_end = int(np.nonzero(hover)[0][-1])
    tilt = tilt_rad(series["roll_rad"], series["pitch_rad"])
    settle = settle_time(t[hover], err[hover], t_from=t_offboard_s)
    out: dict[str, Any] = {
        "flown": True,
        "settle_time_s": settle,
        "final_position_error_m": float(err[idx_end]),
        "rms_position_error_m": rms(err[last]),
        "max_position_error_last_10s_m": float(np.max(err[last])),
        "final_yaw_error_rad": float(yaw_err[idx_end]),
        "rms_yaw_error_rad": rms(yaw_err[last]),
        "u1_mean_last_period_n": float(np.mean(series["u1_n"][period])),
        "u1_min_n": float(np.min(series["u1_n"][flying])),
        "u1_max_n": float(np.max(series["u1_n"][flying])),
        "thrust_norm_min": float(np.min(series["thrust_norm"][flying])),
        "thrust_norm_max": float(np.max(series["thrust_norm"][flying])),
        "max_tilt_rad": float(np.max(tilt[flying])),
        "max_commanded_tilt_rad": float(np.max(tilt_rad(series["roll_des_rad"], series["pitch_des_rad"])[flying])),
        "delta_hat_final": [float(series[f"delta_hat_{c}"][idx_end]) for c in CH],
        "hover_window_s": [float(end - RMS_WINDOW_S), end],
    }
    if max_tilt_limit_rad is not None:
        out["max_tilt_limit_rad"] = max_tilt_limit_rad
    if d_true is not None:
        after = flying & (t >= t_offboard_s + NDO_AFTER_S)
        out["ndo_max_abs_error_after_5s"] = [
            float(np.max(np.abs(d_true[c][after] - series[f"d_hat_{c}"][after]))) if c in d_true and after.any()
            else None for c in CH]
    return out
