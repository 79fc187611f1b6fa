"""Typed controller configuration. Values live in ``config/controllers/*.yaml``, not here.

Resolution order (see :func:`offboard.controller_files.controller_layers`): ``defaults.yaml`` → the
variant's file (``robust.yaml``, ``paper.yaml``, ``sbc.yaml``, ``pid.yaml``) → the scenario or
mission file → ``--set`` overrides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final, Literal

from offboard.conf import bounds
from offboard.vehicle import VehicleParams

#: The six second-order channels of the paper (eq. 4), in the paper's frame (ENU world, ZYX Euler).
CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")

#: ``autopilot``: no law of this project — the autopilot's own position control flies the reference (the daemon's
#: AutopilotOutput); :func:`offboard.control.factory.make_controller` refuses it.
Variant = Literal["robust", "paper", "sbc", "pid", "autopilot"]
AUTOPILOT_VARIANT: Final = "autopilot"


@dataclass(frozen=True, slots=True)
class ChannelGains:
    """Gains of one sliding-backstepping channel (paper eqs. 10-18) and its observer (eqs. 5-9)."""

    c: float = field(metadata=bounds(gt=0))  #: stage-1 gain, 1/s
    k: float = field(metadata=bounds(gt=0))  #: sliding-surface weight s = k e1 + e2, 1/s
    h: float = field(metadata=bounds(gt=0))  #: reaching gain on s, 1/s
    gamma: float = field(metadata=bounds(ge=0))  #: adaptation rate of δ̂
    a: float = field(metadata=bounds(gt=0))  #: observer gain L = a, 1/s
    #: ε of sat(s/ε) / tanh(s/ε), in the unit of s (m/s or rad/s); unused with ``sign``.
    boundary_width: float = field(metadata=bounds(gt=0))


@dataclass(frozen=True, slots=True)
class Gains:
    x: ChannelGains
    y: ChannelGains
    z: ChannelGains
    roll: ChannelGains
    pitch: ChannelGains
    yaw: ChannelGains

    def of(self, channel: str) -> ChannelGains:
        return getattr(self, channel)  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class AdaptationConfig:
    """Adaptive bound δ̂: paper law δ̂̇ = γ|s|, plus optional robust modifications.

    With everything off this is exactly the paper's law. ``dead_zone``: no adaptation while
    |s| < dead_zone. ``leakage``: σ-modification δ̂̇ = γ(|s| − σ δ̂). ``delta_max``: projection onto
    [0, δ_max] (null: unbounded). ``freeze_on_saturation``: δ̂ held while the channel's input saturates.
    """

    dead_zone: float = field(metadata=bounds(ge=0))
    leakage: float = field(metadata=bounds(ge=0))
    delta_max: float | None = field(metadata=bounds(gt=0))
    freeze_on_saturation: bool
    initial: float = field(metadata=bounds(ge=0))


@dataclass(frozen=True, slots=True)
class FilterConfig:
    """A critically damped second-order filter (ζ = 1) of natural frequency ω_n."""

    enabled: bool
    omega_n_rad_s: float = field(metadata=bounds(gt=0))


@dataclass(frozen=True, slots=True)
class VelocityFilterConfig:
    """The velocity the law is fed, made consistent with the estimated position
    (:mod:`offboard.control.velocity_filter`): ``omega_rad_s`` is the crossover below which the
    velocity comes from the position's derivative."""

    enabled: bool
    omega_rad_s: float = field(metadata=bounds(gt=0, le=50))


