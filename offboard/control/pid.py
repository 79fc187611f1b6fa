"""Cascaded PID baseline in the style of PX4 (mc_pos_control → mc_att_control → mc_rate_control).

Same interface as :class:`~offboard.control.ndo_sbc.NdoSbcController`, so every comparison runs the
same loop. Per step, in the paper's frame (ENU, z up):

    v_sp = K_p (r − p) + ṙ                      (|v_sp,xy| ≤ v_max,xy; −v_max,dn ≤ v_sp,z ≤ v_max,up)
    a_sp = K_v (v_sp − v) + ∫ K_i (v_sp − v) − K_d v̇ + r̈      (integrator clamped)
    F    = m (a_sp + g e3), tilt-limited; u1 = |F|; (ux, uy) = F_xy/|F| → φd, θd (paper eq. 2)
    ψ̇_sp = K_att (ψd − ψ), etc. (Euler angles; yaw error wrapped)
    torque output: Euler-rate PID → angular acceleration → u2 = Ix α/l, u3 = Iy α/l, u4 = Iz α

Like PX4 it has no disturbance model: the velocity integrator is its only defence against d.
"""

from __future__ import annotations

import math

from offboard.control.config import ControllerConfig
from offboard.control.ndo_sbc import OutputMode, _clamp
from offboard.control.thrust_model import ThrustModel
from offboard.control.thrust_vector import desired_angles
from offboard.control.types import (
    ZERO6,
    ControlOutput,
    ControlSignals,
    Reference,
    VehicleState,
    require_finite,
    wrap_pi,
)
from offboard.frames import euler_rates_to_body_rates


