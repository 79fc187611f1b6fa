"""The mock autopilot's internal controllers: what flies Hold, Land, Takeoff, Return and failsafes.

Position / velocity control is :class:`offboard.control.pid.CascadedPid` with ``output="rates"``
(PX4 mc_pos_control + mc_att_control → thrust + body rates), the same code the project uses as
its baseline controller, so the mock's Hold is PX4-like and there is one implementation of that
logic. It works in the paper's frame (ENU/FLU); every conversion from the physics' NED/FRD goes
through :mod:`offboard.frames`. It runs at ``guidance.rate_hz`` of simulated time and its output is
held in between (PX4 runs the position loop at the estimator rate, the rate loop at 1 kHz).

The controller's hover thrust is the autopilot's parameter (PX4 MPC_THR_HOVER, ArduCopter
MOT_THST_HOVER), not the plant's: a wrong value is absorbed by the velocity integrator, as on a real
vehicle. Inputs are the true state (the mock has no estimator).
"""

from __future__ import annotations

import dataclasses
import math

from offboard.control.config import ControllerConfig
from offboard.control.pid import CascadedPid
from offboard.control.thrust_vector import body_rates_to_euler_rates
from offboard.control.types import Reference, VehicleState
from offboard.frames import (
    euler_from_quat,
    euler_ned_frd_to_enu_flu,
    flu_to_frd,
    frd_to_flu,
    ned_to_enu,
    quat_mul,
)
from sitl_mock.config import GuidanceConfig
from sitl_mock.multirotor import Multirotor

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Command = tuple[float, Vec3]  #: (normalized thrust 0..1, body-rate setpoint FRD rad/s)
ZERO3: Vec3 = (0.0, 0.0, 0.0)
IDLE: Command = (0.0, ZERO3)
#: Tilt compensation is capped here (1/cos 60° = 2), like ArduPilot's angle boost limit.
_MIN_COS_TILT = 0.5


def yaw_ned_of(q_ned_frd: Quat) -> float:
    """Heading (rad, clockwise from north) of an FRD-in-NED attitude."""
    return euler_from_quat(q_ned_frd)[2]


def level_quat(yaw_ned_rad: float) -> Quat:
    """Level attitude at a heading (FRD in NED)."""
    return (math.cos(0.5 * yaw_ned_rad), 0.0, 0.0, math.sin(0.5 * yaw_ned_rad))


class Guidance:
    """Position, velocity, climb-rate and attitude control on the true state of a :class:`Multirotor`."""

    def __init__(self, cfg: GuidanceConfig, controller: ControllerConfig, hover_throttle: float) -> None:
        self.cfg = cfg
        self._controller = controller
        self.period_us = max(1, round(1e6 / cfg.rate_hz))
        self._next_us = 0
        self._cached: Command = IDLE
        self.set_hover_throttle(hover_throttle)

    def set_hover_throttle(self, hover_throttle: float) -> None:
        """Use a new hover thrust (a parameter change); restarts the controller."""
        model = dataclasses.replace(self._controller.model, hover_throttle=hover_throttle)
        self._pid = CascadedPid(dataclasses.replace(self._controller, model=model), output="rates")
        self.reset()

    def reset(self) -> None:
        """Forget integrators and the held output (on every change of what is being controlled)."""
        self._pid.reset()
        self._next_us = 0
        self._cached = IDLE

    def _due(self, t_us: int) -> bool:
        if t_us < self._next_us:
            return False
        self._next_us = t_us + self.period_us
        return True

    @staticmethod
    def _state(phys: Multirotor) -> VehicleState:
        q = phys.q_ned_frd
        roll, pitch, yaw = euler_ned_frd_to_enu_flu(*euler_from_quat(q))
        p, qr, r = frd_to_flu(phys.omega_frd_rad_s)
        return VehicleState(pos_enu_m=ned_to_enu(phys.pos_ned_m), vel_enu_m_s=ned_to_enu(phys.vel_ned_m_s),
                            euler_rad=(roll, pitch, yaw),
                            euler_rate_rad_s=body_rates_to_euler_rates(roll, pitch, p, qr, r))

    def track(self, t_us: int, phys: Multirotor, pos_ned_m: tuple[float | None, float | None, float | None],
              vel_ned_m_s: Vec3 = ZERO3, yaw_ned_rad: float | None = None, yaw_rate_ned_rad_s: float = 0.0) -> Command:
        """Fly to *pos_ned_m* with velocity feed-forward *vel_ned_m_s* (PX4 PositionControl).

        A ``None`` position component follows the vehicle (pure velocity control on that axis); a
        ``None`` yaw keeps the current heading.
        """
        if not self._due(t_us):
            return self._cached
        cur = phys.pos_ned_m
        target = tuple(c if p is None else p for p, c in zip(pos_ned_m, cur))
        yaw = yaw_ned_of(phys.q_ned_frd) if yaw_ned_rad is None else yaw_ned_rad
        ref = Reference(pos_enu_m=ned_to_enu(target),  # type: ignore[arg-type]
                        yaw_rad=euler_ned_frd_to_enu_flu(0.0, 0.0, yaw)[2],
                        vel_enu_m_s=ned_to_enu(vel_ned_m_s),
                        yaw_rate_rad_s=-yaw_rate_ned_rad_s)  # about up = − about down
        out = self._pid.step(t_us * 1e-6, self._state(phys), ref)
        self._cached = (out.thrust_norm, flu_to_frd(out.body_rates_flu_rad_s))
        return self._cached

    def climb_thrust(self, t_us: int, phys: Multirotor, z_ned_m: float, climb_down_m_s: float) -> float:
        """Thrust that holds altitude *z_ned_m* / climbs at *climb_down_m_s* (NED, + = down) whatever
        the attitude (ArduCopter's altitude controller under an external attitude; tilt-compensated)."""
        if self._due(t_us):
            vx, vy, _ = phys.vel_ned_m_s
            x, y, _ = phys.pos_ned_m
            ref = Reference(pos_enu_m=ned_to_enu((x, y, z_ned_m)), yaw_rad=0.0,
                            vel_enu_m_s=ned_to_enu((vx, vy, climb_down_m_s)))
            state = self._state(phys)
            # Only the z channel matters here: zero the attitude so the tilt limit stays out of it.
            state = dataclasses.replace(state, euler_rad=(0.0, 0.0, 0.0), euler_rate_rad_s=ZERO3)
            out = self._pid.step(t_us * 1e-6, state, ref)
            _, qx, qy, _ = phys.q_ned_frd
            cos_tilt = max(1.0 - 2.0 * (qx * qx + qy * qy), _MIN_COS_TILT)
            self._cached = (min(out.thrust_norm / cos_tilt, 1.0), ZERO3)
        return self._cached[0]

    def attitude_rates(self, q_ned_frd: Quat, q_sp_ned_frd: Quat, rates_ff_frd_rad_s: Vec3 = ZERO3) -> Vec3:
        """Body rates (FRD) that turn *q_ned_frd* toward *q_sp_ned_frd*: P on the error quaternion
        (PX4 AttitudeControl, without its yaw de-weighting), plus feed-forward, limited."""
        w, x, y, z = q_ned_frd
        ew, ex, ey, ez = quat_mul((w, -x, -y, -z), q_sp_ned_frd)
        if ew < 0.0:  # shortest way round
            ex, ey, ez = -ex, -ey, -ez
        k, lim = 2.0 * self.cfg.attitude_p, self.cfg.max_rate_rad_s
        return tuple(max(-lim, min(lim, k * e + ff))  # type: ignore[return-value]
                     for e, ff in zip((ex, ey, ez), rates_ff_frd_rad_s))