@dataclass(frozen=True, slots=True)
class DragConfig:
    """Linear aerodynamic drag in the x, y channels' model f = −D̂ v (offboard/control/drag.py).

    ``initial_1_s``: D̂ at the start, 1/s (null: the model's airframe drag over its mass, or 0 without
    an airframe). ``adaptive``: learn D̂ from the observer's residual, D̂̇ = −γ (d̂ₓ vₓ + d̂ᵧ vᵧ), only
    while the horizontal speed exceeds ``min_speed_m_s``, projected onto [0, ``max_1_s``]."""

    enabled: bool
    initial_1_s: float | None = field(metadata=bounds(ge=0))
    adaptive: bool
    #: γ, s/m² (D̂ in 1/s, d̂ in m/s², v in m/s).
    gain_s_m2: float = field(metadata=bounds(ge=0))
    min_speed_m_s: float = field(metadata=bounds(ge=0))
    max_1_s: float = field(metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        if self.initial_1_s is not None and self.initial_1_s > self.max_1_s:
            raise ValueError(f"initial_1_s ({self.initial_1_s}) must not exceed max_1_s ({self.max_1_s})")


#: Where a configuration does not name it: no drag in the model, as before it existed (old recordings
#: replay bit for bit). ``config/controllers/defaults.yaml`` sets it.
DRAG_ABSENT = DragConfig(enabled=False, initial_1_s=0.0, adaptive=False, gain_s_m2=0.0, min_speed_m_s=0.0,
                         max_1_s=1.0)


#: The filter's setting where a configuration does not name it: off, as in the versions before it
#: existed, so their recordings replay bit for bit. ``config/controllers/defaults.yaml`` sets it.
VELOCITY_FILTER_ABSENT = VelocityFilterConfig(enabled=False, omega_rad_s=2.0)


@dataclass(frozen=True, slots=True)
class LimitsConfig:
    """Physical limits. ``enabled: false`` (paper variant) keeps only the NaN-safety guards.

    A null limit is taken from the vehicle model: thrust from ``max_thrust_n``; u2, u3 from one
    rotor's full thrust (``max_thrust_n/4``); u4 from the drag ratio ``d/b · max_thrust_n/2``.
    """

    enabled: bool
    min_thrust_n: float = field(metadata=bounds(ge=0))
    max_thrust_n: float | None = field(metadata=bounds(gt=0))
    max_tilt_rad: float = field(metadata=bounds(gt=0, lt=math.pi / 2))
    max_roll_rate_rad_s: float = field(metadata=bounds(gt=0))
    max_pitch_rate_rad_s: float = field(metadata=bounds(gt=0))
    max_yaw_rate_rad_s: float = field(metadata=bounds(gt=0))
    max_u_roll_pitch_n: float | None = field(metadata=bounds(gt=0))
    max_u_yaw_n_m: float | None = field(metadata=bounds(gt=0))
    #: Floor of the collective thrust while the law flies, as a fraction of the model's weight m·g
    #: (the floor used is the larger of this and ``min_thrust_n``). At zero thrust a quadrotor has no
    #: roll / pitch authority (its mixer can only cut motors); PX4 keeps MPC_THR_MIN (0.12 of full
    #: throttle, 0.24 of the weight at hover 0.5), ArduCopter MOT_SPIN_MIN. 0 where a configuration
    #: does not name it (recordings of before replay as flown).
    min_thrust_of_weight: float = field(default=0.0, metadata=bounds(ge=0, lt=1))

    def thrust_floor_n(self, weight_n: float) -> float:
        """The collective-thrust floor in N for a vehicle of *weight_n* (N)."""
        return max(self.min_thrust_n, self.min_thrust_of_weight * weight_n)


@dataclass(frozen=True, slots=True)
class PidConfig:
    """Cascaded baseline in the style of PX4 mc_pos_control + mc_att_control + mc_rate_control.

    Position P → velocity PID → acceleration → thrust vector (tilt-limited) → attitude P →
    body-rate PID → angular acceleration × inertia. Outer-loop values are PX4's defaults
    (MPC_XY_P, MPC_XY_VEL_*_ACC, MPC_Z_*, MC_*_P); the rate loop is in physical units.
    """

    pos_p_xy: float = field(metadata=bounds(ge=0))  #: MPC_XY_P, 1/s
    pos_p_z: float = field(metadata=bounds(ge=0))  #: MPC_Z_P, 1/s
    vel_p_xy: float = field(metadata=bounds(ge=0))  #: MPC_XY_VEL_P_ACC, 1/s
    vel_i_xy: float = field(metadata=bounds(ge=0))  #: MPC_XY_VEL_I_ACC, 1/s²
    vel_d_xy: float = field(metadata=bounds(ge=0))  #: MPC_XY_VEL_D_ACC, -
    vel_p_z: float = field(metadata=bounds(ge=0))  #: MPC_Z_VEL_P_ACC
    vel_i_z: float = field(metadata=bounds(ge=0))  #: MPC_Z_VEL_I_ACC
    vel_d_z: float = field(metadata=bounds(ge=0))  #: MPC_Z_VEL_D_ACC
    max_vel_xy_m_s: float = field(metadata=bounds(gt=0))  #: MPC_XY_VEL_MAX
    max_vel_up_m_s: float = field(metadata=bounds(gt=0))  #: MPC_Z_VEL_MAX_UP
    max_vel_down_m_s: float = field(metadata=bounds(gt=0))  #: MPC_Z_VEL_MAX_DN
    max_int_acc_m_s2: float = field(metadata=bounds(gt=0))  #: velocity-integrator clamp
    att_p_roll_pitch: float = field(metadata=bounds(gt=0))  #: MC_ROLL_P / MC_PITCH_P, 1/s
    att_p_yaw: float = field(metadata=bounds(gt=0))  #: MC_YAW_P, 1/s
    rate_p_roll_pitch: float = field(metadata=bounds(ge=0))  #: rad/s² per rad/s
    rate_i_roll_pitch: float = field(metadata=bounds(ge=0))  #: rad/s² per rad
    rate_d_roll_pitch: float = field(metadata=bounds(ge=0))  #: rad/s² per rad/s²
    rate_p_yaw: float = field(metadata=bounds(ge=0))
    rate_i_yaw: float = field(metadata=bounds(ge=0))
    max_rate_int_rad_s2: float = field(metadata=bounds(gt=0))


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """Everything a controller needs; ``model`` is the controller's belief about the vehicle."""

    variant: Variant
    ndo_enabled: bool
    switching: Literal["sign", "sat", "tanh"]
    gains: Gains
    adaptation: AdaptationConfig
    #: Shapes φd, θd into value, rate and acceleration for the attitude channels (ndo-sbc.md §6.1).
    command_filter: FilterConfig
    #: Shapes step references r into r, ṙ, r̈ (ndo-sbc.md §6.7); off: references used as given.
    prefilter: FilterConfig
    limits: LimitsConfig
    #: Normalized thrust from u1: ``hover`` = hover_throttle·u1/(m g) (PX4's own map), ``max`` = u1/T_max,
    #: ``curve`` = PX4's THR_MDL_FAC thrust curve through the hover point (offboard/control/thrust_model.py).
    thrust_model: Literal["hover", "max", "curve"]
    #: Rate-output mode: first-order lag (s) of the thrust the rotors deliver after a new setpoint
    #: (the motor time constant); the z observer is fed that thrust, not the one just sent. 0: off.
    thrust_lag_s: float = field(metadata=bounds(ge=0))
    pid: PidConfig
    model: VehicleParams
    #: Velocity made consistent with the estimated position before the law sees it (daemon and replay).
    velocity_filter: VelocityFilterConfig = VELOCITY_FILTER_ABSENT
    #: Linear drag in the x, y channels' model (rate-output mode; the paper's plant has none).
    drag: DragConfig = DRAG_ABSENT
    #: x, y use the thrust per mass the z observer says acts (u1/m + d̂_z/cos tilt), not the one sent:
    #: a thrust-model error is then not a gain error on x, y. Off where a configuration does not name it.
    xy_thrust_from_observer: bool = False

    def __post_init__(self) -> None:
        if not self.command_filter.enabled:
            raise ValueError("command_filter.enabled must be true: the attitude channels need φd, θd "
                             "derivatives, which only the command filter provides")
