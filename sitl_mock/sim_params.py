"""The real SITLs' own simulation parameters, with their semantics, acting on the mock's physics.

A real SITL can be disturbed in flight through the parameters of its simulator, set over MAVLink like
any other parameter; the mock's personalities know the same names, types and defaults, so the harness
disturbs the mock and a real SITL through one code path (PARAM_SET, :mod:`offboard.hil.inject`) and
``offboard fidelity`` can compare their responses to the same knob. Each model below maps its
parameters onto :class:`~sitl_mock.multirotor.Multirotor`'s knobs (mass, per-rotor thrust scale, motor
command map, drag, body acceleration) and onto the air velocity the vehicle passes to each step.

**PX4 SIH** (:class:`SihParams`; PX4-Autopilot ``src/modules/simulation/simulator_sih/sih.cpp``,
``sih_params.yaml``: ``parameters_updated()`` re-reads them on every ``parameter_update``, so a change
acts from the next simulation step), REAL32 each:

* ``SIH_MASS`` kg — m in ``sum_of_forces / _MASS``; SIH's inertia (SIH_IXX …) is not touched, so
  neither is the mock's: :meth:`Multirotor.set_payload` with the current inertia.
* ``SIH_T_MAX`` N — per rotor, T_i = T_MAX·u_i, roll / pitch torque L·T_MAX·u, yaw torque Q_MAX·u
  (no T_MAX): every rotor's thrust × T_MAX / T_MAX₀, its drag torque unchanged
  (:meth:`Multirotor.set_thrust_scale`). T_MAX₀ = the flown airframe's ``max_thrust_n`` / 4.
* ``SIH_KDV`` N/(m/s) — drag −KDV·v_apparent, isotropic: :meth:`Multirotor.set_drag`. Its value at
  boot is the airframe's body-x drag (quad-x's is anisotropic: a set makes it isotropic, as SIH's).
* ``SIH_WIND_N``, ``SIH_WIND_E`` m/s (PX4 since PR 26467, 2026-02: ``px4.sih.wind_params``; the real
  SITL recorded in ``../shared/sitl`` is older and has neither) — the wind *from* north / east:
  ``_v_apparent_N = _v_N + _v_wind_N``, i.e. the air moves at −(WIND_N, WIND_E, 0) NED; a step, no
  filter, no turbulence.

**ArduPilot SITL** (:class:`ArduPilotSimParams`; ArduPilot ``libraries/SITL/SITL.cpp`` for names, types
and defaults, ``AP_HAL_SITL/SITL_State.cpp`` and ``SIM_Aircraft.cpp`` for what they do):

* wind: ``SIM_WIND_SPD`` m/s, ``SIM_WIND_DIR`` deg — the direction the wind comes *from*
  (``wind_ef = (cos d, sin d)·speed``, then ``wind_ef = −wind_ef``: the air moves toward d + 180°),
  ``SIM_WIND_DIR_Z`` deg (0 horizontal). Speed, direction and DIR_Z are low-passed before use with
  ``calc_lowpass_alpha_dt(dt, 1/SIM_WIND_TC)`` — a time constant of max(TC, 0.1)/(2π) s (0.8 s at the
  default 5 s) — and only from 5 s after boot (``wind_start_delay_micros``); direction along the short
  arc (``wrap_180``). The speed then follows the height profile ``SIM_WIND_T`` (int8; 0 square law:
  × √(h / SIM_WIND_T_ALT) below SIM_WIND_T_ALT = 60 m — a 6 m/s wind is 1.22 m/s at 2.5 m; 1 none;
  2 linear: + (h − T_ALT)·SIM_WIND_T_COEF), never below 0. ``SIM_WIND_TURB`` m/s, off the ground only,
  not filtered nor height-scaled: per physics step a horizontal speed h ← 0.98 h + 10·TURB·N(0,1)·0.02
  in a random direction (the azimuth gains ``2·rand()`` degrees each step) and a vertical one alike —
  a standard deviation of about TURB with a 41 ms correlation time at SIM_RATE_HZ = 1200. The mock
  steps at ``physics_dt_s``: its filter coefficient keeps that correlation time and that deviation.
* weak motor: ``SIM_ENGINE_MUL`` (float, default 0) and ``SIM_ENGINE_FAIL`` (int32 bitmask of servo
  outputs, bit 0 = servo 1 = motor 1): ``servo = (servo − 1000)·MUL + 1000`` on the PWM, then
  ``SIM_Motor``'s ``pwm_to_command`` (MOT_SPIN_MIN / MAX) and thrust ∝ (1 − expo)·c + expo·c²
  (SIM_Frame's propExpo 0.65). The mock's ArduPilot airframe is linear in the motor command u
  (ArduCopter's thrust linearization undone by the SITL's same curve), so u → c → PWM × MUL → c' → u'
  (:func:`engine_mul_map`): MUL 0.75 leaves motor 1 55 % of its thrust at the SITL quad's hover, not 75 %.
  Set MUL before FAIL: with FAIL first the default MUL 0 cuts the motor. The mock's motor i is ArduCopter's
  motor i of the X frame (1 front-right, 2 rear-left, 3 front-left, 4 rear-right); the SITL's
  ``--model quad`` is the "+" frame (motor 1 right, 2 left, 3 front, 4 back), which the mock flies as
  an X of the same authority: a weak motor 1 gives the same torque magnitude about an axis 45° off.
* shove: ``SIM_SHOVE_X/Y/Z`` m/s² (float) added to the body-frame acceleration FRD while
  ``SIM_SHOVE_TIME`` (int32, ms) runs: it starts at the first step after TIME becomes non-zero and lasts
  TIME ms of simulated time, then the SITL sets TIME back to 0 itself (no PARAM_VALUE is sent). Setting
  TIME to 0 during a shove stops it but leaves its start time set, so the next shove of that boot ends
  at once (``add_shove_forces``): the mock keeps that quirk.

A model is *idle* while nothing it holds moves the vehicle; the vehicle then skips it, so a flight that
sets no simulation parameter is float for float what it was. Every change of one of these parameters
is a mock event ``sim`` (its time, name and value).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.config import ArduPilotSitlConfig, Px4SihConfig, SitlMotorConfig
from sitl_mock.multirotor import Multirotor, Rotors

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT8 = mavlink.MAV_PARAM_TYPE_INT8
#: Below this filtered wind speed (m/s) with SIM_WIND_SPD and SIM_WIND_TURB at 0, the wind is over.
_WIND_OFF_M_S = 1e-9


@dataclass(frozen=True)
class SimParamSpec:
    """One simulation parameter: its name, MAV_PARAM_TYPE, value at boot, and what a set does."""

    name: str
    mav_type: int
    value: float | int
    on_set: Callable[[float | int], None]


class SimModel:
    """What a personality's simulator parameters do to the vehicle (module docstring)."""

    #: True while :meth:`step` must run each physics step (see the module docstring: idle models are skipped).
    active = False

    def params(self) -> list[SimParamSpec]:
        raise NotImplementedError

    def step(self, t_us: int) -> Vec3:
        """Called before the physics step that starts at *t_us* while :attr:`active`: the air velocity the
        simulator adds this step, NED m/s."""
        return ZERO3


