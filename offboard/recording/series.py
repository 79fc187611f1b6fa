"""A recording (or replay output) as the time series of :data:`offboard.simulate.COLUMNS`.

One row per controller step (``/control/signals``), with the vehicle state last recorded before
it (the recorder writes the state of a step just before its signals); a flight of the autopilot's
own position control has no law signals: one row per step's reference (``/control/reference``),
the law's columns absent; without either, one row per ``/vehicle/state``. ``loop_dt_s`` is the
step-to-step interval of the law's time (vehicle time), i.e. the loop timing the law saw. Omitted
(non-finite) values are NaN. This feeds :func:`offboard.plots.write_figures`, the same code path as
``offboard paper``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from offboard.recording.reader import McapRecording
from offboard.recording.schemas import CHANNELS as CH

NAN = math.nan
#: The state, and a step's record: the law's (``/control/signals``) or the autopilot stage's reference.
STEP_TOPICS = ("/vehicle/state", "/control/signals", "/control/reference")


def _state_cols(d: dict[str, Any] | None) -> dict[str, float]:
    if d is None:
        return {}
    p, v, e, r = d["pos_enu_m"], d["vel_enu_m_s"], d["euler_rad"], d["euler_rate_rad_s"]
    return {"x_m": p.get("x", NAN), "y_m": p.get("y", NAN), "z_m": p.get("z", NAN),
            "vx_m_s": v.get("x", NAN), "vy_m_s": v.get("y", NAN), "vz_m_s": v.get("z", NAN),
            "roll_rad": e.get("roll", NAN), "pitch_rad": e.get("pitch", NAN), "yaw_rad": e.get("yaw", NAN),
            "roll_rate_rad_s": r.get("roll", NAN), "pitch_rate_rad_s": r.get("pitch", NAN),
            "yaw_rate_rad_s": r.get("yaw", NAN)}


def _control_cols(d: dict[str, Any]) -> dict[str, float]:
    rates = d["body_rates_flu_rad_s"]
    row = {"u1_n": d.get("thrust_n", NAN), "thrust_norm": d.get("thrust_norm", NAN),
           "p_rad_s": rates.get("p", NAN), "q_rad_s": rates.get("q", NAN), "r_rad_s": rates.get("r", NAN),
           "roll_des_rad": d["euler_desired_rad"].get("roll", NAN),
           "pitch_des_rad": d["euler_desired_rad"].get("pitch", NAN),
           "thrust_sat": float(d["thrust_saturated"]), "tilt_sat": float(d["tilt_saturated"]),
           "att_sat": float(d["attitude_saturated"])}
    for name, key in (("ref", "ref"), ("d_hat", "d_hat"), ("delta_hat", "delta_hat"), ("e1", "e1"), ("s", "s")):
        block = d[key]
        for c in CH:
            row[f"{name}_{c}"] = block.get(c, NAN)
    ua = d.get("u_attitude")
    if ua is not None:
        row.update({"u2_n": ua.get("u2", NAN), "u3_n": ua.get("u3", NAN), "u4_n_m": ua.get("u4", NAN)})
    return row


def recording_series(path: str | Path) -> tuple[dict[str, np.ndarray], McapRecording]:
    """The series of *path* (module docstring) and the reader (for its problems)."""
    rec = McapRecording(path)
    rows: list[dict[str, float]] = []
    states: list[dict[str, float]] = []
    last_state: dict[str, Any] | None = None
    for m in rec.messages(STEP_TOPICS):
        if m.topic == "/vehicle/state":
            last_state = m.data
            states.append({"t_s": m.data.get("t_s", NAN), **_state_cols(m.data)})
        elif m.topic == "/control/signals":
            rows.append({"t_s": m.data.get("t_s", NAN), **_state_cols(last_state), **_control_cols(m.data)})
        else:
            rows.append({"t_s": m.data.get("t_s", NAN), **_state_cols(last_state)})
    if not rows:
        rows = states
    if not rows:
        return {}, rec
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    series = {k: np.array([r.get(k, NAN) for r in rows], dtype=float) for k in keys}
    t = series["t_s"]
    series["loop_dt_s"] = np.concatenate(([NAN], np.diff(t))) if len(t) else t
    return series, rec
