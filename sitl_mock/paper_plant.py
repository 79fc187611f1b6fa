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
    sq = ((w13 - a) / 2.0, (w24 - c_) / 2.0, (w13 + a) / 2.0, (w24 + c_) / 2.0)
    return tuple(math.sqrt(x) if x > 0.0 else 0.0 for x in sq)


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

    @classmethod
    def from_state(cls, params: VehicleParams, state: VehicleState,
                   disturbances: DisturbanceSet | None = None) -> PaperPlant:
        (x, y, z), (vx, vy, vz) = state.pos_enu_m, state.vel_enu_m_s
        (r, p, w), (dr, dp, dw) = state.euler_rad, state.euler_rate_rad_s
        return cls(params, disturbances, [x, vx, y, vy, z, vz, r, dr, p, dp, w, dw])

    def state(self) -> VehicleState:
        x = self.x
        return VehicleState(pos_enu_m=(x[0], x[2], x[4]), vel_enu_m_s=(x[1], x[3], x[5]),
                            euler_rad=(x[6], x[8], x[10]), euler_rate_rad_s=(x[7], x[9], x[11]),
                            rotor_gyro_rad_s=self.omega_rad_s)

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
        """Advance by *dt_s* with u = (u1, u2, u3, u4) held (zero-order hold)."""
        w = rotor_speeds_rad_s(u, self.p)
        omega = w[0] - w[1] + w[2] - w[3]
        self.omega_rad_s = omega
        u1m = u[0] / self.p.mass_kg
        tq = (u[1], u[2], u[3])
        self.dist.begin_step()
        t, x, h = self.t_s, self.x, dt_s
        k1 = self._deriv(x, t, u1m, tq, omega)
        x2 = [xi + 0.5 * h * ki for xi, ki in zip(x, k1)]
        k2 = self._deriv(x2, t + 0.5 * h, u1m, tq, omega)
        x3 = [xi + 0.5 * h * ki for xi, ki in zip(x, k2)]
        k3 = self._deriv(x3, t + 0.5 * h, u1m, tq, omega)
        x4 = [xi + h * ki for xi, ki in zip(x, k3)]
        k4 = self._deriv(x4, t + h, u1m, tq, omega)
        self.x = [xi + h / 6.0 * (a + 2.0 * b + 2.0 * c + e)
                  for xi, a, b, c, e in zip(x, k1, k2, k3, k4)]
        self.t_s = t + h