class SihParams(SimModel):
    """PX4 SIH's SIH_MASS, SIH_T_MAX, SIH_KDV (and SIH_WIND_N / SIH_WIND_E) on the mock (module docstring)."""

    def __init__(self, phys: Multirotor, cfg: Px4SihConfig, record: Callable[[str, str], None]) -> None:
        self.phys, self.cfg, self._record = phys, cfg, record
        p = phys.params
        self.t_max0_n = p.max_thrust_n / 4.0
        self._wind: Vec3 = ZERO3
        self._n = self._e = 0.0

    def params(self) -> list[SimParamSpec]:
        p, phys = self.phys.params, self.phys
        out = [SimParamSpec("SIH_MASS", REAL32, p.mass_kg, self._set_mass),
               SimParamSpec("SIH_T_MAX", REAL32, self.t_max0_n, self._set_t_max),
               SimParamSpec("SIH_KDV", REAL32, phys.drag_frd_n_per_m_s[0], self._set_kdv)]
        if self.cfg.wind_params:
            out += [SimParamSpec("SIH_WIND_N", REAL32, 0.0, lambda v: self._set_wind(float(v), self._e)),
                    SimParamSpec("SIH_WIND_E", REAL32, 0.0, lambda v: self._set_wind(self._n, float(v)))]
        return out

    def _set_mass(self, v: float | int) -> None:
        mass = float(v)
        if not mass > 0.0:  # SIH would divide by it; the mock keeps flying the mass it had
            self._record("sim", f"SIH_MASS {mass:g} ignored (a mass must be > 0)")
            return
        self.phys.set_payload(mass - self.phys.params.mass_kg, self.phys.inertia_kg_m2)
        self._record("sim", f"SIH_MASS {mass:g} kg")

    def _set_t_max(self, v: float | int) -> None:
        k = max(float(v), 0.0) / self.t_max0_n
        self.phys.set_thrust_scale((k, k, k, k))
        self._record("sim", f"SIH_T_MAX {float(v):g} N (thrust x {k:.4g})")

    def _set_kdv(self, v: float | int) -> None:
        c = max(float(v), 0.0)
        self.phys.set_drag((c, c, c))
        self._record("sim", f"SIH_KDV {c:g} N/(m/s)")

    def _set_wind(self, north: float, east: float) -> None:
        self._n, self._e = north, east
        self._wind = (-north, -east, 0.0)  # from north / east: the air moves the other way
        self.active = bool(north or east)
        self._record("sim", f"SIH_WIND_N {north:g}, SIH_WIND_E {east:g} m/s (from)")

    def step(self, t_us: int) -> Vec3:
        return self._wind


