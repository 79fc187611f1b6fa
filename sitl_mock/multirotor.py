"""Rigid-body quadrotor physics for the mock vehicle: NED world, FRD body, PX4 quad-X, rate loop inside.

Pure physics: no I/O, no asyncio, no clock reads. :meth:`Multirotor.step` takes exactly what PX4
takes in offboard rate mode — normalized collective thrust 0..1 and a body-rate setpoint FRD rad/s —
runs the PX4-style rate loop and mixer (:mod:`sitl_mock.rate_control`) and advances the 6-DOF
rigid body by one fixed step ``dt_s`` (default 1 ms).

**Frames.** World NED (z = 0 is the ground, up is −z), body FRD, attitude q = (w, x, y, z) rotating
FRD vectors into NED (as :mod:`offboard.frames`).

**Rotors** (PX4 quad-X, CA_ROTOR0..3 of the PX4 ``x500``/``iris`` airframes), arm length l at 45°::

    motor 1  front-right  (+l/√2, +l/√2)  CCW seen from above → drag torque +z (nose right)
    motor 2  rear-left    (−l/√2, −l/√2)  CCW
    motor 3  front-left   (+l/√2, −l/√2)  CW  → drag torque −z
    motor 4  rear-right   (−l/√2, +l/√2)  CW

Rotor i: thrust T_i = b ω_i² along body −z, drag torque ±d ω_i² about body z (b, d from
VehicleParams), speed lag τ_m ω̇_i = ω_cmd,i − ω_i (exact discrete solution; forces use the exact
step-average of ω_i). Torques (FRD): τx = (l/√2)(−T1 + T2 + T3 − T4), τy = (l/√2)(T1 − T2 + T3 − T4),
τz = d(ω1² + ω2² − ω3² − ω4²). Rotor momentum h_r = −J_r(ω1 + ω2 − ω3 − ω4) ẑ (CCW spins about −z).

**Thrust curve.** The motors have PX4's THR_MDL_FAC curve shape while the emulated PX4 runs with
THR_MDL_FAC = 0 (its default), so the mixer output is the motor command: u ∈ [0, 1] → steady thrust
T_i = (T_max/4)(f u² + (1 − f) u), with f = (h − w)/(h − h²), h = hover_throttle, w = m g / T_max,
so that equal commands u = h give exactly T = m g: the vehicle hovers at ``thrust_norm =
hover_throttle`` (up to motor lag). f ∈ [0, 1] (a physical, convex, monotonic curve) requires
h² ≤ w ≤ h. ω_cmd = √(T_i/b); ω_max = √(T_max/(4b)).

**Body dynamics.** m v̇ = R (0, 0, −ΣT) + F_drag + (0, 0, m g) + m a_dist;
J ω̇ = τ − K_ω ω − ω × (J ω + h_r) + J α_dist (K_ω: ``airframe.angular_damping_n_m_per_rad_s``, PX4
SIH's SIH_KDW); q̇ = ½ q ⊗ (0, ω). Linear drag in the body frame:
F_drag = R (−c ⊙ Rᵀ(v − v_wind)). Integration: semi-implicit Euler at fixed dt — ω first, then q by
the exact rotation exp(½ ω dt) and renormalized, and position/velocity under the step's constant
acceleration (exact for free fall).

**Disturbances** (:class:`~sitl_mock.disturbances.DisturbanceSet`, evaluated once per step at the
step's start time): channels x, y, z are world accelerations in the paper's ENU frame, m/s² → force
NED = m · enu_to_ned(x, y, z); channels roll, pitch, yaw are angular accelerations about body FLU,
rad/s² → torque FRD = J · flu_to_frd(roll, pitch, yaw). Wind: a NED air velocity per step, m/s.

**Ground** (z_ned = 0): the vehicle rests there (zero velocity and rate, attitude levelled keeping its
heading — the landing gear — and static friction: no sliding) until the net force points up; it
never sinks below z = 0 and does not bounce (touchdown zeroes velocity and rates).
:attr:`Multirotor.landed` imitates PX4's land detector (LNDMC_*): true once the vehicle has rested on
the ground, or had low thrust (≤ MPC_THR_MIN + 0.3 (hover − MPC_THR_MIN)) with |v_z| < 0.25 m/s,
|v_xy| < 1.5 m/s and roll/pitch rate < 20°/s, for ``land_detect_time_s``; false as soon as that stops.

**Payload** (:meth:`Multirotor.set_payload`): mass and inertia may change between two steps — a
payload picked up or dropped. Assumption: the payload is at rest relative to the body when it is
attached or released (it already moves with the vehicle: a hook, a winch at the end of its travel,
a release) and sits at the centre of mass, so no impulse acts: linear and angular momentum of the
part that flies on are conserved with the same v and ω, i.e. **velocity and body rates are
continuous** and only m and J change (no centre-of-mass shift, no torque). Not modelled: picking a
payload up off the ground (at rest in the *world*: an inelastic collision, v⁺ = m₀ v⁻ / m₁) and a
slung load. The motors and their thrust curve are the airframe's (from the vehicle file's nominal
mass), so after a pick-up the vehicle needs more than ``hover_throttle`` to hover. Disturbance
channels stay accelerations (force = current m × a); drag is a force, so it decelerates a heavier
vehicle less.

**Simulator knobs** (what a real SITL's own parameters change, :mod:`sitl_mock.sim_params`; every one
off by default, so a flight that sets none is float for float what it was): :meth:`set_thrust_scale`
multiplies each rotor's *thrust* (and so its roll / pitch torque) but not its drag torque — PX4 SIH's
SIH_T_MAX, whose yaw torque is SIH_Q_MAX·u whatever T_MAX is; :meth:`set_motor_command_map` maps the
mixer's four commands to what the motors receive — ArduPilot's SIM_ENGINE_MUL / SIM_ENGINE_FAIL, which
scale a servo's PWM, so thrust and drag torque both follow; :meth:`set_drag` replaces the linear drag
(SIH_KDV); :meth:`set_body_accel` adds a body-frame acceleration, FRD m/s², to every step until cleared
(ArduPilot's SIM_SHOVE_*: ``body_accel += shove``). Wind is the caller's per step, as before.

**Rate loop.** Runs every physics step on the true body rates; its D term uses the angular
acceleration of the previous step (the mock's gyro is noise-free, so PX4's IMU_DGYRO_CUTOFF filter
is left out).

**Not modelled:** rotor spin-up reaction torque (J_r ω̇_r), ground effect, blade flapping, battery
sag, motor idle speed while armed, PX4's MC_YAW_TQ_CUTOFF yaw-torque filter.

**Inputs.** Non-finite thrust, rate setpoint or wind raise :class:`NonFiniteCommandError` (a
ValueError) before anything changes: the state is never corrupted. Thrust outside [0, 1] is clipped
(PX4 constrains it too); rate setpoints are not limited.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from offboard.conf import Layers, build
from offboard.frames import enu_to_ned, flu_to_frd
from offboard.vehicle import VehicleParams, vehicle_file
from sitl_mock.disturbances import DisturbanceSet
from sitl_mock.rate_control import make_rate_control, mix_quad_x

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rotors = tuple[float, float, float, float]

ZERO3: Vec3 = (0.0, 0.0, 0.0)
_SQRT_HALF = math.sqrt(0.5)

# PX4 land detector defaults (land_detector_params_mc.yaml, MulticopterLandDetector.cpp).
LAND_VZ_MAX_M_S = 0.25  #: LNDMC_Z_VEL_MAX
LAND_VXY_MAX_M_S = 1.5  #: LNDMC_XY_VEL_MAX
LAND_ROT_MAX_RAD_S = math.radians(20.0)  #: LNDMC_ROT_MAX (roll/pitch rate norm)
MPC_THR_MIN = 0.12  #: PX4 default minimum collective thrust in auto modes
_LAND_VXY2 = LAND_VXY_MAX_M_S * LAND_VXY_MAX_M_S
_LAND_ROT2 = LAND_ROT_MAX_RAD_S * LAND_ROT_MAX_RAD_S


class NonFiniteCommandError(ValueError):
    """A thrust, rate setpoint or wind value holds NaN or ±inf; the step was not taken."""


@dataclass(frozen=True, slots=True)
class MultirotorState:
    """Kinematic state of the rigid body and its rotors (NED world, FRD body)."""

    pos_ned_m: Vec3 = ZERO3
    vel_ned_m_s: Vec3 = ZERO3
    #: Attitude (w, x, y, z) rotating FRD vectors into NED; normalized on use.
    q_ned_frd: Quat = (1.0, 0.0, 0.0, 0.0)
    omega_frd_rad_s: Vec3 = ZERO3
    #: Rotor speeds ω1..ω4 in PX4 motor order, rad/s (≥ 0).
    rotor_rad_s: Rotors = (0.0, 0.0, 0.0, 0.0)


def load_vehicle(name_or_path: str | Path, sets: list[str] | tuple[str, ...] = ()) -> VehicleParams:
    """Load a vehicle file (``quad-x`` or a path) strictly, with optional ``--set`` overrides."""
    path = vehicle_file(str(name_or_path))
    layers = Layers().add_file(path).add_sets(sets)
    return build(VehicleParams, layers.data, layers)


def thrust_curve_factor(params: VehicleParams) -> float:
    """f of T/T_max = f u² + (1 − f) u that puts hover (T = m g) at u = hover_throttle."""
    h, w = params.hover_throttle, params.weight_n / params.max_thrust_n
    f = (h - w) / (h - h * h)
    if not -1e-12 <= f <= 1.0 + 1e-12:
        raise ValueError(
            f"vehicle {params.name!r}: hover_throttle {h} with m·g/max_thrust_n = {w:.4f} needs a thrust "
            f"curve factor f = {f:.4f} outside [0, 1]; choose max_thrust_n between m·g/h = "
            f"{params.weight_n / h:.3f} N and m·g/h² = {params.weight_n / (h * h):.3f} N")
    return min(max(f, 0.0), 1.0)


def torque_per_unit_n_m(params: VehicleParams) -> Vec3:
    """Body torque (N·m) per unit normalized torque, linearized at hover, per FRD axis.

    A normalized roll torque τ moves each motor command by τ/√2 (mixer), each thrust by
    (T_max/4)·s·τ/√2 with s = dT/du / (T_max/4) = 2 f h + 1 − f the curve's slope at hover, each at
    lever l/√2: K_roll = K_pitch = l T_max s / 2. Yaw moves commands by τ and torque by d/b per newton:
    K_yaw = (d/b) T_max s.
    """
    f, h = thrust_curve_factor(params), params.hover_throttle
    slope = 2.0 * f * h + 1.0 - f
    k_rp = params.arm_length_m * params.max_thrust_n * slope / 2.0
    k_y = params.drag_coeff_n_m_per_rad2_s2 / params.thrust_coeff_n_per_rad2_s2 * params.max_thrust_n * slope
    return (k_rp, k_rp, k_y)


class Multirotor:
    """A quad-X rigid body with PX4-style rate loop, motors, drag, ground contact and land detector.

    ``step(thrust_norm, rates_sp_frd_rad_s, wind_ned_m_s)`` advances by ``dt_s``; ``t_s`` counts
    simulated time from ``t0_s``. The full state is :attr:`state`; :meth:`reset` replaces it (and
    clears the rate integrators and the land detector), so a run is exactly repeatable.
    """

    __slots__ = ("_acc", "_alpha", "_body_acc", "_cmd_map", "_dist", "_inertia", "_k", "_land_s", "_landed",
                 "_mass_kg", "_motor_cmd", "_on_ground", "_rate", "_step", "_t0_s", "_thrust_scale", "_torque_sp",
                 "_touchdown_m_s", "_x", "dt_s", "params")

    def __init__(self, params: VehicleParams, *, dt_s: float = 0.001, initial: MultirotorState | None = None,
                 disturbances: DisturbanceSet | None = None, t0_s: float = 0.0) -> None:
        af = params.airframe
        if af is None:
            raise ValueError(f"vehicle {params.name!r} has no 'airframe' section, which the rigid-body "
                             "mock needs (see config/vehicles/quad-x.yaml)")
        if not 0.0 < dt_s <= 0.005:
            raise ValueError(f"dt_s must be in (0, 0.005] s for the rate loop and motor lag, got {dt_s}")
        self.params, self.dt_s = params, dt_s
        self._t0_s = t0_s
        self._dist = disturbances if disturbances is not None and disturbances.specs else None
        f = thrust_curve_factor(params)
        b, d = params.thrust_coeff_n_per_rad2_s2, params.drag_coeff_n_m_per_rad2_s2
        tau = af.motor_time_constant_s
        keep = math.exp(-dt_s / tau)
        cx, cy, cz = af.drag_coeff_frd_n_per_m_s
        ixx, iyy, izz = params.ixx_kg_m2, params.iyy_kg_m2, params.izz_kg_m2
        self._mass_kg = params.mass_kg
        self._inertia: Vec3 = (ixx, iyy, izz)
        # Constants of the hot path, unpacked in one go by step() (mass and inertia: see set_payload).
        self._k = (
            dt_s, 0.5 * dt_s * dt_s, 1.0 / params.mass_kg, params.gravity_m_s2,
            math.sqrt(params.max_thrust_n / (4.0 * b)), f, 1.0 - f,  # ω_max, curve
            keep, tau / dt_s * (1.0 - keep),  # exact lag: end-of-step and step-average factors
            b, b * params.arm_length_m * _SQRT_HALF, d, params.rotor_inertia_kg_m2,
            ixx, iyy, izz, 1.0 / ixx, 1.0 / iyy, 1.0 / izz,
            cx, cy, cz, cx == cy == cz,
            MPC_THR_MIN + 0.3 * (params.hover_throttle - MPC_THR_MIN), af.land_detect_time_s,
            *af.angular_damping_n_m_per_rad_s,
        )
        self._rate = make_rate_control(af.rate_control)
        #: Simulator knobs (module docstring), None while off: per-rotor thrust factors, the motor command
        #: map, a body-frame acceleration FRD m/s².
        self._thrust_scale: Rotors | None = None
        self._cmd_map: Callable[[float, float, float, float], Rotors] | None = None
        self._body_acc: Vec3 | None = None
        self.reset(initial if initial is not None else MultirotorState())

    # ----------------------------------------------------------------------------------- state
    def reset(self, state: MultirotorState, t0_s: float | None = None) -> None:
        """Replace the state; clears rate integrators, D-term history, land detector, disturbance noise.

        A state with z ≥ 0 starts resting on the ground (z = 0, levelled, at rest). The mass and
        inertia (:meth:`set_payload`) are parameters, not state: they are kept.
        """
        vals = (*state.pos_ned_m, *state.vel_ned_m_s, *state.q_ned_frd, *state.omega_frd_rad_s,
                *state.rotor_rad_s)
        if len(vals) != 17 or not all(math.isfinite(v) for v in vals):
            raise ValueError(f"invalid multirotor state {state!r}")
        if any(w < 0.0 for w in state.rotor_rad_s):
            raise ValueError(f"rotor speeds must be ≥ 0, got {state.rotor_rad_s}")
        qw, qx, qy, qz = state.q_ned_frd
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if not n > 0.0:
            raise ValueError("the attitude quaternion is zero")
        x = list(vals)
        x[6:10] = [qw / n, qx / n, qy / n, qz / n]
        if t0_s is not None:
            self._t0_s = t0_s
        self._step = 0
        self._x = x
        self._on_ground = x[2] >= 0.0
        if self._on_ground:
            self._settle()
        self._landed = self._on_ground
        self._land_s = 0.0
        self._alpha = ZERO3
        self._acc = ZERO3
        self._motor_cmd: Rotors = (0.0, 0.0, 0.0, 0.0)
        self._torque_sp = ZERO3
        self._touchdown_m_s = 0.0
        self._rate.reset_integral()
        self._rate.set_saturation((0, 0, 0))
        if self._dist is not None:
            self._dist.reset()  # redraw the same noise: a reset run repeats exactly

    def _settle(self) -> None:
        """Put the body at rest on the ground: z = 0, v = ω = 0, roll = pitch = 0 keeping heading."""
        x = self._x
        qw, qx, qy, qz = x[6:10]
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        x[2] = 0.0
        x[3:6] = [0.0, 0.0, 0.0]
        x[6:10] = [math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]
        x[10:13] = [0.0, 0.0, 0.0]

    # ----------------------------------------------------------------------------------- payload
    def set_payload(self, payload_kg: float, inertia_kg_m2: Vec3 | None = None) -> None:
        """Fly from now on with *payload_kg* on top of the vehicle file's mass (0: none; < 0: lighter).

        The total mass becomes m = ``params.mass_kg`` + *payload_kg* (must stay > 0) and the principal
        inertia (FRD, kg·m²) *inertia_kg_m2* if given, else the vehicle file's scaled by m / m_nominal
        (the payload has the airframe's radii of gyration). Position, velocity, attitude, body rates,
        rotor speeds, rate-loop state and the clock are untouched: the payload is assumed at rest
        relative to the body and at its centre of mass when attached or released (see the module
        docstring), so v and ω are continuous and the next :meth:`step` accelerates with the new
        m and J. The thrust curve and ω_max stay the airframe's. Kept across :meth:`reset`.
        """
        p = self.params
        mass = p.mass_kg + payload_kg
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(f"payload {payload_kg!r} kg leaves a total mass {mass!r} kg; it must stay > 0")
        if inertia_kg_m2 is None:
            scale = mass / p.mass_kg
            inertia = (p.ixx_kg_m2 * scale, p.iyy_kg_m2 * scale, p.izz_kg_m2 * scale)
        else:
            ixx, iyy, izz = (float(v) for v in inertia_kg_m2)
            if not all(math.isfinite(v) and v > 0.0 for v in (ixx, iyy, izz)):
                raise ValueError(f"inertia_kg_m2 must be three finite values > 0, got {inertia_kg_m2!r}")
            inertia = (ixx, iyy, izz)
        ixx, iyy, izz = inertia
        k = self._k
        self._k = (*k[:2], 1.0 / mass, *k[3:13], ixx, iyy, izz, 1.0 / ixx, 1.0 / iyy, 1.0 / izz, *k[19:])
        self._mass_kg = mass
        self._inertia = inertia

    # ----------------------------------------------------------------------------------- simulator knobs
    def set_thrust_scale(self, scale: Rotors | None) -> None:
        """Multiply rotor i's thrust — and with it its share of the roll / pitch torque — by ``scale[i]`` from
        the next step on, its drag (yaw) torque unchanged; None or all 1: off. PX4 SIH's SIH_T_MAX
        (T = T_MAX·u per rotor, yaw torque Q_MAX·u)."""
        if scale is not None:
            vals = tuple(float(v) for v in scale)
            if len(vals) != 4 or not all(math.isfinite(v) and v >= 0.0 for v in vals):
                raise ValueError(f"thrust scale: four finite factors >= 0, got {scale!r}")
            scale = None if vals == (1.0, 1.0, 1.0, 1.0) else (vals[0], vals[1], vals[2], vals[3])
        self._thrust_scale = scale

    @property
    def thrust_scale(self) -> Rotors:
        """Per-rotor thrust factors (1, 1, 1, 1 when off)."""
        return self._thrust_scale or (1.0, 1.0, 1.0, 1.0)

    def set_motor_command_map(self, fn: Callable[[float, float, float, float], Rotors] | None) -> None:
        """From the next step on the motors receive ``fn(u1, u2, u3, u4)`` (each in [0, 1]) instead of the
        mixer's commands (:attr:`motor_commands` stays the mixer's); None: off. ArduPilot SITL's
        SIM_ENGINE_MUL on the servos in SIM_ENGINE_FAIL."""
        self._cmd_map = fn

    def set_drag(self, drag_frd_n_per_m_s: Vec3) -> None:
        """Linear drag coefficients along body x, y, z, N/(m/s) (equal: isotropic, as PX4 SIH's SIH_KDV)."""
        cx, cy, cz = (float(v) for v in drag_frd_n_per_m_s)
        if not all(math.isfinite(v) and v >= 0.0 for v in (cx, cy, cz)):
            raise ValueError(f"drag coefficients must be finite and >= 0, got {drag_frd_n_per_m_s!r}")
        k = self._k
        self._k = (*k[:19], cx, cy, cz, cx == cy == cz, *k[23:])

    @property
    def drag_frd_n_per_m_s(self) -> Vec3:
        """Current linear drag coefficients along body x, y, z, N/(m/s)."""
        return (self._k[19], self._k[20], self._k[21])

    def set_body_accel(self, accel_frd_m_s2: Vec3 | None) -> None:
        """Add *accel_frd_m_s2* (body FRD, m/s², a force per unit mass) to every step from the next on; None:
        off. ArduPilot SITL's SIM_SHOVE_X/Y/Z (added to the body acceleration while SIM_SHOVE_TIME runs)."""
        if accel_frd_m_s2 is not None:
            ax, ay, az = (float(v) for v in accel_frd_m_s2)
            if not math.isfinite(ax + ay + az):
                raise NonFiniteCommandError(f"non-finite body acceleration {accel_frd_m_s2!r}")
            accel_frd_m_s2 = (ax, ay, az)
        self._body_acc = accel_frd_m_s2

    @property
    def body_accel_frd_m_s2(self) -> Vec3:
        """The body-frame acceleration added this step, FRD m/s² (zeros when off)."""
        return self._body_acc or ZERO3

    @property
    def mass_kg(self) -> float:
        """Current total mass, kg (the vehicle file's plus the payload)."""
        return self._mass_kg

    @property
    def payload_kg(self) -> float:
        """Current payload, kg: total mass minus the vehicle file's."""
        return self._mass_kg - self.params.mass_kg

    @property
    def inertia_kg_m2(self) -> Vec3:
        """Current principal inertia (Ixx, Iyy, Izz) about body FRD, kg·m²."""
        return self._inertia

    def reset_rate_integral(self) -> None:
        """Clear the rate-loop integrators (PX4 does so while disarmed)."""
        self._rate.reset_integral()

    @property
    def state(self) -> MultirotorState:
        x = self._x
        return MultirotorState((x[0], x[1], x[2]), (x[3], x[4], x[5]), (x[6], x[7], x[8], x[9]),
                               (x[10], x[11], x[12]), (x[13], x[14], x[15], x[16]))

    @property
    def t_s(self) -> float:
        """Simulated time, s (t0_s + steps · dt_s, no accumulated rounding)."""
        return self._t0_s + self._step * self.dt_s

    @property
    def pos_ned_m(self) -> Vec3:
        return (self._x[0], self._x[1], self._x[2])

    @property
    def vel_ned_m_s(self) -> Vec3:
        return (self._x[3], self._x[4], self._x[5])

    @property
    def q_ned_frd(self) -> Quat:
        return (self._x[6], self._x[7], self._x[8], self._x[9])

    @property
    def omega_frd_rad_s(self) -> Vec3:
        return (self._x[10], self._x[11], self._x[12])

    @property
    def gyro_frd_rad_s(self) -> Vec3:
        """What the autopilot's gyro reads after its filter (ArduPilot INS_GYRO_FILTER, when the rate
        loop has one), FRD rad/s; the true body rates otherwise."""
        g = getattr(self._rate, "gyro", None)
        return g if g is not None else (self._x[10], self._x[11], self._x[12])

    @property
    def rotor_rad_s(self) -> Rotors:
        return (self._x[13], self._x[14], self._x[15], self._x[16])

    @property
    def on_ground(self) -> bool:
        """True while resting on the ground (physical contact)."""
        return self._on_ground

    @property
    def landed(self) -> bool:
        """PX4-like land-detector output (see module docstring)."""
        return self._landed

    @property
    def accel_ned_m_s2(self) -> Vec3:
        """Kinematic acceleration over the last step, NED m/s² (0 while resting)."""
        return self._acc

    @property
    def specific_force_frd_m_s2(self) -> Vec3:
        """What an accelerometer reads: Rᵀ(a − g), body FRD m/s² (−g on z when level and still)."""
        ax, ay, az = self._acc
        az -= self.params.gravity_m_s2
        w, x, y, z = self._x[6:10]
        # Rᵀ v: rotate by the conjugate quaternion.
        return (ax * (1 - 2 * (y * y + z * z)) + ay * 2 * (x * y + w * z) + az * 2 * (x * z - w * y),
                ax * 2 * (x * y - w * z) + ay * (1 - 2 * (x * x + z * z)) + az * 2 * (y * z + w * x),
                ax * 2 * (x * z + w * y) + ay * 2 * (y * z - w * x) + az * (1 - 2 * (x * x + y * y)))

    @property
    def motor_commands(self) -> Rotors:
        """Mixer output of the last step, 0..1 per motor (PX4 actuator_motors)."""
        return self._motor_cmd

    @property
    def torque_sp_norm(self) -> Vec3:
        """Rate-controller output of the last step, normalized torque FRD (PX4 vehicle_torque_setpoint)."""
        return self._torque_sp

    @property
    def touchdown_speed_m_s(self) -> float:
        """Downward speed at the last touchdown, m/s (0 if none), for a caller to judge a crash."""
        return self._touchdown_m_s

    @property
    def applied_disturbance(self) -> tuple[float, float, float, float, float, float]:
        """The disturbance channels (x, y, z ENU m/s²; roll, pitch, yaw FLU rad/s²) that acted
        during the last step — evaluated at that step's start time with that step's noise, exactly
        as :meth:`step` did; zeros before the first step or without disturbances."""
        if self._dist is None or self._step == 0:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        v = self._dist.at(self._t0_s + (self._step - 1) * self.dt_s)
        return (v[0], v[1], v[2], v[3], v[4], v[5])

    @property
    def rate_integral(self) -> Vec3:
        return self._rate.integral

    @property
    def hover_rotor_rad_s(self) -> float:
        """Rotor speed at which the four rotors together carry the weight (current mass), rad/s."""
        p = self.params
        return math.sqrt(self._mass_kg * p.gravity_m_s2 / (4.0 * p.thrust_coeff_n_per_rad2_s2))

    @property
    def max_rotor_rad_s(self) -> float:
        """ω_max with b ω_max² = max_thrust_n / 4, rad/s."""
        return self._k[4]

    def hover_state(self, pos_ned_m: Vec3, yaw_rad: float = 0.0) -> MultirotorState:
        """A level state at *pos_ned_m*, heading *yaw_rad*, at rest, rotors at hover speed."""
        w = self.hover_rotor_rad_s
        return MultirotorState(pos_ned_m=pos_ned_m, q_ned_frd=(math.cos(0.5 * yaw_rad), 0.0, 0.0,
                                                              math.sin(0.5 * yaw_rad)),
                               rotor_rad_s=(w, w, w, w))

    # ----------------------------------------------------------------------------------- step
    def run(self, duration_s: float, thrust_norm: float, rates_sp_frd_rad_s: Vec3 = ZERO3,
            wind_ned_m_s: Vec3 | None = None) -> None:
        """Hold one command for round(duration_s / dt_s) steps."""
        for _ in range(round(duration_s / self.dt_s)):
            self.step(thrust_norm, rates_sp_frd_rad_s, wind_ned_m_s)

    def step(self, thrust_norm: float, rates_sp_frd_rad_s: Vec3, wind_ned_m_s: Vec3 | None = None) -> None:
        """Advance one step with normalized thrust (0..1) and body-rate setpoint (FRD, rad/s) held."""
        rx, ry, rz = rates_sp_frd_rad_s
        # One isfinite on the sum: NaN or ±inf anywhere makes it non-finite (so do absurd ~1e308 values).
        if not math.isfinite(thrust_norm + rx + ry + rz):
            raise NonFiniteCommandError(
                f"non-finite command: thrust {thrust_norm!r}, rates {rates_sp_frd_rad_s!r}")
        if wind_ned_m_s is not None:
            wnx, wny, wnz = wind_ned_m_s
            if not math.isfinite(wnx + wny + wnz):
                raise NonFiniteCommandError(f"non-finite wind {wind_ned_m_s!r}")
        else:
            wnx = wny = wnz = 0.0
        thr = 0.0 if thrust_norm < 0.0 else (1.0 if thrust_norm > 1.0 else thrust_norm)
        (h, hh2, m_inv, g, w_max, f, f1, keep, avg, b, bl, d, jr, ixx, iyy, izz, jx_inv, jy_inv, jz_inv,
         cx, cy, cz, drag_iso, low_thr, land_time, kwx, kwy, kwz) = self._k
        x = self._x
        px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, o1, o2, o3, o4 = x
        on_ground = self._on_ground

        # --- rate loop + mixer (PX4 mc_rate_control + control_allocator, airmode off)
        rate = self._rate
        torque = self._torque_sp = rate.update((wx, wy, wz), rates_sp_frd_rad_s, self._alpha, h,
                                               self._landed or on_ground)
        tr, tp, ty = torque
        cmd, sat = mix_quad_x(tr, tp, ty, thr)
        rate.set_saturation(sat)
        self._motor_cmd = cmd
        u1, u2, u3, u4 = cmd if self._cmd_map is None else self._cmd_map(*cmd)

        # --- motors: ω_cmd = ω_max √(f u² + (1 − f) u), exact first-order lag
        c1 = w_max * math.sqrt(u1 * (f * u1 + f1))
        c2 = w_max * math.sqrt(u2 * (f * u2 + f1))
        c3 = w_max * math.sqrt(u3 * (f * u3 + f1))
        c4 = w_max * math.sqrt(u4 * (f * u4 + f1))
        e1, e2, e3, e4 = o1 - c1, o2 - c2, o3 - c3, o4 - c4
        m1, m2, m3, m4 = c1 + e1 * avg, c2 + e2 * avg, c3 + e3 * avg, c4 + e4 * avg  # step averages
        o1, o2, o3, o4 = c1 + e1 * keep, c2 + e2 * keep, c3 + e3 * keep, c4 + e4 * keep
        s1, s2, s3, s4 = m1 * m1, m2 * m2, m3 * m3, m4 * m4
        ts = self._thrust_scale
        # t_i: the thrust-producing squares (SIH_T_MAX scales thrust, not the drag torque d ω²).
        t1, t2, t3, t4 = (s1, s2, s3, s4) if ts is None else (s1 * ts[0], s2 * ts[1], s3 * ts[2], s4 * ts[3])
        thrust = b * (t1 + t2 + t3 + t4)

        # --- rotation matrix R (FRD → NED) at the step start
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz, wx_, wy_, wz_ = qx * qy, qx * qz, qy * qz, qw * qx, qw * qy, qw * qz
        r00, r01, r02 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz_), 2.0 * (xz + wy_)
        r10, r11, r12 = 2.0 * (xy + wz_), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx_)
        r20, r21, r22 = 2.0 * (xz - wy_), 2.0 * (yz + wx_), 1.0 - 2.0 * (xx + yy)

        # --- forces (NED, divided by m) and disturbances
        ax, ay, az = -thrust * r02 * m_inv, -thrust * r12 * m_inv, g - thrust * r22 * m_inv
        if cx or cy or cz:
            ux, uy, uz = vx - wnx, vy - wny, vz - wnz
            if drag_iso:
                k_ = cx * m_inv
                ax, ay, az = ax - k_ * ux, ay - k_ * uy, az - k_ * uz
            else:
                bx = -cx * (r00 * ux + r10 * uy + r20 * uz) * m_inv
                by = -cy * (r01 * ux + r11 * uy + r21 * uz) * m_inv
                bz = -cz * (r02 * ux + r12 * uy + r22 * uz) * m_inv
                ax += r00 * bx + r01 * by + r02 * bz
                ay += r10 * bx + r11 * by + r12 * bz
                az += r20 * bx + r21 * by + r22 * bz
        if self._body_acc is not None:  # a body-frame push (SIM_SHOVE_*), rotated into NED
            bx, by, bz = self._body_acc
            ax += r00 * bx + r01 * by + r02 * bz
            ay += r10 * bx + r11 * by + r12 * bz
            az += r20 * bx + r21 * by + r22 * bz
        dax = day = daz = 0.0  # disturbance angular acceleration, FRD
        if self._dist is not None:
            dist = self._dist
            dist.begin_step()
            dv = dist.at(self.t_s)
            # Force = m·a and torque = J·α, so both enter divided back: as accelerations.
            fx, fy, fz = enu_to_ned((dv[0], dv[1], dv[2]))
            ax, ay, az = ax + fx, ay + fy, az + fz
            dax, day, daz = flu_to_frd((dv[3], dv[4], dv[5]))

        # --- ground contact: resting until the net force points up (−z)
        if on_ground and az >= 0.0:
            x[13:17] = [o1, o2, o3, o4]
            self._alpha = ZERO3
            self._acc = ZERO3
            self._step += 1
            self._update_land_detector(thr, True, low_thr, land_time, h)
            return
        self._on_ground = False

        # --- rotational dynamics: J ω̇ = τ − K_ω ω − ω × (J ω + h_r) + J α_dist
        hr = -jr * (m1 + m2 - m3 - m4)
        hx, hy, hz = ixx * wx, iyy * wy, izz * wz + hr
        dwx = (bl * (-t1 + t2 + t3 - t4) - kwx * wx - (wy * hz - wz * hy)) * jx_inv + dax
        dwy = (bl * (t1 - t2 + t3 - t4) - kwy * wy - (wz * hx - wx * hz)) * jy_inv + day
        dwz = (d * (s1 + s2 - s3 - s4) - kwz * wz - (wx * hy - wy * hx)) * jz_inv + daz
        wx, wy, wz = wx + h * dwx, wy + h * dwy, wz + h * dwz
        self._alpha = (dwx, dwy, dwz)

        # --- attitude: q ← q ⊗ exp(½ ω h) with the new ω (semi-implicit), renormalized
        n = math.sqrt(wx * wx + wy * wy + wz * wz)
        if n > 1e-12:
            half = 0.5 * n * h
            cs, sn = math.cos(half), math.sin(half) / n
        else:
            cs, sn = 1.0, 0.5 * h
        dx, dy, dz = wx * sn, wy * sn, wz * sn
        qw, qx, qy, qz = (qw * cs - qx * dx - qy * dy - qz * dz, qw * dx + qx * cs + qy * dz - qz * dy,
                          qw * dy - qx * dz + qy * cs + qz * dx, qw * dz + qx * dy - qy * dx + qz * cs)
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n

        # --- translation under the step's constant acceleration (exact for constant force)
        px, py, pz = px + vx * h + ax * hh2, py + vy * h + ay * hh2, pz + vz * h + az * hh2
        vx, vy, vz = vx + ax * h, vy + ay * h, vz + az * h
        self._acc = (ax, ay, az)
        self._x = [px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, o1, o2, o3, o4]
        self._step += 1
        if pz >= 0.0:  # touchdown: stop on the ground, no bounce
            self._touchdown_m_s = vz
            self._on_ground = True
            self._settle()
            self._alpha = ZERO3
            self._acc = ZERO3
            self._update_land_detector(thr, True, low_thr, land_time, h)
        elif (thr <= low_thr and abs(vz) < LAND_VZ_MAX_M_S and vx * vx + vy * vy < _LAND_VXY2
              and wx * wx + wy * wy < _LAND_ROT2):
            self._update_land_detector(thr, True, low_thr, land_time, h)  # the land conditions hold
        else:  # the in-air case of _update_land_detector, inline (the common one)
            self._land_s = 0.0
            self._landed = False

    def _update_land_detector(self, thr: float, on_ground: bool, low_thr: float, land_time: float,
                              h: float) -> None:
        if not on_ground:
            x = self._x
            if not (thr <= low_thr and abs(x[5]) < LAND_VZ_MAX_M_S and x[3] * x[3] + x[4] * x[4] < _LAND_VXY2
                    and x[10] * x[10] + x[11] * x[11] < _LAND_ROT2):
                self._land_s = 0.0
                self._landed = False
                return
        if not self._landed:
            self._land_s += h
            if self._land_s >= land_time - 1e-12:
                self._landed = True