class CascadedPid:
    def __init__(self, cfg: ControllerConfig, output: OutputMode = "torque") -> None:
        if output not in ("torque", "rates"):
            raise ValueError(f"output must be 'torque' or 'rates', got {output!r}")
        self.cfg = cfg
        self.output: OutputMode = output
        self.thrust_model = ThrustModel.from_vehicle(cfg.thrust_model, cfg.model)
        lim, model = cfg.limits, cfg.model
        self._thrust_hi = lim.max_thrust_n if lim.max_thrust_n is not None else model.max_thrust_n
        self._thrust_lo = lim.thrust_floor_n(model.weight_n)
        self.reset()

    def reset(self) -> None:
        self._t_prev: float | None = None
        self._vel_int = [0.0, 0.0, 0.0]
        self._vel_prev = (0.0, 0.0, 0.0)
        self._rate_int = [0.0, 0.0, 0.0]
        self._rate_prev = (0.0, 0.0, 0.0)

    def step(self, t_s: float, state: VehicleState, ref: Reference,
             state_time_s: float | None = None) -> ControlOutput:
        """As :meth:`NdoSbcController.step`; *state_time_s* is accepted and unused (no observer)."""
        require_finite(state, ref)
        first = self._t_prev is None
        dt = 0.0 if first else t_s - self._t_prev  # type: ignore[operator]
        if dt < 0.0:
            raise ValueError(f"time went backwards by {-dt:.6f} s; reset() the controller first")
        self._t_prev = t_s
        g = self.cfg.pid
        lim = self.cfg.limits
        model = self.cfg.model
        m, grav = model.mass_kg, model.gravity_m_s2
        pos, vel = state.pos_enu_m, state.vel_enu_m_s
        phi, theta, psi = state.euler_rad

        # Position P → velocity setpoint (PX4 PositionControl::_positionControl).
        vsp = [g.pos_p_xy * (ref.pos_enu_m[0] - pos[0]) + ref.vel_enu_m_s[0],
               g.pos_p_xy * (ref.pos_enu_m[1] - pos[1]) + ref.vel_enu_m_s[1],
               g.pos_p_z * (ref.pos_enu_m[2] - pos[2]) + ref.vel_enu_m_s[2]]
        vxy = math.hypot(vsp[0], vsp[1])
        if vxy > g.max_vel_xy_m_s:
            vsp[0] *= g.max_vel_xy_m_s / vxy
            vsp[1] *= g.max_vel_xy_m_s / vxy
        vsp[2] = _clamp(vsp[2], -g.max_vel_down_m_s, g.max_vel_up_m_s)[0]

        # Velocity PID → acceleration setpoint (D on the measured velocity, as PX4's vel_dot).
        kp = (g.vel_p_xy, g.vel_p_xy, g.vel_p_z)
        ki = (g.vel_i_xy, g.vel_i_xy, g.vel_i_z)
        kd = (g.vel_d_xy, g.vel_d_xy, g.vel_d_z)
        acc = [0.0, 0.0, 0.0]
        for i in range(3):
            err = vsp[i] - vel[i]
            vdot = 0.0 if first or dt <= 0.0 else (vel[i] - self._vel_prev[i]) / dt
            self._vel_int[i] = _clamp(self._vel_int[i] + ki[i] * err * dt,
                                      -g.max_int_acc_m_s2, g.max_int_acc_m_s2)[0]
            acc[i] = kp[i] * err + self._vel_int[i] - kd[i] * vdot + ref.acc_enu_m_s2[i]
        self._vel_prev = vel

        # Thrust vector, tilt limit (PX4 ControlMath::limitTilt), collective thrust.
        fx, fy, fz = m * acc[0], m * acc[1], m * (acc[2] + grav)
        fz = max(fz, 1e-3 * m * grav)
        tilt_sat = False
        horiz = math.hypot(fx, fy)
        max_horiz = fz * math.tan(lim.max_tilt_rad)
        if horiz > max_horiz:
            fx, fy = fx * max_horiz / horiz, fy * max_horiz / horiz
            tilt_sat = True
        u1_dem = math.sqrt(fx * fx + fy * fy + fz * fz)
        u1, thrust_sat = _clamp(u1_dem, self._thrust_lo, self._thrust_hi)
        thrust_norm = self.thrust_model.normalize(u1)
        if self.output == "rates":
            u1 = self.thrust_model.newtons(thrust_norm)
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        ux, uy = fx / norm, fy / norm
        phi_d, theta_d = desired_angles(ux, uy, psi)

        # Attitude P → Euler-rate setpoint → body rates (limited).
        e_att = (phi - phi_d, theta - theta_d, wrap_pi(psi - ref.yaw_rad))
        rate_sp = (-g.att_p_roll_pitch * e_att[0], -g.att_p_roll_pitch * e_att[1],
                   -g.att_p_yaw * e_att[2] + ref.yaw_rate_rad_s)
        rmax = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
        rate_sp = tuple(_clamp(r, -mx, mx)[0] for r, mx in zip(rate_sp, rmax))
        # The limits are on *body* rates (what the autopilot gets): clamp after the Euler → body map,
        # which mixes the axes when tilted (a clamped Euler yaw rate can exceed the body yaw limit).
        body = tuple(_clamp(r, -mx, mx)[0]
                     for r, mx in zip(euler_rates_to_body_rates(phi, theta, *rate_sp), rmax))
        u_att = None
        if self.output == "torque":
            rates = state.euler_rate_rad_s
            rp = (g.rate_p_roll_pitch, g.rate_p_roll_pitch, g.rate_p_yaw)
            ri = (g.rate_i_roll_pitch, g.rate_i_roll_pitch, g.rate_i_yaw)
            rd = (g.rate_d_roll_pitch, g.rate_d_roll_pitch, 0.0)
            alpha = [0.0, 0.0, 0.0]
            for i in range(3):
                err = rate_sp[i] - rates[i]
                rdot = 0.0 if first or dt <= 0.0 else (rates[i] - self._rate_prev[i]) / dt
                self._rate_int[i] = _clamp(self._rate_int[i] + ri[i] * err * dt,
                                           -g.max_rate_int_rad_s2, g.max_rate_int_rad_s2)[0]
                alpha[i] = rp[i] * err + self._rate_int[i] - rd[i] * rdot
            self._rate_prev = rates
            l = model.arm_length_m
            u_att = (model.ixx_kg_m2 * alpha[0] / l, model.iyy_kg_m2 * alpha[1] / l,
                     model.izz_kg_m2 * alpha[2])

        e1 = (pos[0] - ref.pos_enu_m[0], pos[1] - ref.pos_enu_m[1], pos[2] - ref.pos_enu_m[2], *e_att)
        e2 = (vel[0] - vsp[0], vel[1] - vsp[1], vel[2] - vsp[2], 0.0, 0.0, 0.0)
        # Positional, in field order (ref, ref_rate, ref_acc, e1, e2, s, delta_hat, d_hat,
        # euler_desired_rad, u_xy_cmd, u_xy_applied, thrust_demand_n, thrust/tilt/attitude_saturated):
        # keywords cost twice as much, every step.
        signals = ControlSignals(
            (*ref.pos_enu_m, phi_d, theta_d, ref.yaw_rad), (*vsp, *rate_sp),
            (*ref.acc_enu_m_s2, 0.0, 0.0, ref.yaw_acc_rad_s2), e1, e2, ZERO6, ZERO6, ZERO6,
            (phi_d, theta_d, ref.yaw_rad), (ux, uy), (ux, uy), u1_dem, thrust_sat, tilt_sat, False)
        return ControlOutput(u1, thrust_norm, body, u_att, signals)
