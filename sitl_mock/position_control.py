"""The mock autopilot's own position and attitude control: PX4's ``mc_pos_control`` + ``mc_att_control``.

Pure math in NED/FRD (MAVLink's frames, no conversion): a plain object stepped with the state and a
fixed period, like PX4's ``PositionControl`` and ``AttitudeControl`` classes. It flies the
personalities' internal tasks (Hold, Land, Takeoff, Return, failsafes, position/attitude offboard
setpoints); the rate loop and mixer are the physics' (:mod:`sitl_mock.rate_control`). It shares no
code with the project's control laws (:mod:`offboard.control`): retuning those never changes how
the mock's Hold flies. Gains and limits come from ``position_control`` in ``config/mock/*.yaml``
(PX4's parameter defaults for ``px4``, ArduCopter's for ``ardupilot``).

Sources (PX4-Autopilot): ``src/modules/mc_pos_control/PositionControl/PositionControl.cpp``
(``_positionControl``, ``_velocityControl``, ``_accelerationControl``),
``PositionControl/ControlMath.cpp`` (``constrainXY``, ``limitTilt``, ``bodyzToAttitude``),
``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp`` (``update``,
``setProportionalGain``). Per position step, with h the hover thrust (MPC_THR_HOVER / the estimate):

    v_sp  = K_p ⊙ (p_sp − p) + v_ff     (xy: constrainXY to v_max,xy;  −v_max,up ≤ v_sp,z ≤ v_max,dn)
    a_sp  = a_ff + K_v ⊙ (v_sp − v) + ∫ − K_d ⊙ v̇       (m/s², NED; ∫_z clamped to ±g)
    b_z   = normalize(−a_x, −a_y, g)  tilt-limited to MPC_TILTMAX_AIR   (MPC_ACC_DECOUPLE = 1)
    T     = min((a_z h/g − h) / (b_z · e_z), −T_min) · b_z    (normalized thrust vector, NED)

then the vertical thrust is saturated keeping MPC_THR_XY_MARG for the horizontal, the horizontal
is saturated to what is left, the z integrator stops while the thrust sits at a limit, and the xy
integrator gets PX4's tracking anti-windup (gain 2 / K_v,xy). a_ff is the setpoint's acceleration
feed-forward (``_velocityControl``: ``addIfNotNanVector3f(_acc_sp, acc_sp_velocity)``: the velocity PID
is added to the trajectory setpoint's acceleration; zero when a setpoint has none). The attitude
setpoint is b_z with the yaw setpoint (``bodyzToAttitude``), thrust |T|; the attitude law is P on the
error quaternion with roll/pitch prioritized (the yaw part weighted by MC_YAW_WEIGHT, its gain divided by it), plus the
yaw-rate feed-forward about the world z axis, limited per axis (MC_*RATE_MAX).

Differences from PX4, on purpose: the state is the true one (the estimator model, if any, sits
between the mock's truth and its telemetry, not here); v̇ is the true kinematic acceleration (PX4:
the estimate low-passed at MPC_VELD_LP); the position setpoint is not smoothed by PX4's jerk-limited
trajectory — instead the commanded velocity change is slew-limited to ``max_acc_xy_m_s2``
(MPC_ACC_HOR) and ``max_acc_up_m_s2`` / ``max_acc_down_m_s2`` (MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX),
which is what that trajectory achieves in effect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.conf import bounds
from offboard.frames import quat_mul

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
OptVec3 = tuple[float | None, float | None, float | None]

#: PX4 CONSTANTS_ONE_G, m/s².
ONE_G = 9.80665
_FLT_EPSILON = 1.1920929e-07


@dataclass(frozen=True, slots=True)
class PositionControlConfig:
    """Gains and limits of the mock autopilot's position and attitude control (per personality).

    PX4 names in the comments of ``config/mock/px4.yaml``, ArduCopter's in ``ardupilot.yaml``.
    """

    #: Rate of the position loop in simulated time, Hz (PX4 runs it at the estimator's rate).
    rate_hz: float = field(metadata=bounds(gt=0))
    #: Distance at which a takeoff / return leg counts as reached, m.
    arrive_radius_m: float = field(metadata=bounds(gt=0))
    #: Position P, horizontal and vertical, (m/s)/m (MPC_XY_P, MPC_Z_P).
    pos_p_xy: float = field(metadata=bounds(ge=0))
    pos_p_z: float = field(metadata=bounds(ge=0))
    #: Velocity PID, horizontal: P (m/s²)/(m/s), I (m/s²)/m, D (m/s²)/(m/s²) (MPC_XY_VEL_*_ACC).
    vel_p_xy: float = field(metadata=bounds(gt=0))
    vel_i_xy: float = field(metadata=bounds(ge=0))
    vel_d_xy: float = field(metadata=bounds(ge=0))
    #: Velocity PID, vertical (MPC_Z_VEL_*_ACC), same units.
    vel_p_z: float = field(metadata=bounds(gt=0))
    vel_i_z: float = field(metadata=bounds(ge=0))
    vel_d_z: float = field(metadata=bounds(ge=0))
    #: Velocity limits, m/s (MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN).
    max_vel_xy_m_s: float = field(metadata=bounds(gt=0))
    max_vel_up_m_s: float = field(metadata=bounds(gt=0))
    max_vel_down_m_s: float = field(metadata=bounds(gt=0))
    #: Slew limits of the commanded velocity, m/s² (MPC_ACC_HOR, MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX).
    max_acc_xy_m_s2: float = field(metadata=bounds(gt=0))
    max_acc_up_m_s2: float = field(metadata=bounds(gt=0))
    max_acc_down_m_s2: float = field(metadata=bounds(gt=0))
    #: Largest tilt the position loop commands, deg (MPC_TILTMAX_AIR).
    max_tilt_deg: float = field(metadata=bounds(gt=0, le=90))
    #: Collective thrust limits, normalized (MPC_THR_MIN, MPC_THR_MAX).
    thrust_min: float = field(metadata=bounds(ge=0, lt=1))
    thrust_max: float = field(metadata=bounds(gt=0, le=1))
    #: Horizontal thrust kept free when the vertical saturates, normalized (MPC_THR_XY_MARG).
    thrust_xy_margin: float = field(metadata=bounds(ge=0, lt=1))
    #: Attitude P per FRD axis (roll, pitch, yaw), 1/s (MC_ROLL_P, MC_PITCH_P, MC_YAW_P).
    att_p: tuple[float, float, float] = field(metadata=bounds(gt=0))
    #: Weight of yaw against roll/pitch in the attitude error, 0..1 (MC_YAW_WEIGHT).
    yaw_weight: float = field(metadata=bounds(gt=0, le=1))
    #: Body-rate limits of the attitude loop, deg/s (MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX).
    max_rate_deg_s: tuple[float, float, float] = field(metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        if self.thrust_min >= self.thrust_max:
            raise ValueError(f"thrust_min ({self.thrust_min}) must be below thrust_max ({self.thrust_max})")


def _norm3(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def constrain_xy(v0: tuple[float, float], v1: tuple[float, float], vmax: float) -> tuple[float, float]:
    """PX4 ``ControlMath::constrainXY``: v0 + v1 limited to *vmax*, giving v0 (the position
    loop's part) priority over v1 (the feed-forward)."""
    sx, sy = v0[0] + v1[0], v0[1] + v1[1]
    if math.hypot(sx, sy) <= vmax:
        return sx, sy
    n0 = math.hypot(*v0)
    if n0 >= vmax:
        return v0[0] / n0 * vmax, v0[1] / n0 * vmax
    if abs(math.hypot(v1[0] - v0[0], v1[1] - v0[1])) < 0.001:
        n = math.hypot(sx, sy)
        return sx / n * vmax, sy / n * vmax
    if n0 < 0.001:
        n1 = math.hypot(*v1)
        return v1[0] / n1 * vmax, v1[1] / n1 * vmax
    # |v0 + s·u1| = vmax along u1 = v1/|v1|: s = −b + √(b² − c), b = u1·v0, c = |v0|² − vmax².
    n1 = math.hypot(*v1)
    u1 = (v1[0] / n1, v1[1] / n1)
    b = u1[0] * v0[0] + u1[1] * v0[1]
    c = n0 * n0 - vmax * vmax
    s = -b + math.sqrt(b * b - c)
    return v0[0] + s * u1[0], v0[1] + s * u1[1]


def limit_tilt(body_z: Vec3, max_tilt_rad: float) -> Vec3:
    """PX4 ``ControlMath::limitTilt`` of *body_z* (the FRD z axis in NED: (0, 0, 1) when level)
    against the world's down axis: its angle to (0, 0, 1) is capped at *max_tilt_rad*."""
    dot = _clamp(body_z[2], -1.0, 1.0)
    angle = min(math.acos(dot), max_tilt_rad)
    rx, ry = body_z[0], body_z[1]
    n = math.hypot(rx, ry)
    if n * n < _FLT_EPSILON:
        rx, ry, n = 1.0, 0.0, 1.0
    s = math.sin(angle) / n
    return (s * rx, s * ry, math.cos(angle))


def bodyz_to_attitude(body_z: Vec3, yaw_rad: float) -> Quat:
    """PX4 ``ControlMath::bodyzToAttitude``: the attitude (FRD→NED quaternion) whose −z axis points
    along *body_z* (the thrust direction, NED) with heading *yaw_rad*.

    PX4's body_z is −(thrust vector), i.e. the FRD z axis expressed in NED.
    """
    n = _norm3(body_z)
    zx, zy, zz = (0.0, 0.0, 1.0) if n * n < _FLT_EPSILON else (body_z[0] / n, body_z[1] / n, body_z[2] / n)
    ycx, ycy = -math.sin(yaw_rad), math.cos(yaw_rad)  # desired yaw direction rotated by π/2
    # body_x = y_C × body_z
    bx, by, bz = ycy * zz, -ycx * zz, ycx * zy - ycy * zx
    if zz < 0.0:
        bx, by, bz = -bx, -by, -bz
    if abs(zz) < 1e-6:
        bx, by, bz = 0.0, 0.0, 1.0
    nb = math.sqrt(bx * bx + by * by + bz * bz)
    bx, by, bz = bx / nb, by / nb, bz / nb
    # body_y = body_z × body_x
    yx, yy, yz = zy * bz - zz * by, zz * bx - zx * bz, zx * by - zy * bx
    return _quat_from_dcm(((bx, yx, zx), (by, yy, zy), (bz, yz, zz)))


def _quat_from_dcm(r: tuple[Vec3, Vec3, Vec3]) -> Quat:
    """Rotation matrix (columns = body axes in the world) → unit quaternion (w, x, y, z)."""
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s
    elif r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2]) * 2.0
        w, x, y, z = (r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s
    elif r[1][1] > r[2][2]:
        s = math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2]) * 2.0
        w, x, y, z = (r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s
    else:
        s = math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1]) * 2.0
        w, x, y, z = (r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def _dcm_z(q: Quat) -> Vec3:
    """Third column of the rotation matrix of *q*: the body z axis in the world frame."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def _quat_between(a: Vec3, b: Vec3) -> Quat:
    """matrix::Quaternion(src, dst): the shortest rotation taking unit vector *a* to *b*."""
    cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if dot < 0.0 and math.sqrt(cx * cx + cy * cy + cz * cz) < 1e-5:
        # Opposite vectors: half-turn about any axis orthogonal to a.
        ax = (0.0, -a[2], a[1]) if abs(a[0]) < abs(a[1]) or abs(a[0]) < abs(a[2]) else (a[1], -a[0], 0.0)
        n = _norm3(ax)
        return (0.0, ax[0] / n, ax[1] / n, ax[2] / n)
    w = dot + math.sqrt((a[0] ** 2 + a[1] ** 2 + a[2] ** 2) * (b[0] ** 2 + b[1] ** 2 + b[2] ** 2))
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


def _conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


class AttitudeControl:
    """PX4 ``AttitudeControl::update``: attitude setpoint → body-rate setpoint (FRD, rad/s)."""

    def __init__(self, att_p: Vec3, yaw_weight: float, max_rate_rad_s: Vec3) -> None:
        self.yaw_w = _clamp(yaw_weight, 0.0, 1.0)
        # setProportionalGain: compensate the yaw weight's rescaling of the yaw output.
        self.gain = (att_p[0], att_p[1], att_p[2] / self.yaw_w if self.yaw_w > 1e-4 else att_p[2])
        self.max_rate = max_rate_rad_s

    def update(self, q: Quat, qd: Quat, yawspeed_ff_rad_s: float = 0.0, rates_ff_frd_rad_s: Vec3 = (0.0, 0.0, 0.0),
               ) -> Vec3:
        """Body rates turning *q* toward *qd* (both FRD→NED), plus a yaw-rate feed-forward about the
        world z axis and a body-rate feed-forward (attitude targets' rates), limited per axis."""
        e_z, e_z_d = _dcm_z(q), _dcm_z(qd)
        qd_red = _quat_between(e_z, e_z_d)
        if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
            qd_red = qd  # thrust exactly reversed: full attitude control (PX4's corner case)
        else:
            qd_red = quat_mul(qd_red, q)
        q_mix = quat_mul(_conj(qd_red), qd)
        if q_mix[0] < 0.0:
            q_mix = (-q_mix[0], -q_mix[1], -q_mix[2], -q_mix[3])
        mw, mz = _clamp(q_mix[0], -1.0, 1.0), _clamp(q_mix[3], -1.0, 1.0)
        qd = quat_mul(qd_red, (math.cos(self.yaw_w * math.acos(mw)), 0.0, 0.0, math.sin(self.yaw_w * math.asin(mz))))
        qe = quat_mul(_conj(q), qd)
        sign = -1.0 if qe[0] < 0.0 else 1.0  # canonical: the shorter way round
        ex, ey, ez = 2.0 * sign * qe[1], 2.0 * sign * qe[2], 2.0 * sign * qe[3]
        # World z in the body frame (last column of Rᵀ) times the yaw-rate feed-forward.
        w, x, y, z = q
        wz_b = (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))
        g, lim = self.gain, self.max_rate
        return (_clamp(ex * g[0] + wz_b[0] * yawspeed_ff_rad_s + rates_ff_frd_rad_s[0], -lim[0], lim[0]),
                _clamp(ey * g[1] + wz_b[1] * yawspeed_ff_rad_s + rates_ff_frd_rad_s[1], -lim[1], lim[1]),
                _clamp(ez * g[2] + wz_b[2] * yawspeed_ff_rad_s + rates_ff_frd_rad_s[2], -lim[2], lim[2]))


class PositionControl:
    """PX4 ``PositionControl``: position / velocity setpoint → normalized thrust vector (NED).

    Step with :meth:`update` at a fixed period ``dt_s``; :meth:`reset` forgets the integrators and
    the velocity-setpoint slew (on every change of what is being controlled).
    """

    def __init__(self, cfg: PositionControlConfig, hover_thrust: float) -> None:
        self.cfg = cfg
        self.hover_thrust = hover_thrust
        self._tilt_rad = math.radians(cfg.max_tilt_deg)
        self.reset()

    def reset(self) -> None:
        self._vel_int = [0.0, 0.0, 0.0]
        self._vel_sp_prev: Vec3 | None = None

    def _slew(self, vel_sp: Vec3, vel: Vec3, dt_s: float) -> Vec3:
        """Limit the change of the commanded velocity per step (starting from the current velocity)."""
        prev = self._vel_sp_prev if self._vel_sp_prev is not None else vel
        cfg = self.cfg
        dx, dy = vel_sp[0] - prev[0], vel_sp[1] - prev[1]
        step_xy = cfg.max_acc_xy_m_s2 * dt_s
        n = math.hypot(dx, dy)
        if n > step_xy:
            dx, dy = dx / n * step_xy, dy / n * step_xy
        dz = _clamp(vel_sp[2] - prev[2], -cfg.max_acc_up_m_s2 * dt_s, cfg.max_acc_down_m_s2 * dt_s)
        out = (prev[0] + dx, prev[1] + dy, prev[2] + dz)
        self._vel_sp_prev = out
        return out

    def velocity_setpoint(self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, pos_sp_ned_m: OptVec3, vel_ff_ned_m_s: Vec3,
                          dt_s: float) -> Vec3:
        """``_positionControl``: P on the position (axes with a setpoint) + feed-forward, limited, slewed."""
        cfg = self.cfg
        vp = tuple(0.0 if sp is None else k * (sp - p)
                   for sp, p, k in zip(pos_sp_ned_m, pos_ned_m, (cfg.pos_p_xy, cfg.pos_p_xy, cfg.pos_p_z)))
        vx, vy = constrain_xy((vp[0], vp[1]), (vel_ff_ned_m_s[0], vel_ff_ned_m_s[1]), cfg.max_vel_xy_m_s)
        vz = _clamp(vp[2] + vel_ff_ned_m_s[2], -cfg.max_vel_up_m_s, cfg.max_vel_down_m_s)
        return self._slew((vx, vy, vz), vel_ned_m_s, dt_s)

    def update(self, vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, vel_sp_ned_m_s: Vec3, dt_s: float,
               acc_ff_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)) -> Vec3:
        """``_velocityControl`` + ``_accelerationControl``: the thrust vector (NED, normalized; its
        length is the collective thrust, it points up: z < 0). *acc_ned_m_s2*: the measured
        acceleration (the D term); *acc_ff_ned_m_s2*: the setpoint's acceleration feed-forward."""
        cfg, h = self.cfg, self.hover_thrust
        vi = self._vel_int
        vi[2] = _clamp(vi[2], -ONE_G, ONE_G)
        kp = (cfg.vel_p_xy, cfg.vel_p_xy, cfg.vel_p_z)
        ki = (cfg.vel_i_xy, cfg.vel_i_xy, cfg.vel_i_z)
        kd = (cfg.vel_d_xy, cfg.vel_d_xy, cfg.vel_d_z)
        err = [vel_sp_ned_m_s[i] - vel_ned_m_s[i] for i in range(3)]
        acc = [acc_ff_ned_m_s2[i] + kp[i] * err[i] + vi[i] - kd[i] * acc_ned_m_s2[i] for i in range(3)]
        # _accelerationControl with MPC_ACC_DECOUPLE = 1: attitude from the horizontal part only.
        bz = limit_tilt(_unit((-acc[0], -acc[1], ONE_G)), self._tilt_rad)
        thrust_ned_z = acc[2] * (h / ONE_G) - h
        collective = min(thrust_ned_z / bz[2], -cfg.thrust_min)
        thr = [bz[0] * collective, bz[1] * collective, bz[2] * collective]
        # Integrator anti-windup in the vertical.
        if (thr[2] >= -cfg.thrust_min and err[2] >= 0.0) or (thr[2] <= -cfg.thrust_max and err[2] <= 0.0):
            err[2] = 0.0
        # Vertical priority with a horizontal margin, then the horizontal saturation.
        txy = math.hypot(thr[0], thr[1])
        tmax2 = cfg.thrust_max * cfg.thrust_max
        alloc_xy = min(txy, cfg.thrust_xy_margin)
        thr[2] = max(thr[2], -math.sqrt(max(tmax2 - alloc_xy * alloc_xy, 0.0)))
        txy_max = math.sqrt(max(tmax2 - thr[2] * thr[2], 0.0))
        if txy > txy_max:
            thr[0], thr[1] = thr[0] / txy * txy_max, thr[1] / txy * txy_max
        # Tracking anti-windup on xy: the integrator unwinds what the saturation could not produce.
        produced = (thr[0] * ONE_G / h, thr[1] * ONE_G / h)
        want = (acc[0], acc[1])
        limited = produced if want[0] ** 2 + want[1] ** 2 > produced[0] ** 2 + produced[1] ** 2 else want
        arw = 2.0 / cfg.vel_p_xy
        err[0] -= arw * (want[0] - limited[0])
        err[1] -= arw * (want[1] - limited[1])
        for i in range(3):
            vi[i] += err[i] * ki[i] * dt_s
        return (thr[0], thr[1], thr[2])

    def vertical_thrust(self, z_ned_m: float, vz_ned_m_s: float, az_ned_m_s2: float, z_sp_ned_m: float,
                        vz_ff_ned_m_s: float, dt_s: float) -> float:
        """The vertical channel alone (an altitude controller under an external attitude, ArduCopter
        ALT_HOLD style): the collective thrust's vertical component that holds *z_sp_ned_m* /
        climbs at *vz_ff_ned_m_s*, normalized, ≥ 0 (the caller divides by cos(tilt))."""
        cfg, h = self.cfg, self.hover_thrust
        vz_sp = _clamp(cfg.pos_p_z * (z_sp_ned_m - z_ned_m) + vz_ff_ned_m_s, -cfg.max_vel_up_m_s, cfg.max_vel_down_m_s)
        vi = self._vel_int
        vi[2] = _clamp(vi[2], -ONE_G, ONE_G)
        err = vz_sp - vz_ned_m_s
        acc = cfg.vel_p_z * err + vi[2] - cfg.vel_d_z * az_ned_m_s2
        thr_z = _clamp(acc * (h / ONE_G) - h, -cfg.thrust_max, -cfg.thrust_min)
        if (thr_z >= -cfg.thrust_min and err >= 0.0) or (thr_z <= -cfg.thrust_max and err <= 0.0):
            err = 0.0
        vi[2] += err * cfg.vel_i_z * dt_s
        return -thr_z


def _unit(v: Vec3) -> Vec3:
    n = _norm3(v)
    return (v[0] / n, v[1] / n, v[2] / n)