def _wrap_180(deg: float) -> float:
    """ArduPilot's wrap_180: into (−180, 180]."""
    d = math.fmod(deg, 360.0)
    if d > 180.0:
        d -= 360.0
    elif d <= -180.0:
        d += 360.0
    return d


def inverse_expo(u: float, expo: float) -> float:
    """The motor command c in [0, 1] whose thrust fraction (1 − expo)·c + expo·c² is *u* (SIM_Motor's curve)."""
    if expo <= 0.0:
        return u
    a = 1.0 - expo
    return (-a + math.sqrt(a * a + 4.0 * expo * u)) / (2.0 * expo)


def engine_mul_map(u: float, mul: float, m: SitlMotorConfig) -> float:
    """The thrust fraction of a motor asked for *u* whose PWM above 1000 the SITL multiplies by *mul*
    (SIM_ENGINE_MUL): AP_Motors' output PWM from the linearized thrust, scaled, back through SIM_Motor's
    ``pwm_to_command`` and thrust curve (module docstring)."""
    if u <= 0.0:
        return 0.0
    span = m.pwm_max - m.pwm_min
    c = inverse_expo(min(u, 1.0), m.expo)
    pwm = m.pwm_min + (m.spin_min + (m.spin_max - m.spin_min) * c) * span
    pwm = (pwm - 1000.0) * mul + 1000.0
    c2 = (pwm - (m.pwm_min + m.spin_min * span)) / ((m.spin_max - m.spin_min) * span)
    c2 = min(max(c2, 0.0), 1.0)
    return (1.0 - m.expo) * c2 + m.expo * c2 * c2


