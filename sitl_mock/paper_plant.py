"""The paper's simplified quadrotor plant (eq. 1), integrated by RK4 at a fixed step.

State X = [x, ẋ, y, ẏ, z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇] in the paper's frame (ENU world, z up; Euler
angles treated as body attitude, Euler rates as body rates, as the paper does). Inputs u1 (N) and
u2, u3 (N, rotor-force differences; torque = l·u) and u4 (N·m), held over the step. The gyroscopic
Ω = ω1 − ω2 + ω3 − ω4 comes from the rotor speeds that realize (u1..u4) through the paper's mixer,
with any negative ω² (the ideal plant accepts negative thrust) clipped to 0 for Ω only.
"""

from __future__ import annotations

import math

from offboard.control.types import VehicleState
from offboard.vehicle import VehicleParams
from sitl_mock.disturbances import DisturbanceSet


def rotor_speeds_rad_s(u: tuple[float, float, float, float], p: VehicleParams) -> tuple[float, ...]:
    """Invert the paper's mixer: rotor speeds ω1..ω4 (rad/s) realizing u1..u4 (ω² clipped at 0)."""
    b, d = p.thrust_coeff_n_per_rad2_s2, p.drag_coeff_n_m_per_rad2_s2
    total, a, c_, yaw = u[0] / b, u[1] / b, u[2] / b, u[3] / d
    w13, w24 = (total + yaw) / 2.0, (total - yaw) / 2.0
    s1, s2, s3, s4 = (w13 - a) / 2.0, (w24 - c_) / 2.0, (w13 + a) / 2.0, (w24 + c_) / 2.0
    sqrt = math.sqrt
    return (sqrt(s1) if s1 > 0.0 else 0.0, sqrt(s2) if s2 > 0.0 else 0.0, sqrt(s3) if s3 > 0.0 else 0.0,
            sqrt(s4) if s4 > 0.0 else 0.0)


