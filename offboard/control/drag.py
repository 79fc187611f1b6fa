"""Linear aerodynamic drag in the horizontal channels' model, learnt in flight.

**Why.** A multicopter moving at v through still air feels a drag deceleration of about −D v; on
PX4 SIH D = SIH_KDV / SIH_MASS = 1.0 1/s, so a 2 m/s figure-eight carries 2 m/s² of drag — as large
as the accelerations it asks for. The paper's channel model has f_x = f_y = 0, which leaves the drag
to the disturbance observer; an observer slow enough to stay calm on a real estimate (a = 2 1/s)
lags it by about 1/a = 0.5 s, and the figure-eight is then tracked 0.18 m off (PX4 SIH, exact
telemetry, in the mock). With f = −D̂ v in the model the observer only carries what is left.

**The law.** Per step of length h, with the observer's residual estimates d̂ₓ, d̂ᵧ (m/s²) and the
measured horizontal velocity (m/s): the residual of a drag model that is off by D − D̂ is
d ≈ −(D − D̂) v, so gradient descent on ½ d² gives

    D̂ ← clamp(D̂ − γ h (d̂ₓ vₓ + d̂ᵧ vᵧ), 0, D_max)        while |v_h| > v_min

and D̂ converges to D as γ (D − D̂) v² (about 5 s at 1 m/s for γ = 0.2 s/m²). Drag on a symmetric
quadrotor is the same in x and y, so one D̂ serves both. In hover (|v_h| ≤ v_min) there is nothing
to learn from and D̂ is held; it is also held while the tilt saturates (the applied input is then
not what the channel asked for). D̂ starts at the controller model's airframe drag over its mass.
"""

from __future__ import annotations

import math

from offboard.control.config import DragConfig


class LinearDrag:
    """The horizontal drag coefficient D̂ (1/s) of f = −D̂ v, and its adaptation."""

    __slots__ = ("_cfg", "_initial", "d_1_s")

    def __init__(self, cfg: DragConfig, model_drag_1_s: float) -> None:
        self._cfg = cfg
        initial = model_drag_1_s if cfg.initial_1_s is None else cfg.initial_1_s
        self._initial = min(max(initial, 0.0), cfg.max_1_s)
        self.d_1_s = self._initial

    def reset(self) -> None:
        self.d_1_s = self._initial

    def adapt(self, dt_s: float, d_hat_x: float, d_hat_y: float, vx: float, vy: float) -> None:
        cfg = self._cfg
        if not cfg.adaptive or dt_s <= 0.0 or math.hypot(vx, vy) <= cfg.min_speed_m_s:
            return
        d = self.d_1_s - cfg.gain_s_m2 * dt_s * (d_hat_x * vx + d_hat_y * vy)
        self.d_1_s = min(max(d, 0.0), cfg.max_1_s)
