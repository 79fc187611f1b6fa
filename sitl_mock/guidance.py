"""The mock autopilot's internal flight control: what flies Hold, Land, Takeoff, Return and failsafes.

:class:`Guidance` drives the mock's own PX4-like position and attitude control
(:mod:`sitl_mock.position_control`, gains and limits from ``position_control`` in
``config/mock/*.yaml``) on the autopilot's estimate (:mod:`sitl_mock.estimator`; the physics' truth when
ideal), in NED/FRD throughout. It runs at
``position_control.rate_hz`` of simulated time and its output is held in between (PX4 runs the
position loop at the estimator rate, the rate loop at 1 kHz).

The hover thrust is the autopilot's parameter (PX4 MPC_THR_HOVER, ArduCopter MOT_THST_HOVER), not
the plant's: a wrong value is absorbed by the velocity integrator, as on a real vehicle.
"""

from __future__ import annotations

import math

from offboard.frames import euler_from_quat
from sitl_mock.multirotor import Multirotor
from sitl_mock.position_control import AttitudeControl, PositionControl, PositionControlConfig, bodyz_to_attitude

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

    def __init__(self, cfg: PositionControlConfig, hover_throttle: float) -> None:
        self.cfg = cfg
        self.period_us = max(1, round(1e6 / cfg.rate_hz))
        self._dt_s = self.period_us * 1e-6
        self._next_us = 0
        self._cached: Command = IDLE
        self._pos = PositionControl(cfg, hover_throttle)
        self._att = AttitudeControl(cfg.att_p, cfg.yaw_weight,
                                    tuple(math.radians(r) for r in cfg.max_rate_deg_s))  # type: ignore[arg-type]

    def set_hover_throttle(self, hover_throttle: float) -> None:
        """Use a new hover thrust (a parameter change); restarts the controller."""
        self._pos.hover_thrust = hover_throttle
        self.reset()

    def reset(self) -> None:
        """Forget integrators and the held output (on every change of what is being controlled)."""
        self._pos.reset()
        self._next_us = 0
        self._cached = IDLE

    def _due(self, t_us: int) -> bool:
        if t_us < self._next_us:
            return False
        self._next_us = t_us + self.period_us
        return True

    def track(self, t_us: int, phys: Multirotor, pos_ned_m: tuple[float | None, float | None, float | None],
              vel_ned_m_s: Vec3 = ZERO3, yaw_ned_rad: float | None = None, yaw_rate_ned_rad_s: float = 0.0,
              acc_ned_m_s2: Vec3 = ZERO3) -> Command:
        """Fly to *pos_ned_m* with velocity feed-forward *vel_ned_m_s* and acceleration feed-forward
        *acc_ned_m_s2* (PX4 PositionControl).

        A ``None`` position component follows the vehicle (pure velocity control on that axis); a
        ``None`` yaw keeps the current heading.
        """
        if not self._due(t_us):
            return self._cached
        dt = self._dt_s
        q = phys.q_ned_frd
        yaw = yaw_ned_of(q) if yaw_ned_rad is None else yaw_ned_rad
        vel = phys.vel_ned_m_s
        vel_sp = self._pos.velocity_setpoint(phys.pos_ned_m, vel, pos_ned_m, vel_ned_m_s, dt)
        thr = self._pos.update(vel, phys.accel_ned_m_s2, vel_sp, dt, acc_ned_m_s2)
        q_sp = bodyz_to_attitude((-thr[0], -thr[1], -thr[2]), yaw)
        thrust = math.sqrt(thr[0] * thr[0] + thr[1] * thr[1] + thr[2] * thr[2])
        self._cached = (thrust, self._att.update(q, q_sp, yaw_rate_ned_rad_s))
        return self._cached

    def climb_thrust(self, t_us: int, phys: Multirotor, z_ned_m: float, climb_down_m_s: float) -> float:
        """Thrust that holds altitude *z_ned_m* / climbs at *climb_down_m_s* (NED, + = down) whatever
        the attitude (ArduCopter's altitude controller under an external attitude; tilt-compensated)."""
        if self._due(t_us):
            vertical = self._pos.vertical_thrust(phys.pos_ned_m[2], phys.vel_ned_m_s[2], phys.accel_ned_m_s2[2],
                                                 z_ned_m, climb_down_m_s, self._dt_s)
            _, qx, qy, _ = phys.q_ned_frd
            cos_tilt = max(1.0 - 2.0 * (qx * qx + qy * qy), _MIN_COS_TILT)
            self._cached = (min(vertical / cos_tilt, 1.0), ZERO3)
        return self._cached[0]

    def attitude_rates(self, q_ned_frd: Quat, q_sp_ned_frd: Quat, rates_ff_frd_rad_s: Vec3 = ZERO3) -> Vec3:
        """Body rates (FRD) that turn *q_ned_frd* toward *q_sp_ned_frd* (PX4 AttitudeControl), plus
        the setpoint's body-rate feed-forward, limited."""
        return self._att.update(q_ned_frd, q_sp_ned_frd, 0.0, rates_ff_frd_rad_s)