class PaperPlant:
    """Paper eq. 1 with additive disturbances d1..d6; ``step`` advances by one RK4 step."""

    def __init__(self, params: VehicleParams, disturbances: DisturbanceSet | None = None,
                 x0: list[float] | None = None, t0_s: float = 0.0) -> None:
        self.p = params
        self.dist = disturbances or DisturbanceSet()
        self.x = list(x0) if x0 is not None else [0.0] * 12
        if len(self.x) != 12:
            raise ValueError(f"the paper's state has 12 entries, got {len(self.x)}")
        self.t_s = t0_s
        self.omega_rad_s = 0.0
        p = params  # eq. 1's coefficients are properties of the frozen params: read once
        self._eq1 = (-p.gravity_m_s2, p.a1, p.a2, p.a3, p.a4, p.a5, p.b1, p.b2, p.b3)

    @classmethod
    def from_state(cls, params: VehicleParams, state: VehicleState,
                   disturbances: DisturbanceSet | None = None) -> PaperPlant:
        (x, y, z), (vx, vy, vz) = state.pos_enu_m, state.vel_enu_m_s
        (r, p, w), (dr, dp, dw) = state.euler_rad, state.euler_rate_rad_s
        return cls(params, disturbances, [x, vx, y, vy, z, vz, r, dr, p, dp, w, dw])

    def state(self) -> VehicleState:
        x = self.x
        # Positional (cheaper every step): position, velocity, Euler angles, Euler rates, Ω.
        return VehicleState((x[0], x[2], x[4]), (x[1], x[3], x[5]), (x[6], x[8], x[10]), (x[7], x[9], x[11]),
                            self.omega_rad_s)

    def _deriv(self, x: list[float], t: float, u1m: float, tq: tuple[float, float, float],
               omega: float) -> list[float]:
        p = self.p
        d = self.dist.at(t)
        cr, sr = math.cos(x[6]), math.sin(x[6])
        cp, sp = math.cos(x[8]), math.sin(x[8])
        cy, sy = math.cos(x[10]), math.sin(x[10])
        dr, dp, dw = x[7], x[9], x[11]
        return [
            x[1], (cr * sp * cy + sr * sy) * u1m + d[0],
            x[3], (cr * sp * sy - sr * cy) * u1m + d[1],
            x[5], -p.gravity_m_s2 + cr * cp * u1m + d[2],
            dr, p.a1 * dp * dw + p.a2 * dp * omega + p.b1 * tq[0] + d[3],
            dp, p.a3 * dr * dw + p.a4 * dr * omega + p.b2 * tq[1] + d[4],
            dw, p.a5 * dr * dp + p.b3 * tq[2] + d[5],
        ]

    def step(self, u: tuple[float, float, float, float], dt_s: float) -> None:
        """Advance by *dt_s* with u = (u1, u2, u3, u4) held (zero-order hold).

        The classic RK4 of :meth:`_deriv`, written out in scalars (the same operations in the same
        order, so the same floats as the list form — ``tests/test_paper_plant.py`` checks it bit for
        bit; the disturbance is evaluated once per distinct stage time, the two midpoint stages
        sharing one value): this runs 30 000 times per paper scenario.
        """
        p = self.p
        w = rotor_speeds_rad_s(u, p)
        omega = w[0] - w[1] + w[2] - w[3]
        self.omega_rad_s = omega
        u1m = u[0] / p.mass_kg
        dist = self.dist
        dist.begin_step()
        t, h = self.t_s, dt_s
        hh = 0.5 * h
        neg_g, a1, a2, a3, a4, a5, b1, b2, b3 = self._eq1
        # Constant over the step: b·τ (the torque terms of eq. 1).
        bt1, bt2, bt3 = b1 * u[1], b2 * u[2], b3 * u[3]
        cos, sin = math.cos, math.sin
        d_start, d_mid, d_end = dist.at(t), dist.at(t + hh), dist.at(t + h)

        x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = self.x
        h6 = h / 6.0
        # k1 = f(x, t)
        cr, sr = cos(x6), sin(x6)
        cp, sp = cos(x8), sin(x8)
        cy, sy = cos(x10), sin(x10)
        k1_1 = (cr * sp * cy + sr * sy) * u1m + d_start[0]
        k1_3 = (cr * sp * sy - sr * cy) * u1m + d_start[1]
        k1_5 = neg_g + cr * cp * u1m + d_start[2]
        k1_7 = a1 * x9 * x11 + a2 * x9 * omega + bt1 + d_start[3]
        k1_9 = a3 * x7 * x11 + a4 * x7 * omega + bt2 + d_start[4]
        k1_11 = a5 * x7 * x9 + bt3 + d_start[5]
        # k2 = f(x + h/2 k1, t + h/2); positions (0, 2, 4) never enter f, so their stage values are not formed
        y1 = x1 + hh * k1_1
        y3 = x3 + hh * k1_3
        y5 = x5 + hh * k1_5
        y6 = x6 + hh * x7
        y7 = x7 + hh * k1_7
        y8 = x8 + hh * x9
        y9 = x9 + hh * k1_9
        y10 = x10 + hh * x11
        y11 = x11 + hh * k1_11
        cr, sr = cos(y6), sin(y6)
        cp, sp = cos(y8), sin(y8)
        cy, sy = cos(y10), sin(y10)
        k2_1 = (cr * sp * cy + sr * sy) * u1m + d_mid[0]
        k2_3 = (cr * sp * sy - sr * cy) * u1m + d_mid[1]
        k2_5 = neg_g + cr * cp * u1m + d_mid[2]
        k2_7 = a1 * y9 * y11 + a2 * y9 * omega + bt1 + d_mid[3]
        k2_9 = a3 * y7 * y11 + a4 * y7 * omega + bt2 + d_mid[4]
        k2_11 = a5 * y7 * y9 + bt3 + d_mid[5]
        # k3 = f(x + h/2 k2, t + h/2)
        z1 = x1 + hh * k2_1
        z3 = x3 + hh * k2_3
        z5 = x5 + hh * k2_5
        z6 = x6 + hh * y7
        z7 = x7 + hh * k2_7
        z8 = x8 + hh * y9
        z9 = x9 + hh * k2_9
        z10 = x10 + hh * y11
        z11 = x11 + hh * k2_11
        cr, sr = cos(z6), sin(z6)
        cp, sp = cos(z8), sin(z8)
        cy, sy = cos(z10), sin(z10)
        k3_1 = (cr * sp * cy + sr * sy) * u1m + d_mid[0]
        k3_3 = (cr * sp * sy - sr * cy) * u1m + d_mid[1]
        k3_5 = neg_g + cr * cp * u1m + d_mid[2]
        k3_7 = a1 * z9 * z11 + a2 * z9 * omega + bt1 + d_mid[3]
        k3_9 = a3 * z7 * z11 + a4 * z7 * omega + bt2 + d_mid[4]
        k3_11 = a5 * z7 * z9 + bt3 + d_mid[5]
        # k4 = f(x + h k3, t + h)
        w1 = x1 + h * k3_1
        w3 = x3 + h * k3_3
        w5 = x5 + h * k3_5
        w6 = x6 + h * z7
        w7 = x7 + h * k3_7
        w8 = x8 + h * z9
        w9 = x9 + h * k3_9
        w10 = x10 + h * z11
        w11 = x11 + h * k3_11
        cr, sr = cos(w6), sin(w6)
        cp, sp = cos(w8), sin(w8)
        cy, sy = cos(w10), sin(w10)
        k4_1 = (cr * sp * cy + sr * sy) * u1m + d_end[0]
        k4_3 = (cr * sp * sy - sr * cy) * u1m + d_end[1]
        k4_5 = neg_g + cr * cp * u1m + d_end[2]
        k4_7 = a1 * w9 * w11 + a2 * w9 * omega + bt1 + d_end[3]
        k4_9 = a3 * w7 * w11 + a4 * w7 * omega + bt2 + d_end[4]
        k4_11 = a5 * w7 * w9 + bt3 + d_end[5]
        self.x = [x0 + h6 * (x1 + 2.0 * y1 + 2.0 * z1 + w1),
                  x1 + h6 * (k1_1 + 2.0 * k2_1 + 2.0 * k3_1 + k4_1),
                  x2 + h6 * (x3 + 2.0 * y3 + 2.0 * z3 + w3),
                  x3 + h6 * (k1_3 + 2.0 * k2_3 + 2.0 * k3_3 + k4_3),
                  x4 + h6 * (x5 + 2.0 * y5 + 2.0 * z5 + w5),
                  x5 + h6 * (k1_5 + 2.0 * k2_5 + 2.0 * k3_5 + k4_5),
                  x6 + h6 * (x7 + 2.0 * y7 + 2.0 * z7 + w7),
                  x7 + h6 * (k1_7 + 2.0 * k2_7 + 2.0 * k3_7 + k4_7),
                  x8 + h6 * (x9 + 2.0 * y9 + 2.0 * z9 + w9),
                  x9 + h6 * (k1_9 + 2.0 * k2_9 + 2.0 * k3_9 + k4_9),
                  x10 + h6 * (x11 + 2.0 * y11 + 2.0 * z11 + w11),
                  x11 + h6 * (k1_11 + 2.0 * k2_11 + 2.0 * k3_11 + k4_11)]
        self.t_s = t + h
