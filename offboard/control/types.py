"""State, reference and output types of the control core.

Frame inside the law (the paper's, z up): world **ENU** (x east, y north, z up), body **FLU**
(x forward, y left, z up); attitude as ZYX Euler angles (roll φ, pitch θ, yaw ψ) of FLU in ENU, so
the thrust direction is R e3 = (cφ sθ cψ + sφ sψ, cφ sθ sψ − sφ cψ, cφ cθ) as in paper eq. 1.
NED/FRD values from MAVLink are converted in :mod:`offboard.frames` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.frames import wrap_pi

Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]

__all__ = ["ZERO3", "ZERO6", "ControlOutput", "ControlSignals", "NonFiniteInputError", "Reference", "Vec3",
           "Vec6", "VehicleState", "require_finite", "wrap_pi"]

ZERO3: Vec3 = (0.0, 0.0, 0.0)
ZERO6: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class NonFiniteInputError(ValueError):
    """A state or reference handed to a controller holds NaN or ±inf; no command is produced."""


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Measured vehicle state in the paper's frame (ENU/FLU, ZYX Euler)."""

    pos_enu_m: Vec3
    vel_enu_m_s: Vec3
    #: (φ, θ, ψ) roll, pitch, yaw, rad.
    euler_rad: Vec3
    #: (φ̇, θ̇, ψ̇) Euler-angle rates (not body rates), rad/s.
    euler_rate_rad_s: Vec3
    #: Ω = ω1 − ω2 + ω3 − ω4 (paper eq. 1 gyroscopic term), rad/s; 0 when unknown (ndo-sbc.md §6.5).
    rotor_gyro_rad_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Reference:
    """Position/yaw reference with feed-forward derivatives (ENU)."""

    pos_enu_m: Vec3
    yaw_rad: float
    vel_enu_m_s: Vec3 = ZERO3
    acc_enu_m_s2: Vec3 = ZERO3
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0


@dataclass(frozen=True, slots=True)
class ControlSignals:
    """Internal signals of one step, per channel in :data:`~offboard.control.config.CHANNELS` order.

    Entries that a controller does not have (e.g. the PID has no sliding surface, rate-output mode
    has no attitude observer) are 0.0, never NaN, so every log stays valid JSON.
    """

    #: r, ṙ, r̈ fed to each channel (after the prefilter / command filter), channel units.
    ref: Vec6
    ref_rate: Vec6
    ref_acc: Vec6
    #: e1 = x − r (yaw wrapped to (−π, π]), e2 = ẋ − α, s = k e1 + e2.
    e1: Vec6
    e2: Vec6
    s: Vec6
    #: Adaptive bound δ̂ and observer estimate d̂ (m/s² on x, y, z; rad/s² on attitude).
    delta_hat: Vec6
    d_hat: Vec6
    #: Unfiltered desired roll/pitch from paper eq. 2 and the yaw reference, rad.
    euler_desired_rad: Vec3
    #: Virtual inputs (ux, uy) commanded (after tilt limit) and realized from the measured attitude.
    u_xy_cmd: tuple[float, float]
    u_xy_applied: tuple[float, float]
    #: Thrust demanded by the z channel before limits, N.
    thrust_demand_n: float
    #: Which limits were active this step.
    thrust_saturated: bool
    tilt_saturated: bool
    attitude_saturated: bool
    #: Horizontal drag coefficient D̂ of the channel model f = −D̂ v, 1/s (0: no drag model).
    drag_1_s: float = 0.0


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One step's command.

    ``thrust_n`` is the collective thrust along body +z (FLU), after limits; ``thrust_norm`` the
    same through the thrust model, in [0, 1]. ``body_rates_flu_rad_s`` (p, q, r) is the offboard
    rate setpoint (stage 1 of the attitude backstepping, ndo-sbc.md §7). ``u_attitude`` is
    (u2, u3, u4) of paper eq. 1 — u2, u3 are rotor-force differences in N (torque = l·u), u4 is the
    yaw torque in N·m — or None when the controller runs in rate-output mode.
    """

    thrust_n: float
    thrust_norm: float
    body_rates_flu_rad_s: Vec3
    u_attitude: Vec3 | None
    signals: ControlSignals


def require_finite(state: VehicleState, ref: Reference) -> None:
    """Raise :class:`NonFiniteInputError` naming the first non-finite field."""
    # Fast path (every control step): one isfinite on the sum of all fields — NaN or ±inf anywhere
    # makes it non-finite. Anything else (a huge sum, a field that is not a tuple of floats) takes
    # the field-by-field check below, which alone decides what is raised.
    try:
        vec = (state.pos_enu_m + state.vel_enu_m_s + state.euler_rad + state.euler_rate_rad_s
               + ref.pos_enu_m + ref.vel_enu_m_s + ref.acc_enu_m_s2)
        if type(vec) is tuple and math.isfinite(sum(vec) + state.rotor_gyro_rad_s + ref.yaw_rad
                                                + ref.yaw_rate_rad_s + ref.yaw_acc_rad_s2):
            return
    except TypeError:
        pass
    for obj in (state, ref):
        for name in obj.__slots__:  # type: ignore[attr-defined]
            value = getattr(obj, name)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not math.isfinite(v):
                    raise NonFiniteInputError(f"{type(obj).__name__}.{name} is not finite: {value!r}")
