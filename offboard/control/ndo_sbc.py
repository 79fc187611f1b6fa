"""The full NDO-SBC controller (paper Section 3), for the paper's plant and for offboard use.

Order of one step (ndo-sbc.md §4): observers and δ̂ advance over the elapsed step with the inputs
that were applied; z channel → u1 (thrust limit); x, y channels with g = u1/m → (ux, uy) (tilt
limit); paper eq. 2 → φd, θd; command filter → (φd, φ̇d, φ̈d), (θd, θ̇d, θ̈d); attitude channels
with references (φd, θd, ψd):

* ``output="torque"`` (the paper's plant): the full law gives u2, u3, u4;
* ``output="rates"`` (offboard, ndo-sbc.md §7): stage 1 gives desired Euler rates α, mapped to
  body rates; u1 is sent as normalized thrust and the *sent* thrust is what the z observer sees.

Choices where the paper is silent (documented in docs/control-law.md):

* Ω (gyroscopic term) is taken from the state, 0 when unknown; the observers absorb it (§6.5).
* The observers are fed the applied inputs: limited u1, (ux, uy) *realized* by the measured
  attitude, limited torques (§6.6). That is eq. 5 read literally (g(x)U with x measured).
* φd, θd derivatives come from a critically damped command filter, started at the measured
  attitude (§6.1). ψ in eq. 2 is the measured yaw.
* g = u1/m of the x, y channels is floored at 1e-6·m·g/m, and the arcsin arguments of eq. 2 are
  clamped, so no state gives a NaN; the ``paper`` variant has no other limit.

Departures of the ``robust`` variant (each a config key, see config/controllers/robust.yaml):
boundary-layer switching, bounded adaptation (dead zone, leakage, projection, frozen while an
input saturates), thrust/tilt/torque/rate limits, and a reference prefilter.
"""

from __future__ import annotations

import math
from typing import Literal

from offboard.control.config import CHANNELS, ControllerConfig
from offboard.control.drag import LinearDrag
from offboard.control.filters import CriticallyDampedFilter
from offboard.control.ndo import DisturbanceObserver, InputHistory
from offboard.control.sliding import SlidingChannel
from offboard.control.thrust_model import ThrustModel
from offboard.control.thrust_vector import desired_angles, limit_tilt, virtual_inputs
from offboard.control.types import (
    ControlOutput,
    ControlSignals,
    Reference,
    VehicleState,
    require_finite,
    wrap_pi,
)
from offboard.frames import euler_rates_to_body_rates

OutputMode = Literal["torque", "rates"]


def _clamp(x: float, lo: float, hi: float) -> tuple[float, bool]:
    if x > hi:
        return hi, True
    if x < lo:
        return lo, True
    return x, False


