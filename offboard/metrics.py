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
from typing import TYPE_CHECKING, Any

import numpy as np

from offboard.control.config import CHANNELS as CH

if TYPE_CHECKING:  # the daemon uses these metrics too: it loads no paper simulator
    from offboard.simulate import SimResult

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


def nearest_rank(xs: list[float], q: float) -> float | None:
    """The *q* quantile (0..1) of *xs* as one of its own values (nearest rank); None if empty."""
    if not xs:
        return None
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))]


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def tilt_rad(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def paper_metrics(res: SimResult) -> dict[str, Any]:
    """The metrics of ``offboard paper`` (keys listed in docs/paper.md)."""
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
                   settle_tol_m: float = SETTLE_TOL_M, t_observer_s: float | None = None) -> dict[str, Any]:
    """Metrics of a flight flown by the daemon (keys as :func:`paper_metrics` where they apply).

    *series* are the daemon's per-tick rows (vehicle time ``t_s``, ENU). ``settle_time_s`` counts
    from the switch into offboard (*t_offboard_s*), to within *settle_tol_m* of the target; the RMS
    and the "final" values are taken over the last 10 s of the hover, ending at *hover_end_s*
    (default: the last ``flying`` row). The observer's error counts from 5 s after it started,
    *t_observer_s* (the law's start, later than the switch where it waited for the motors; default
    *t_offboard_s*).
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
    settle = settle_time(t[hover], err[hover], tol=settle_tol_m, t_from=t_offboard_s)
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
        after = flying & (t >= (t_offboard_s if t_observer_s is None else t_observer_s) + NDO_AFTER_S)
        out["ndo_max_abs_error_after_5s"] = [
            float(np.max(np.abs(d_true[c][after] - series[f"d_hat_{c}"][after]))) if c in d_true and after.any()
            else None for c in CH]
    return out


# -- mission, effort, estimate and link metrics (the HIL harness, ``offboard hil``) -------------------
#
# Definitions (all over the rows the law flew, ``flying`` = 1, unless said otherwise):
#
# * ``overshoot_m``: how far past the target the position went along the step direction (start of the
#   segment → target), max(0, max (p − target)·u); ``overshoot_pct`` relative to the step length
#   (None for steps under 0.25 m).
# * ``max_tracking_error_m`` / ``rms_tracking_error_m``: the position-error norm against the mission's
#   own reference r(t) (``target_*`` columns, before the prefilter) over a trajectory segment;
#   ``*_steady_*`` the same after the entry transient (the harness: half a lap of a figure-eight).
# * ``*_saturation_time_s``: simulated time with the thrust at its limit (the law's flag, or 0 / 1),
#   the tilt command limited, or any body-rate command within 0.1 % of its limit;
#   ``rate_saturation_fraction``: the share of the law's ticks with such a body-rate command (0..1).
# * ``thrust_effort_rms``: RMS of thrust_norm minus its mean (how much the thrust works);
#   ``rate_effort_rms_rad_s``: RMS of the body-rate command norm (the setpoint the daemon sent: the
#   same norm in FLU and FRD).
# * ``mean_offset_m`` (hover hold): the norm of the mean position-error vector over the hold window —
#   a steady offset; ``rms_about_mean_m``: the RMS of the error about that mean — the wander (how the
#   autopilots' own hold figures are quoted).
# * ``disturbance_estimate_rms_error``: per channel x, y, z, RMS of d_true − d̂ from 5 s after the law's
#   start (its observer's; the switch into offboard unless it waited for the motors: DaemonResult.law_start_s)
#   (d_true = the disturbance models injected into the mock; not drag, wind or model error).

RATE_SAT_FRACTION = 0.999
OVERSHOOT_MIN_STEP_M = 0.25


def _dt(t: np.ndarray) -> np.ndarray:
    """Per-row duration (the time to the next row; the last row gets the median step)."""
    if len(t) < 2:
        return np.zeros_like(t)
    d = np.diff(t)
    return np.append(d, np.median(d))


def overshoot(pos: np.ndarray, start: tuple[float, float, float] | np.ndarray,
              target: tuple[float, float, float] | np.ndarray) -> tuple[float, float | None]:
    """(overshoot in m, overshoot in % of the step) of positions *pos* (N×3) stepping *start* → *target*."""
    step = np.asarray(target, dtype=float) - np.asarray(start, dtype=float)
    length = float(np.linalg.norm(step))
    if length < 1e-6 or len(pos) == 0:
        return 0.0, None
    beyond = float(max(0.0, np.max((pos - np.asarray(target, dtype=float)) @ (step / length))))
    # A percentage of a step shorter than OVERSHOOT_MIN_STEP_M (a hover entered where the vehicle
    # already is) says nothing; the overshoot in metres still does.
    return beyond, (100.0 * beyond / length) if length >= OVERSHOOT_MIN_STEP_M else None


def _pos(series: dict[str, np.ndarray], mask: np.ndarray) -> np.ndarray:
    return np.column_stack([series["x_m"][mask], series["y_m"][mask], series["z_m"][mask]])


def hover_segment_metrics(series: dict[str, np.ndarray], target_enu_m: tuple[float, float, float],
                          yaw_rad: float, t_start_s: float, t_end_s: float,
                          t_reached_s: float | None = None, settle_tol_m: float = SETTLE_TOL_M) -> dict[str, Any]:
    """One hover segment [t_start_s, t_end_s]: settle time from its start (to within *settle_tol_m*), overshoot,
    RMS / max error, mean offset and RMS about it over the hold (from *t_reached_s*, when the mission accepted
    the point) but at most its last 10 s, final errors."""
    t = series["t_s"]
    seg = (t >= t_start_s - 1e-9) & (t <= t_end_s + 1e-9)
    if not seg.any():
        return {"kind": "hover", "flown": False}
    m = flight_metrics(series, target_enu_m, yaw_rad, t_start_s, hover_end_s=t_end_s)
    k0 = int(np.nonzero(seg)[0][0])
    start = (series["x_m"][k0], series["y_m"][k0], series["z_m"][k0])
    over_m, over_pct = overshoot(_pos(series, seg), start, target_enu_m)
    w0 = max(t_end_s - RMS_WINDOW_S, t_reached_s if t_reached_s is not None else -math.inf)
    last = seg & (t >= w0 - 1e-9)
    if not last.any():
        last = seg
    tx, ty, tz = target_enu_m
    err = np.sqrt((series["x_m"] - tx) ** 2 + (series["y_m"] - ty) ** 2 + (series["z_m"] - tz) ** 2)
    hold = offset_metrics(_pos(series, last) - np.asarray(target_enu_m, dtype=float))
    return {
        "kind": "hover", "flown": True, "t_start_s": float(t_start_s), "t_end_s": float(t_end_s),
        "target_enu_m": list(target_enu_m), "step_m": float(math.dist(start, target_enu_m)),
        "settle_tol_m": settle_tol_m,
        "settle_time_s": settle_time(t[seg], err[seg], tol=settle_tol_m, t_from=t_start_s),
        "overshoot_m": over_m, "overshoot_pct": over_pct,
        "hold_window_s": [float(w0), float(t_end_s)],
        "rms_position_error_m": rms(err[last]), "max_position_error_last_10s_m": float(np.max(err[last])),
        "mean_offset_m": hold["mean_offset_m"], "rms_about_mean_m": hold["rms_about_mean_m"],
        "final_position_error_m": m["final_position_error_m"], "final_yaw_error_rad": m["final_yaw_error_rad"],
    }


def offset_metrics(e_vec: np.ndarray) -> dict[str, float]:
    """Of position errors *e_vec* (N×3, m): ``rms_error_m`` (RMS of the norm), ``mean_offset_m`` (the norm of
    the mean error vector: a steady offset) and ``rms_about_mean_m`` (the wander about that mean)."""
    mean = np.mean(e_vec, axis=0)
    return {"rms_error_m": rms(np.linalg.norm(e_vec, axis=1)), "mean_offset_m": float(np.linalg.norm(mean)),
            "rms_about_mean_m": rms(np.linalg.norm(e_vec - mean, axis=1))}


def tracking_segment_metrics(series: dict[str, np.ndarray], t_start_s: float, t_end_s: float,
                             steady_after_s: float = 0.0) -> dict[str, Any]:
    """A trajectory segment: error against the mission's reference position (``target_*``), RMS and max over
    the whole segment, and ``*_steady_*`` from *steady_after_s* after its start (past the entry transient:
    a trajectory that starts at speed from a hover is a velocity step)."""
    t = series["t_s"]
    seg = (t >= t_start_s - 1e-9) & (t <= t_end_s + 1e-9)
    if not seg.any():
        return {"kind": "trajectory", "flown": False}
    steady = seg & (t >= t_start_s + steady_after_s - 1e-9)
    err = np.sqrt((series["x_m"] - series["target_x"]) ** 2 + (series["y_m"] - series["target_y"]) ** 2
                  + (series["z_m"] - series["target_z"]) ** 2)
    speed = np.sqrt(series["vx_m_s"] ** 2 + series["vy_m_s"] ** 2 + series["vz_m_s"] ** 2)[seg]
    out: dict[str, Any] = {
        "kind": "trajectory", "flown": True, "t_start_s": float(t_start_s), "t_end_s": float(t_end_s),
        "rms_tracking_error_m": rms(err[seg]), "max_tracking_error_m": float(np.max(err[seg])),
        "steady_after_s": steady_after_s,
        "rms_tracking_error_steady_m": rms(err[steady]) if steady.any() else None,
        "max_tracking_error_steady_m": float(np.max(err[steady])) if steady.any() else None,
        "max_speed_m_s": float(np.max(speed))}
    out.update(reference_peaks(series, seg))
    if "target_yaw" in series:
        yaw_err = np.remainder(series["yaw_rad"][seg] - series["target_yaw"][seg] + np.pi, 2 * np.pi) - np.pi
        out["rms_yaw_tracking_error_rad"] = rms(yaw_err)
    return out


def reference_peaks(series: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
    """The peak horizontal and vertical speed and acceleration of the reference position (``target_*``, the
    mission's r before the prefilter) over the rows in *mask*, by central differences of the recorded values
    in vehicle time: an estimate independent of the planner's own ṙ, r̈ (within O(dt²) of them on a smooth
    reference), to judge a flight by the limits its references kept."""
    keys = ("reference_max_speed_xy_m_s", "reference_max_speed_z_m_s", "reference_max_acc_xy_m_s2",
            "reference_max_acc_z_m_s2")
    t = series["t_s"][mask]
    r = np.column_stack([series[f"target_{c}"][mask] for c in "xyz"])
    # A real link may log two ticks at one vehicle time: difference only across increasing times.
    keep = np.concatenate([[True], np.diff(t) > 0.0]) if len(t) else np.zeros(0, dtype=bool)
    t, r = t[keep], r[keep]
    if len(t) < 5:
        return dict.fromkeys(keys)
    v = np.gradient(r, t, axis=0)
    # np.gradient is first-order one-sided at the window's ends (and twice so for a): leave the first and
    # last two rows out of the acceleration.
    a = np.gradient(v, t, axis=0)[2:-2]
    return dict(zip(keys, (float(np.max(np.hypot(v[:, 0], v[:, 1]))), float(np.max(np.abs(v[:, 2]))),
                           float(np.max(np.hypot(a[:, 0], a[:, 1]))), float(np.max(np.abs(a[:, 2]))))))


def effort_metrics(series: dict[str, np.ndarray], max_rates_rad_s: tuple[float, float, float],
                   window_s: tuple[float, float] | None = None) -> dict[str, Any]:
    """Saturation times and shares (thrust, tilt, body rates), thrust and body-rate effort over the flying
    rows (within *window_s* = (t0, t1) if given); {} when there are none."""
    t = series["t_s"]
    flying = series.get("flying", np.ones_like(t)) > 0.5
    if window_s is not None:
        flying = flying & (t >= window_s[0] - 1e-9) & (t <= window_s[1] + 1e-9)
    if not flying.any():
        return {}
    dt = _dt(t)[flying]
    thr = series["thrust_norm"][flying]
    thr_sat = (series["thrust_sat"][flying] > 0.5) | (thr <= 0.0) | (thr >= 1.0)
    rates = np.column_stack([series["p_rad_s"], series["q_rad_s"], series["r_rad_s"]])[flying]
    rate_sat = np.any(np.abs(rates) >= RATE_SAT_FRACTION * np.asarray(max_rates_rad_s), axis=1)
    return {
        "thrust_saturation_time_s": float(np.sum(dt[thr_sat])),
        "tilt_saturation_time_s": float(np.sum(dt[series["tilt_sat"][flying] > 0.5])),
        "rate_saturation_time_s": float(np.sum(dt[rate_sat])),
        "rate_saturation_fraction": float(np.mean(rate_sat)),
        "thrust_effort_rms": rms(thr - np.mean(thr)),
        "rate_effort_rms_rad_s": rms(np.linalg.norm(rates, axis=1)),
        "flying_time_s": float(np.sum(dt)),
    }


def disturbance_estimate_metrics(series: dict[str, np.ndarray], d_true: dict[str, np.ndarray],
                                 t_offboard_s: float) -> dict[str, Any]:
    """d_true − d̂ on x, y, z from *t_offboard_s* (the law's start) + 5 s: RMS per channel and the max over
    channels."""
    t = series["t_s"]
    flying = series.get("flying", np.ones_like(t)) > 0.5
    after = flying & (t >= t_offboard_s + NDO_AFTER_S)
    if not after.any():
        return {"disturbance_estimate_rms_error": None, "disturbance_estimate_max_error": None}
    per = [rms(d_true[c][after] - series[f"d_hat_{c}"][after]) for c in ("x", "y", "z")]
    mx = max(float(np.max(np.abs(d_true[c][after] - series[f"d_hat_{c}"][after]))) for c in ("x", "y", "z"))
    return {"disturbance_estimate_rms_error": per, "disturbance_estimate_max_error": mx}


def mode_metrics(modes: list[str], events: list[tuple[float, str]], failsafes: list[str]) -> dict[str, Any]:
    """Mode changes, the law's stop reason, the hand-over, failsafes (from the daemon's event log)."""
    stops = [e for _, e in events if e.startswith("law stopped: ")]
    hand = [e for _, e in events if e.startswith("hand-over to ")]
    return {
        "mode_change_count": max(len(modes) - 1, 0),
        "final_mode": modes[-1] if modes else None,
        "law_stop_reason": stops[0][len("law stopped: "):] if stops else None,
        "handover_mode": hand[-1].split()[2] if hand else None,
        "handover_confirmed": bool(hand) and hand[-1].endswith(" confirmed") and "NOT" not in hand[-1],
        "failsafe_count": len(failsafes),
        "failsafes": list(failsafes),
    }


#: The keys of :func:`event_response_metrics` (every one None when the window holds no data).
EVENT_RESPONSE_KEYS: tuple[str, ...] = ("event_t_s", "recovery_tol_m", "recovery_time_s", "peak_error_after_event_m",
                                        "peak_error_time_after_event_s", "rms_error_after_event_m")


def event_response_metrics(series: dict[str, np.ndarray], t_event_s: float, t_end_s: float,
                           tol_m: float = 0.02) -> dict[str, Any]:
    """The response to one event during a flight (a payload change, a gust) over [t_event_s, t_end_s].

    Error = ‖p − target‖ (ENU, m) against the mission's reference (``target_*`` columns).
    ``recovery_time_s``: time from the event after which the error stays below *tol_m* until
    *t_end_s* (None: it never does); ``peak_error_after_event_m`` and the time of the peak after the
    event; ``rms_error_after_event_m`` over the whole window.
    """
    t = series["t_s"]
    win = (t >= t_event_s - 1e-9) & (t <= t_end_s + 1e-9)
    if not win.any():
        return {**dict.fromkeys(EVENT_RESPONSE_KEYS), "event_t_s": float(t_event_s), "recovery_tol_m": tol_m}
    err = np.sqrt((series["x_m"] - series["target_x"]) ** 2 + (series["y_m"] - series["target_y"]) ** 2
                  + (series["z_m"] - series["target_z"]) ** 2)[win]
    k = int(np.argmax(err))
    return {"event_t_s": float(t_event_s), "recovery_tol_m": tol_m,
            "recovery_time_s": settle_time(t[win], err, tol_m, t_from=t_event_s),
            "peak_error_after_event_m": float(err[k]), "peak_error_time_after_event_s": float(t[win][k] - t_event_s),
            "rms_error_after_event_m": rms(err)}


#: The keys of :func:`disturbance_response_metrics` (every one None when the window holds no data).
DISTURBANCE_RESPONSE_KEYS: tuple[str, ...] = (
    "peak_error_m", "peak_time_s", "recovery_time_s", "recovery_tol_m", "steady_rms_m", "steady_offset_m",
    "steady_rms_about_mean_m", "rate_effort_rms_rad_s", "rate_saturation_fraction", "rms_before_m",
    "window_complete")


def disturbance_response_metrics(series: dict[str, np.ndarray], t_event_s: float, t_end_s: float, tol_m: float,
                                 peak_window_s: float, steady_window_s: tuple[float, float],
                                 max_rates_rad_s: tuple[float, float, float] | None) -> dict[str, Any]:
    """The response to a disturbance that starts at *t_event_s* during a hold that ends at *t_end_s* (the
    windows are cut there; ``window_complete`` says whether they were not). Error = ‖p − reference‖ (ENU, m,
    the ``target_*`` columns), by whatever the series hold (a URL target's estimate).

    * ``peak_error_m``, ``peak_time_s``: the largest error over [t, t + *peak_window_s*] and when, after t;
    * ``recovery_time_s``: from t, the time after which the error stays within *tol_m* (the target kind's
      settle band) until t + *steady_window_s*[1] (0: it never left; None: not back by then);
    * ``steady_rms_m``, ``steady_offset_m``, ``steady_rms_about_mean_m``: :func:`offset_metrics` over
      [t + *steady_window_s*[0], t + *steady_window_s*[1]];
    * ``rate_effort_rms_rad_s``, ``rate_saturation_fraction``: :func:`effort_metrics` over [t, t + window end]
      (None without body-rate commands in the series, or without *max_rates_rad_s*);
    * ``rms_before_m``: the RMS error over the 10 s before t (what the hold was before the disturbance).
    """
    out: dict[str, Any] = dict.fromkeys(DISTURBANCE_RESPONSE_KEYS)
    out["recovery_tol_m"] = tol_m
    t = series.get("t_s")
    if t is None or not len(t):
        return out
    s0, s1 = steady_window_s
    end = min(t_end_s, t_event_s + max(peak_window_s, s1))
    out["window_complete"] = bool(t_end_s >= t_event_s + max(peak_window_s, s1) - 1e-9)
    peak = event_response_metrics(series, t_event_s, min(end, t_event_s + peak_window_s), tol_m)
    out["peak_error_m"] = peak["peak_error_after_event_m"]
    out["peak_time_s"] = peak["peak_error_time_after_event_s"]
    out["recovery_time_s"] = event_response_metrics(series, t_event_s, end, tol_m)["recovery_time_s"]

    def errors(t0: float, t1: float) -> np.ndarray:
        w = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        return np.column_stack([series["x_m"][w] - series["target_x"][w], series["y_m"][w] - series["target_y"][w],
                                series["z_m"][w] - series["target_z"][w]])

    steady = errors(t_event_s + s0, min(end, t_event_s + s1))
    if len(steady):
        o = offset_metrics(steady)
        out.update(steady_rms_m=o["rms_error_m"], steady_offset_m=o["mean_offset_m"],
                   steady_rms_about_mean_m=o["rms_about_mean_m"])
    before = errors(t_event_s - RMS_WINDOW_S, t_event_s)
    if len(before):
        out["rms_before_m"] = offset_metrics(before)["rms_error_m"]
    if max_rates_rad_s is not None and "p_rad_s" in series:
        e = effort_metrics(series, max_rates_rad_s, (t_event_s, end))
        out["rate_effort_rms_rad_s"] = e.get("rate_effort_rms_rad_s")
        out["rate_saturation_fraction"] = e.get("rate_saturation_fraction")
    return out
