"""Vehicle parameters shared by the plants and by the controller's model of the vehicle.

The same dataclass describes the *plant* (what is simulated) and the controller's *model* of it
(what the law believes), so model mismatch is a matter of configuration. Symbols follow the paper
(eq. 1, Table 1): ``b`` is the rotor thrust coefficient, ``d`` the rotor drag-torque coefficient.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from offboard.conf import bounds, config_file


@dataclass(frozen=True, slots=True)
class RateControlGains:
    """Body-rate PID of the mock's inner loop, per FRD axis: PX4 ``mc_rate_control`` or ArduPilot ``AC_PID``.

    Each field is a (roll, pitch, yaw) triple about the body FRD axes. The output is a *normalized*
    torque (−1..1 per axis, the mixer's input), so P and FF are in normalized torque per rad/s,
    I in normalized torque per rad (per rad/s·s), D in normalized torque per rad/s². PX4 names:
    MC_ROLLRATE_P/I/D/FF, MC_PITCHRATE_*, MC_YAWRATE_*, MC_RR/PR/YR_INT_LIM (with MC_*RATE_K = 1);
    ArduPilot names: ATC_RAT_RLL/PIT/YAW_P/I/D/FF/IMAX/FLTT/FLTE/FLTD and INS_GYRO_FILTER
    (:mod:`sitl_mock.rate_control` states both structures).
    """

    p: tuple[float, float, float] = field(metadata=bounds(ge=0))
    i: tuple[float, float, float] = field(metadata=bounds(ge=0))
    d: tuple[float, float, float] = field(metadata=bounds(ge=0))
    ff: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0))
    #: Integrator limit, normalized torque (PX4 MC_RR_INT_LIM etc., default 0.3).
    int_lim: tuple[float, float, float] = field(default=(0.3, 0.3, 0.3), metadata=bounds(ge=0))
    #: First-order low-pass on the yaw torque output, Hz (PX4 MC_YAW_TQ_CUTOFF; 0: off).
    yaw_torque_cutoff_hz: float = field(default=0.0, metadata=bounds(ge=0))
    #: First-order low-pass on the rate error per axis, Hz (ArduPilot ATC_RAT_*_FLTE; 0: off).
    error_cutoff_hz: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0))
    #: ``px4``: D on the measured angular acceleration, I faded with the error (PX4 rate_control.cpp);
    #: ``ardupilot``: AC_PID::update_all — filtered target, filtered error, D on the filtered error's
    #: derivative, I on the filtered error, on a low-passed gyro.
    style: Literal["px4", "ardupilot"] = "px4"
    #: ``ardupilot`` only: first-order low-pass on the rate target per axis, Hz (ATC_RAT_*_FLTT; 0: off).
    target_cutoff_hz: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0))
    #: ``ardupilot`` only: first-order low-pass on the D term's derivative per axis, Hz (ATC_RAT_*_FLTD; 0: off).
    derivative_cutoff_hz: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0))
    #: ``ardupilot`` only: 2-pole Butterworth low-pass on the gyro the loop reads, Hz (INS_GYRO_FILTER; 0: off).
    gyro_cutoff_hz: float = field(default=0.0, metadata=bounds(ge=0))

    def __post_init__(self) -> None:
        if self.style == "px4" and (any(self.target_cutoff_hz) or any(self.derivative_cutoff_hz)
                                    or self.gyro_cutoff_hz):
            raise ValueError("target_cutoff_hz, derivative_cutoff_hz and gyro_cutoff_hz belong to style "
                             "'ardupilot' (ArduPilot's AC_PID); the 'px4' rate loop has none of them")
        if self.style == "ardupilot" and self.yaw_torque_cutoff_hz:
            raise ValueError("yaw_torque_cutoff_hz is PX4's MC_YAW_TQ_CUTOFF; style 'ardupilot' has none")


@dataclass(frozen=True, slots=True)
class Airframe:
    """What the rigid-body mock (:mod:`sitl_mock.multirotor`) needs beyond :class:`VehicleParams`."""

    #: First-order lag of each rotor's speed toward its commanded speed, s.
    motor_time_constant_s: float = field(metadata=bounds(gt=0))
    #: Linear aerodynamic drag per body FRD axis, N per m/s of air-relative velocity.
    drag_coeff_frd_n_per_m_s: tuple[float, float, float] = field(metadata=bounds(ge=0))
    rate_control: RateControlGains
    #: Time the land-detector conditions must hold before ``landed`` (PX4 LNDMC_TRIG_TIME), s.
    land_detect_time_s: float = field(default=1.0, metadata=bounds(ge=0))
    #: Aerodynamic damping moment −K ω per body FRD axis, N·m per rad/s (PX4 SIH_KDW; 0: none).
    angular_damping_n_m_per_rad_s: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0))


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Rigid-body, rotor and thrust-map parameters (SI units, paper's frame: z up)."""

    name: str
    mass_kg: float = field(metadata=bounds(gt=0))
    arm_length_m: float = field(metadata=bounds(gt=0))
    #: b: rotor thrust per squared rotor speed, N/(rad/s)².
    thrust_coeff_n_per_rad2_s2: float = field(metadata=bounds(gt=0))
    #: d: rotor drag torque per squared rotor speed, N·m/(rad/s)².
    drag_coeff_n_m_per_rad2_s2: float = field(metadata=bounds(gt=0))
    ixx_kg_m2: float = field(metadata=bounds(gt=0))
    iyy_kg_m2: float = field(metadata=bounds(gt=0))
    izz_kg_m2: float = field(metadata=bounds(gt=0))
    #: Jr: rotor + propeller inertia about the rotor axis, kg·m².
    rotor_inertia_kg_m2: float = field(metadata=bounds(ge=0))
    gravity_m_s2: float = field(metadata=bounds(gt=0))
    #: Collective thrust at full throttle (normalized thrust 1), N.
    max_thrust_n: float = field(metadata=bounds(gt=0))
    #: Normalized thrust that holds hover (PX4's MPC_THR_HOVER), 0..1.
    hover_throttle: float = field(metadata=bounds(gt=0, lt=1))
    #: Rigid-body mock airframe (motor lag, drag, rate-loop gains); None for the paper's plant only.
    airframe: Airframe | None = None

    def __post_init__(self) -> None:
        if self.max_thrust_n <= self.weight_n:
            raise ValueError(f"max_thrust_n ({self.max_thrust_n} N) must exceed the weight "
                             f"m·g = {self.weight_n:.3f} N or the vehicle cannot hover")

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    # Paper eq. 1 coefficients.
    @property
    def a1(self) -> float:
        return (self.iyy_kg_m2 - self.izz_kg_m2) / self.ixx_kg_m2

    @property
    def a2(self) -> float:
        return self.rotor_inertia_kg_m2 / self.ixx_kg_m2

    @property
    def a3(self) -> float:
        return (self.izz_kg_m2 - self.ixx_kg_m2) / self.iyy_kg_m2

    @property
    def a4(self) -> float:
        return -self.rotor_inertia_kg_m2 / self.iyy_kg_m2

    @property
    def a5(self) -> float:
        return (self.ixx_kg_m2 - self.iyy_kg_m2) / self.izz_kg_m2

    @property
    def b1(self) -> float:
        return self.arm_length_m / self.ixx_kg_m2

    @property
    def b2(self) -> float:
        return self.arm_length_m / self.iyy_kg_m2

    @property
    def b3(self) -> float:
        return 1.0 / self.izz_kg_m2


def vehicle_file(name_or_path: str) -> Path:
    """Resolve a vehicle name (``paper-quad``) or a path to its YAML file."""
    return config_file("vehicles", name_or_path, "vehicle")