class NdoSbcController:
    """NDO-SBC (``robust``/``paper``) or SBC without observer (``sbc``); see module docstring."""

    def __init__(self, cfg: ControllerConfig, output: OutputMode = "torque") -> None:
        if output not in ("torque", "rates"):
            raise ValueError(f"output must be 'torque' or 'rates', got {output!r}")
        self.cfg = cfg
        self.output: OutputMode = output
        model = cfg.model
        self._m = model.mass_kg
        self._g = model.gravity_m_s2
        #: Paper eq. 1 coefficients a1..a5, b1..b3 (properties of the frozen model, computed once).
        self._eq1 = (model.a1, model.a2, model.a3, model.a4, model.a5, model.b1, model.b2, model.b3)
        self.thrust_model = ThrustModel.from_vehicle(cfg.thrust_model, model)
        lim = cfg.limits
        self._limits = lim.enabled
        self._thrust_lo = lim.thrust_floor_n(model.weight_n)
        self._thrust_hi = lim.max_thrust_n if lim.max_thrust_n is not None else model.max_thrust_n
        self._u_rp_max = lim.max_u_roll_pitch_n if lim.max_u_roll_pitch_n is not None else model.max_thrust_n / 4
        self._u_yaw_max = (lim.max_u_yaw_n_m if lim.max_u_yaw_n_m is not None else
                           model.drag_coeff_n_m_per_rad2_s2 / model.thrust_coeff_n_per_rad2_s2
                           * model.max_thrust_n / 2)
        self._rate_max = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
        self._thrust_floor_n = 1e-6 * model.weight_n
        self.channels = tuple(SlidingChannel(cfg.gains.of(ch), cfg.switching, cfg.adaptation,
                                             wrap=(ch == "yaw")) for ch in CHANNELS)
        self.observers = tuple(DisturbanceObserver(cfg.gains.of(ch).a) for ch in CHANNELS)
        self._use_ndo = cfg.ndo_enabled
        self._xy_thrust_observed = cfg.xy_thrust_from_observer and cfg.ndo_enabled
        af = model.airframe
        model_drag = (af.drag_coeff_frd_n_per_m_s[0] / model.mass_kg) if af is not None else 0.0
        #: f = −D̂ v in the x, y channels (rate-output mode only: the paper's plant has no drag).
        self.drag = LinearDrag(cfg.drag, model_drag) if cfg.drag.enabled and output == "rates" else None
        self._prefilter = (tuple(CriticallyDampedFilter(cfg.prefilter.omega_n_rad_s) for _ in range(4))
                           if cfg.prefilter.enabled else None)
        w_cf = cfg.command_filter.omega_n_rad_s
        self._cmd_filter = (CriticallyDampedFilter(w_cf), CriticallyDampedFilter(w_cf))
        self._t_prev: float | None = None
        self._ts_prev: float | None = None
        self._inputs = InputHistory()
        self._u1_act: float | None = None  # thrust the rotors deliver (rate mode, thrust_lag_s > 0)
        self._u1_prev = 0.0
        self._h = 0.0

    def _delivered_thrust(self, u1: float, dt_s: float) -> float:
        """Mean thrust the rotors deliver over the coming step after *u1* is sent (first-order lag).

        With lag τ the delivered thrust T_a relaxes toward the last command: over the previous step
        T_a ← u_prev + (T_a − u_prev) e^(−dt/τ); over the coming step of length h (taken as the last
        one) its average is T_a + (u1 − T_a) β, β = 1 − (τ/h)(1 − e^(−h/τ)). Exact for a held command.
        """
        tau = self.cfg.thrust_lag_s
        if tau <= 0.0:
            return u1
        if self._u1_act is None:
            self._u1_act = u1
        elif dt_s > 0.0:
            self._u1_act = self._u1_prev + (self._u1_act - self._u1_prev) * math.exp(-dt_s / tau)
            self._h = dt_s
        h = self._h
        beta = 1.0 - (tau / h) * (1.0 - math.exp(-h / tau)) if h > 0.0 else 0.0
        self._u1_prev = u1
        return self._u1_act + (u1 - self._u1_act) * beta

    def reset(self) -> None:
        """Forget all internal state (observers, δ̂, filters); the next step starts afresh."""
        for ch in self.channels:
            ch.reset()
        for obs in self.observers:
            obs.reset()
        if self.drag is not None:
            self.drag.reset()
        self._inputs.clear()
        self._t_prev = None
        self._ts_prev = None
        self._u1_act = None
        self._u1_prev = 0.0
        self._h = 0.0

    def step(self, t_s: float, state: VehicleState, ref: Reference,
             state_time_s: float | None = None) -> ControlOutput:
        """Compute the command for *state* at time *t_s* (s, any epoch, non-decreasing).

        *state_time_s*: when the state's velocity was measured, if earlier than *t_s* (telemetry
        latency). The observers then pair each velocity change with the inputs that were in force
        over it (:class:`~offboard.control.ndo.InputHistory`); the command still takes effect at *t_s*.
        """
        require_finite(state, ref)
        if not math.isfinite(t_s):
            raise ValueError(f"t_s is not finite: {t_s!r}")
        ts = t_s if state_time_s is None else state_time_s
        if not math.isfinite(ts) or ts > t_s + 1e-9:
            raise ValueError(f"state_time_s {ts!r} must be finite and not after t_s {t_s!r}")
        first = self._t_prev is None
        dt = 0.0 if first else t_s - self._t_prev  # type: ignore[operator]
        if dt < 0.0:
            raise ValueError(f"time went backwards by {-dt:.6f} s; reset() the controller first")
        dt_obs = 0.0 if first else ts - self._ts_prev  # type: ignore[operator]
        if dt_obs < 0.0:
            raise ValueError(f"state time went backwards by {-dt_obs:.6f} s; reset() the controller first")
        w_step = None if first or dt_obs <= 0.0 else self._inputs.mean(self._ts_prev, ts)  # type: ignore[arg-type]
        self._t_prev = t_s
        self._ts_prev = ts
        m, grav = self._m, self._g
        px, py, pz = state.pos_enu_m
        vx, vy, vz = state.vel_enu_m_s
        phi, theta, psi = state.euler_rad
        dphi, dtheta, dpsi = state.euler_rate_rad_s
        ch_x, ch_y, ch_z, ch_r, ch_p, ch_w = self.channels
        torque_mode = self.output == "torque"

        # 1. Observers and adaptive bounds advance over the elapsed step.
        if self._use_ndo:
            ob = self.observers
            w = w_step or (None,) * 6
            dh = [ob[0].update(vx, dt_obs, w[0]), ob[1].update(vy, dt_obs, w[1]), ob[2].update(vz, dt_obs, w[2]),
                  0.0, 0.0, 0.0]
            if torque_mode:
                dh[3] = ob[3].update(dphi, dt_obs, w[3])
                dh[4] = ob[4].update(dtheta, dt_obs, w[4])
                dh[5] = ob[5].update(dpsi, dt_obs, w[5])
        else:
            dh = [0.0] * 6
        for ch in self.channels:
            ch.adapt(dt)
        drag = self.drag
        drag_before = drag.d_1_s if drag is not None else 0.0
        if drag is not None and self._use_ndo:
            drag.adapt(dt_obs, dh[0], dh[1], vx, vy)
        dk = drag.d_1_s if drag is not None else 0.0

        # 2. References (prefilter started at the measured position/velocity and yaw).
        pf = self._prefilter
        if pf is not None:
            if first:
                for i, (p0, v0) in enumerate(zip(state.pos_enu_m, state.vel_enu_m_s)):
                    pf[i].reset(p0, v0)
                pf[3].reset(psi, dpsi)
            rx, rdx, rddx = pf[0].step(ref.pos_enu_m[0], dt, ref.vel_enu_m_s[0], ref.acc_enu_m_s2[0])
            ry, rdy, rddy = pf[1].step(ref.pos_enu_m[1], dt, ref.vel_enu_m_s[1], ref.acc_enu_m_s2[1])
            rz, rdz, rddz = pf[2].step(ref.pos_enu_m[2], dt, ref.vel_enu_m_s[2], ref.acc_enu_m_s2[2])
            rw, rdw, rddw = pf[3].step(ref.yaw_rad, dt, ref.yaw_rate_rad_s, ref.yaw_acc_rad_s2,
                                       offset=wrap_pi(pf[3].value - ref.yaw_rad))
        else:
            rx, ry, rz = ref.pos_enu_m
            rdx, rdy, rdz = ref.vel_enu_m_s
            rddx, rddy, rddz = ref.acc_enu_m_s2
            rw, rdw, rddw = ref.yaw_rad, ref.yaw_rate_rad_s, ref.yaw_acc_rad_s2

        # 3. z channel → u1.
        tilt_cos = math.cos(phi) * math.cos(theta)
        g_z = max(tilt_cos, 1e-3) / m
        u1_dem, e1z, e2z, sz, _ = ch_z.law(pz, vz, rz, rdz, rddz, -grav, g_z, dh[2])
        thrust_sat = False
        u1 = u1_dem
        if self._limits:
            u1, thrust_sat = _clamp(u1_dem, self._thrust_lo, self._thrust_hi)
        thrust_norm = self.thrust_model.normalize(u1)
        if not torque_mode:
            u1 = self.thrust_model.newtons(thrust_norm)  # what the vehicle is actually asked for
        # 4. x, y channels → (ux, uy) → φd, θd.
        # The thrust per mass that acts on x, y: the one sent, or — with ``xy_thrust_from_observer`` —
        # plus what the z observer says the thrust model misses (d̂_z / cos tilt): a thrust curve, mass or
        # angle-boost error then scales nothing in x, y (it is additive on z, multiplicative on x, y).
        spec = dh[2] / max(tilt_cos, 0.5) if self._xy_thrust_observed else 0.0
        g_xy = max(u1 / m + spec, self._thrust_floor_n / m)
        ux_dem, e1x, e2x, sx, _ = ch_x.law(px, vx, rx, rdx, rddx, -dk * vx, g_xy, dh[0])
        uy_dem, e1y, e2y, sy, _ = ch_y.law(py, vy, ry, rdy, rddy, -dk * vy, g_xy, dh[1])
        tilt_sat = False
        ux, uy = ux_dem, uy_dem
        if self._limits:
            ux, uy, tilt_sat = limit_tilt(ux_dem, uy_dem, self.cfg.limits.max_tilt_rad)
        phi_d, theta_d = desired_angles(ux, uy, psi)
        if first:
            self._cmd_filter[0].reset(phi)
            self._cmd_filter[1].reset(theta)
        rr, rdr, rddr = self._cmd_filter[0].step(phi_d, dt)
        rp, rdp, rddp = self._cmd_filter[1].step(theta_d, dt)

        # 5. Attitude channels.
        att_sat = False
        if torque_mode:
            omega = state.rotor_gyro_rad_s
            a1, a2, a3, a4, a5, b1, b2, b3 = self._eq1
            f_r = a1 * dtheta * dpsi + a2 * dtheta * omega
            f_p = a3 * dphi * dpsi + a4 * dphi * omega
            f_w = a5 * dphi * dtheta
            u2, e1r, e2r, sr, al_r = ch_r.law(phi, dphi, rr, rdr, rddr, f_r, b1, dh[3])
            u3, e1p, e2p, sp, al_p = ch_p.law(theta, dtheta, rp, rdp, rddp, f_p, b2, dh[4])
            u4, e1w, e2w, sw, al_w = ch_w.law(psi, dpsi, rw, rdw, rddw, f_w, b3, dh[5])
            if self._limits:
                u2, s2 = _clamp(u2, -self._u_rp_max, self._u_rp_max)
                u3, s3 = _clamp(u3, -self._u_rp_max, self._u_rp_max)
                u4, s4 = _clamp(u4, -self._u_yaw_max, self._u_yaw_max)
                att_sat = s2 or s3 or s4
            u_att: tuple[float, float, float] | None = (u2, u3, u4)
            body = euler_rates_to_body_rates(phi, theta, al_r, al_p, al_w)
            w_att = (f_r + b1 * u2, f_p + b2 * u3, f_w + b3 * u4)
        else:
            w_att = (0.0, 0.0, 0.0)
            e1r, e2r, sr, al_r = ch_r.stage1(phi, dphi, rr, rdr)
            e1p, e2p, sp, al_p = ch_p.stage1(theta, dtheta, rp, rdp)
            e1w, e2w, sw, al_w = ch_w.stage1(psi, dpsi, rw, rdw)
            u_att = None
            p, q, r = euler_rates_to_body_rates(phi, theta, al_r, al_p, al_w)
            if self._limits:
                p, s2 = _clamp(p, -self._rate_max[0], self._rate_max[0])
                q, s3 = _clamp(q, -self._rate_max[1], self._rate_max[1])
                r, s4 = _clamp(r, -self._rate_max[2], self._rate_max[2])
                att_sat = s2 or s3 or s4
            body = (p, q, r)

        # 6. Feed the observers what was applied; freeze adaptation where an input saturated.
        ux_real, uy_real = virtual_inputs(phi, theta, psi)
        if self._use_ndo:
            u1_obs = u1 if torque_mode else self._delivered_thrust(u1, dt)
            g_obs = u1_obs / m + spec
            self._inputs.add(t_s, (g_obs * ux_real - dk * vx, g_obs * uy_real - dk * vy,
                                   -grav + tilt_cos / m * u1_obs,
                                   *w_att))
        if thrust_sat:
            ch_z.hold_adaptation()
        if thrust_sat or tilt_sat:
            ch_x.hold_adaptation()
            ch_y.hold_adaptation()
            if drag is not None:
                drag.d_1_s = drag_before
        if att_sat:
            ch_r.hold_adaptation()
            ch_p.hold_adaptation()
            ch_w.hold_adaptation()

        # Positional, in field order (keywords cost twice as much for these 16 fields, every step):
        # ref, ref_rate, ref_acc, e1, e2, s, delta_hat, d_hat, euler_desired_rad, u_xy_cmd,
        # u_xy_applied, thrust_demand_n, thrust_saturated, tilt_saturated, attitude_saturated, drag_1_s.
        signals = ControlSignals(
            (rx, ry, rz, rr, rp, rw), (rdx, rdy, rdz, rdr, rdp, rdw), (rddx, rddy, rddz, rddr, rddp, rddw),
            (e1x, e1y, e1z, e1r, e1p, e1w), (e2x, e2y, e2z, e2r, e2p, e2w), (sx, sy, sz, sr, sp, sw),
            (ch_x.delta_hat, ch_y.delta_hat, ch_z.delta_hat, ch_r.delta_hat, ch_p.delta_hat, ch_w.delta_hat),
            tuple(dh),  # type: ignore[arg-type]
            (phi_d, theta_d, rw), (ux, uy), (ux_real, uy_real), u1_dem, thrust_sat, tilt_sat, att_sat, dk)
        return ControlOutput(u1, thrust_norm, body, u_att, signals)
