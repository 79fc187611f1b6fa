"""Closed-loop simulation of a controller on the paper's plant (lockstep, no I/O).

The simulate loop is the only thing that advances time: the controller is stepped every
``control_dt_s`` with the plant's state, and its command is held over the plant steps in between
(zero-order hold). Everything is recorded at the control rate into a :class:`SimResult`.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from offboard.control import make_controller
from offboard.control.types import NonFiniteInputError, Reference
from offboard.recording.writer import Recorder
from offboard.scenario import Scenario
from sitl_mock.disturbances import DISTURBANCE_KEYS, DisturbanceSet
from sitl_mock.paper_plant import PaperPlant

#: A state this far from the target (m) or this fast (m/s, rad/s) counts as diverged.
DIVERGED_POS_M = 1.0e3
DIVERGED_RATE = 1.0e3

#: Columns of :attr:`SimResult.series`, in order. Channel order x, y, z, roll, pitch, yaw.
CH = ("x", "y", "z", "roll", "pitch", "yaw")
COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
    "roll_rad", "pitch_rad", "yaw_rad", "roll_rate_rad_s", "pitch_rate_rad_s", "yaw_rate_rad_s",
    "u1_n", "u2_n", "u3_n", "u4_n_m", "thrust_norm", "p_rad_s", "q_rad_s", "r_rad_s",
    *(f"ref_{c}" for c in CH), *(f"d_{c}" for c in CH), *(f"d_hat_{c}" for c in CH),
    *(f"delta_hat_{c}" for c in CH), *(f"e1_{c}" for c in CH), *(f"s_{c}" for c in CH),
    "roll_des_rad", "pitch_des_rad", "thrust_sat", "tilt_sat", "att_sat",
)


@dataclass
class SimResult:
    scenario: Scenario
    series: dict[str, np.ndarray]
    diverged: bool
    diverged_reason: str
    wall_time_s: float
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.series["t_s"]


def _diverged(x: list[float]) -> str:
    if not math.isfinite(sum(x)) and not all(math.isfinite(v) for v in x):  # one isfinite per step mostly
        return "non-finite plant state"
    # |v| > L as v > L or v < −L (the values are finite here): two builtin calls instead of abs() on each.
    x0, x1, x2, x3, x4, x5, _, x7, _, x9, _, x11 = x
    if max(x0, x2, x4) > DIVERGED_POS_M or min(x0, x2, x4) < -DIVERGED_POS_M:
        return f"position beyond {DIVERGED_POS_M:g} m"
    if max(x1, x3, x5, x7, x9, x11) > DIVERGED_RATE or min(x1, x3, x5, x7, x9, x11) < -DIVERGED_RATE:
        return f"velocity or rate beyond {DIVERGED_RATE:g}"
    return ""


def simulate(sc: Scenario, recorder: Recorder | None = None) -> SimResult:
    """Run *sc* to its end (or until the state diverges) and return the recorded time series.

    With a *recorder* every control step also goes to MCAP: the state, the law's signals and the
    true disturbance (``/paper/disturbance``), so ``offboard plot`` draws the same figures.
    """
    wall0 = time.perf_counter()
    ctrl = make_controller(sc.controller, output="torque")
    dist = DisturbanceSet(sc.disturbance)
    ini = sc.initial
    x0 = [ini.position_m[0], ini.velocity_m_s[0], ini.position_m[1], ini.velocity_m_s[1],
          ini.position_m[2], ini.velocity_m_s[2], ini.euler_rad[0], ini.euler_rate_rad_s[0],
          ini.euler_rad[1], ini.euler_rate_rad_s[1], ini.euler_rad[2], ini.euler_rate_rad_s[2]]
    plant = PaperPlant(sc.plant, dist, x0)
    ref = Reference(pos_enu_m=sc.target.position_m, yaw_rad=sc.target.yaw_rad)
    sim = sc.sim
    substeps = round(sim.control_dt_s / sim.plant_dt_s)
    n_ctrl = round(sim.duration_s / sim.control_dt_s)
    # The rows go straight into one buffer of little-endian doubles (the same floats as a list of
    # tuples handed to np.array, without 30 000 tuples kept alive until the end).
    rows = bytearray()
    pack_row = struct.Struct(f"<{len(COLUMNS)}d").pack
    control_dt, plant_dt = sim.control_dt_s, sim.plant_dt_s
    plant_step, ctrl_step, dist_at = plant.step, ctrl.step, dist.at
    reason = ""
    for k in range(n_ctrl + 1):
        t = k * control_dt
        x = plant.x
        reason = _diverged(x)
        if reason:
            break
        try:
            st = plant.state()
            out = ctrl_step(t, st, ref)
        except NonFiniteInputError as exc:
            reason = f"controller rejected the state: {exc}"
            break
        ua = out.u_attitude
        assert ua is not None
        sg = out.signals
        d_true = dist_at(t)
        if recorder is not None:
            recorder.state(t, st)
            recorder.control(t, out, ref)
            recorder.series(t, "/paper/disturbance", dict(zip(DISTURBANCE_KEYS, d_true)))
        rows += pack_row(t, x[0], x[2], x[4], x[1], x[3], x[5], x[6], x[8], x[10], x[7], x[9], x[11],
                         out.thrust_n, ua[0], ua[1], ua[2], out.thrust_norm, *out.body_rates_flu_rad_s,
                         *sg.ref, *d_true, *sg.d_hat, *sg.delta_hat, *sg.e1, *sg.s,
                         sg.euler_desired_rad[0], sg.euler_desired_rad[1],
                         float(sg.thrust_saturated), float(sg.tilt_saturated), float(sg.attitude_saturated))
        if k == n_ctrl:
            break
        u = (out.thrust_n, ua[0], ua[1], ua[2])
        for _ in range(substeps):
            plant_step(u, plant_dt)
    arr = np.frombuffer(rows, dtype="<f8").reshape(-1, len(COLUMNS))
    series = {name: arr[:, i] for i, name in enumerate(COLUMNS)}
    return SimResult(scenario=sc, series=series, diverged=bool(reason), diverged_reason=reason,
                     wall_time_s=time.perf_counter() - wall0)