class ArduPilotSimParams(SimModel):
    """ArduPilot SITL's SIM_WIND_*, SIM_ENGINE_MUL / SIM_ENGINE_FAIL and SIM_SHOVE_* on the mock (module
    docstring)."""

    def __init__(self, phys: Multirotor, cfg: ArduPilotSitlConfig, dt_us: int,
                 record: Callable[[str, str], None], set_value: Callable[[str, float | int], None]) -> None:
        self.phys, self.cfg, self.dt_us, self._record = phys, cfg, dt_us, record
        #: Writes a parameter's value without a PARAM_SET (the SITL resetting SIM_SHOVE_TIME itself).
        self._set_value = set_value
        p = cfg.params
        self.v: dict[str, float] = {
            "SIM_WIND_SPD": p.SIM_WIND_SPD, "SIM_WIND_DIR": p.SIM_WIND_DIR, "SIM_WIND_TURB": p.SIM_WIND_TURB,
            "SIM_WIND_TC": p.SIM_WIND_TC, "SIM_WIND_DIR_Z": p.SIM_WIND_DIR_Z, "SIM_WIND_T": float(p.SIM_WIND_T),
            "SIM_WIND_T_ALT": p.SIM_WIND_T_ALT, "SIM_WIND_T_COEF": p.SIM_WIND_T_COEF,
            "SIM_ENGINE_MUL": p.SIM_ENGINE_MUL, "SIM_ENGINE_FAIL": float(p.SIM_ENGINE_FAIL),
            "SIM_SHOVE_X": p.SIM_SHOVE_X, "SIM_SHOVE_Y": p.SIM_SHOVE_Y, "SIM_SHOVE_Z": p.SIM_SHOVE_Z,
            "SIM_SHOVE_TIME": float(p.SIM_SHOVE_TIME)}
        self._start_us = round(cfg.wind_start_delay_s * 1e6)
        # The filtered ("_active") wind, as SITL_State keeps it: zero at boot.
        self._spd = self._dir = self._dir_z = 0.0
        self._t_filt_us = 0  # the filter state is that of the step starting at this time
        # Turbulence (SIM_Aircraft::update_wind): per-step AR(1) speeds, the mock's coefficient keeping the
        # SITL's correlation time and standard deviation (module docstring).
        self._rng = random.Random(cfg.turbulence_seed)
        c = 0.98
        self._turb_c = c ** (cfg.rate_hz * dt_us * 1e-6)
        self._turb_gain = 10.0 * math.sqrt((1.0 - c) * (1.0 - self._turb_c ** 2) / (1.0 + c))
        self._turb_h = self._turb_v = 0.0
        self._shove_start_ms = 0
        self._update_active()

    def params(self) -> list[SimParamSpec]:
        types = {"SIM_WIND_T": INT8, "SIM_ENGINE_FAIL": INT32, "SIM_SHOVE_TIME": INT32}
        out = []
        for name, value in self.v.items():
            kind = types.get(name, REAL32)
            out.append(SimParamSpec(name, kind, int(value) if kind != REAL32 else value,
                                    lambda val, n=name: self._set(n, val)))
        return out

    # ------------------------------------------------------------------ sets
    def _set(self, name: str, value: float | int) -> None:
        if name.startswith("SIM_WIND"):
            self._catch_up(self._now_us())  # the filter ran on the old targets until now
        self.v[name] = float(value)
        if name in ("SIM_ENGINE_MUL", "SIM_ENGINE_FAIL"):
            self._set_engine()
        self._record("sim", f"{name} {float(value):g}")
        self._update_active()

    def _now_us(self) -> int:
        return round(self.phys.t_s * 1e6)

    def _set_engine(self) -> None:
        mask, mul, motor = int(self.v["SIM_ENGINE_FAIL"]), self.v["SIM_ENGINE_MUL"], self.cfg.motor
        weak = tuple(bool(mask & (1 << i)) for i in range(4))
        if not any(weak):
            self.phys.set_motor_command_map(None)
            return

        def engine_map(u1: float, u2: float, u3: float, u4: float) -> Rotors:
            w1, w2, w3, w4 = weak
            return (engine_mul_map(u1, mul, motor) if w1 else u1, engine_mul_map(u2, mul, motor) if w2 else u2,
                    engine_mul_map(u3, mul, motor) if w3 else u3, engine_mul_map(u4, mul, motor) if w4 else u4)

        self.phys.set_motor_command_map(engine_map)

    def _update_active(self) -> None:
        v = self.v
        self.active = bool(v["SIM_WIND_SPD"] > 0.0 or self._spd > _WIND_OFF_M_S or v["SIM_WIND_TURB"] > 0.0
                           or v["SIM_SHOVE_TIME"] != 0.0 or self.phys.body_accel_frd_m_s2 != ZERO3)

    # ------------------------------------------------------------------ wind
    def _alpha(self) -> float:
        """calc_lowpass_alpha_dt(dt, 1 / max(SIM_WIND_TC, 0.1)) at the mock's step."""
        dt = self.dt_us * 1e-6
        rc = max(self.v["SIM_WIND_TC"], 0.1) / (2.0 * math.pi)
        return dt / (dt + rc)

    def _catch_up(self, t_us: int) -> None:
        """The filter's steps from the last one run to *t_us*, in closed form while the model was idle (each
        step multiplies every error by 1 − α: e ← wrap(e (1 − α)), exact while |e| < 180°)."""
        first = max(self._t_filt_us, self._start_us)
        n = (t_us - first) // self.dt_us if t_us > first else 0
        self._t_filt_us = max(self._t_filt_us, t_us)
        if n <= 0:
            return
        k = (1.0 - self._alpha()) ** n
        v = self.v
        self._spd = v["SIM_WIND_SPD"] + (self._spd - v["SIM_WIND_SPD"]) * k
        self._dir = _wrap_180(v["SIM_WIND_DIR"] - _wrap_180(v["SIM_WIND_DIR"] - self._dir) * k)
        self._dir_z = v["SIM_WIND_DIR_Z"] + (self._dir_z - v["SIM_WIND_DIR_Z"]) * k

    def _filter_step(self, t_us: int) -> None:
        if t_us < self._start_us:
            self._t_filt_us = t_us + self.dt_us
            return
        a, v = self._alpha(), self.v
        self._spd += (v["SIM_WIND_SPD"] - self._spd) * a
        self._dir = _wrap_180(self._dir + _wrap_180(v["SIM_WIND_DIR"] - self._dir) * a)
        self._dir_z += (v["SIM_WIND_DIR_Z"] - self._dir_z) * a
        self._t_filt_us = t_us + self.dt_us

    def wind_speed_at(self, height_m: float) -> float:
        """The filtered wind speed after SIM_WIND_T's height profile at *height_m* above home, m/s."""
        v, speed = self.v, self._spd
        kind, alt = int(v["SIM_WIND_T"]), v["SIM_WIND_T_ALT"]
        if kind == 0:
            if height_m < alt:
                speed *= math.sqrt(max(height_m / alt, 0.0)) if alt > 0.0 else 0.0
        elif kind == 2:
            speed += (height_m - alt) * v["SIM_WIND_T_COEF"]
        return max(speed, 0.0)

    def step(self, t_us: int) -> Vec3:
        phys = self.phys
        if t_us > self._t_filt_us:  # idle until now: catch up in closed form first
            self._catch_up(t_us)
        self._filter_step(t_us)
        self._shove(t_us)
        speed = self.wind_speed_at(-phys.pos_ned_m[2]) if t_us >= self._start_us else 0.0
        d, dz = math.radians(self._dir), math.radians(self._dir_z)
        cz = math.cos(dz)
        wx, wy, wz = math.cos(d) * cz * speed, math.sin(d) * cz * speed, math.sin(dz) * speed
        turb = self.v["SIM_WIND_TURB"]
        if turb > 0.0 and not phys.on_ground:
            rng, c, g = self._rng, self._turb_c, self._turb_gain * turb
            az = rng.uniform(0.0, math.tau)
            self._turb_h = self._turb_h * c + g * rng.gauss(0.0, 1.0)
            self._turb_v = self._turb_v * c + g * rng.gauss(0.0, 1.0)
            wx += math.cos(az) * self._turb_h
            wy += math.sin(az) * self._turb_h
            wz += self._turb_v
        self._update_active()
        return (-wx, -wy, -wz)  # wind_ef = −wind_ef: the air moves away from the direction it comes from

    # ------------------------------------------------------------------ shove
    def _shove(self, t_us: int) -> None:
        """SIM_Aircraft::add_shove_forces at the step starting *t_us* (module docstring)."""
        v, phys = self.v, self.phys
        duration_ms = int(v["SIM_SHOVE_TIME"])
        if duration_ms == 0:
            phys.set_body_accel(None)
            return
        now_ms = t_us // 1000
        if self._shove_start_ms == 0:
            self._shove_start_ms = now_ms
        if now_ms - self._shove_start_ms < duration_ms:
            phys.set_body_accel((v["SIM_SHOVE_X"], v["SIM_SHOVE_Y"], v["SIM_SHOVE_Z"]))
        else:
            self._shove_start_ms = 0
            v["SIM_SHOVE_TIME"] = 0.0
            self._set_value("SIM_SHOVE_TIME", 0)
            phys.set_body_accel(None)
            self._record("sim", "SIM_SHOVE_TIME ended (set to 0 by the simulator)")
