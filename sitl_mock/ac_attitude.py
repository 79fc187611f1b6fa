"""ArduCopter's body-rate input path: what a SET_ATTITUDE_TARGET with body rates (attitude ignored)
does in GUIDED before the rate PIDs (``sitl_mock.rate_control.ArduPilotRateControl``).

Source: ``libraries/AC_AttitudeControl/AC_AttitudeControl.cpp`` (ArduCopter 4.7-dev), reached from
``ModeGuided::angle_control_run`` → ``input_rate_bf_roll_pitch_yaw_rads``, every main-loop step:

1. ``update_attitude_target``: the attitude target q_t (FRD→NED) turns by the *previous* shaped body
   rate ω_t: q_t ← q_t ⊗ exp(ω_t dt);
2. ``input_shaping_ang_vel`` per axis (ATC_RATE_FF_ENAB = 1): ω_t moves toward the command, at most
   ATC_ACCEL_R/P/Y_MAX · dt per step. The first-order input time constant (ACRO_RP_RATE_TC,
   PILOT_Y_RATE_TC) is 0 in GUIDED with copter.parm, which skips that stage entirely;
3. ``attitude_controller_run_quat``: the error between q_t and the estimate q_b, split as
   ``thrust_heading_rotation_angles`` does (a rotation of the thrust vector, e_x, e_y, then a
   heading rotation e_z, the latter limited to ``heading_error_max`` by dragging q_t back toward
   the vehicle), turned into a rate by ``sqrt_controller`` with ATC_ANG_*_P and half the
   acceleration limit (clamped to 40-720 deg/s² roll/pitch, 10-120 deg/s² yaw):

       ω_body = sqrt_controller(e, P, a/2) + (q_b⁻¹ ⊗ q_t) ω_t (q_b⁻¹ ⊗ q_t)⁻¹

   with the yaw feed-forward faded out, and the yaw rate replaced by the gyro's, as the thrust
   error grows from 30° to 60° (AC_ATTITUDE_THRUST_ERROR_ANGLE). ATC_RATE_R/P/Y_MAX are 0 in
   copter.parm: no rate limit.

So the vehicle flies the *integral* of the command: an attitude that lags is caught up by the P
term, and the yaw loop (P 4.5 on the angle around a rate loop of about 4 rad/s) resonates at
0.5-1 Hz, as the real SITL's yaw response does (docs/mock-fidelity.md).
"""

from __future__ import annotations

import math

from offboard.frames import quat_mul, rotate

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: AC_AttitudeControl.h: the stability controller's acceleration limits, rad/s².
ACCEL_RP_CONTROLLER_MIN_RADSS = math.radians(40.0)
ACCEL_RP_CONTROLLER_MAX_RADSS = math.radians(720.0)
ACCEL_Y_CONTROLLER_MIN_RADSS = math.radians(10.0)
ACCEL_Y_CONTROLLER_MAX_RADSS = math.radians(120.0)
#: Thrust error above which yaw corrections are faded out, and the largest heading error kept, rad.
THRUST_ERROR_ANGLE_RAD = math.radians(30.0)
YAW_MAX_ERROR_ANGLE_RAD = math.radians(45.0)
_UP: Vec3 = (0.0, 0.0, -1.0)


def _conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def _from_axis_angle(axis: Vec3, theta: float) -> Quat:
    if theta == 0.0:
        return (1.0, 0.0, 0.0, 0.0)
    s = math.sin(0.5 * theta)
    return (math.cos(0.5 * theta), axis[0] * s, axis[1] * s, axis[2] * s)


def _to_axis_angle(q: Quat) -> Vec3:
    """ArduPilot ``Quaternion::to_axis_angle``: the rotation vector, its angle wrapped to ±π."""
    x, y, z = q[1], q[2], q[3]
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return (x, y, z)
    k = math.remainder(2.0 * math.atan2(n, q[0]), math.tau) / n
    return (x * k, y * k, z * k)


def _rotvec_quat(omega_dt: Vec3) -> Quat:
    """``from_axis_angle(ω dt)``: the rotation by the vector ω dt."""
    n = math.sqrt(omega_dt[0] ** 2 + omega_dt[1] ** 2 + omega_dt[2] ** 2)
    if n == 0.0:
        return (1.0, 0.0, 0.0, 0.0)
    return _from_axis_angle((omega_dt[0] / n, omega_dt[1] / n, omega_dt[2] / n), n)


def _normalize(q: Quat) -> Quat:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """AP_Math ``sqrt_controller``: P within ±lim/p² of zero, a square-root curve of the same slope
    beyond it, and never more than would cover the error in one step."""
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error) if error else 0.0
    else:
        linear = second_ord_lim / (p * p)
        if error > linear:
            rate = math.sqrt(2.0 * second_ord_lim * (error - 0.5 * linear))
        elif error < -linear:
            rate = -math.sqrt(2.0 * second_ord_lim * (-error - 0.5 * linear))
        else:
            rate = error * p
    if dt_s > 0.0:
        bound = abs(error) / dt_s
        rate = -bound if rate < -bound else (bound if rate > bound else rate)
    return rate


def inv_sqrt_controller(output: float, p: float, d_max: float) -> float:
    """AP_Math ``inv_sqrt_controller``: the error for which :func:`sqrt_controller` gives *output*."""
    if d_max > 0.0 and p == 0.0:
        return output * output / (2.0 * d_max)
    if d_max <= 0.0:
        return output / p if p != 0.0 else 0.0
    if abs(output) < d_max / p:
        return output / p
    linear_dist = d_max / (p * p)
    stopping = 0.5 * linear_dist + output * output / (2.0 * d_max)
    return stopping if output > 0.0 else -stopping


class BodyRateInput:
    """``input_rate_bf_roll_pitch_yaw_rads`` + ``attitude_controller_run_quat`` (module docstring).

    *angle_p* ATC_ANG_RLL/PIT/YAW_P (1/s), *accel_max* ATC_ACCEL_R/P/Y_MAX (rad/s², 0: unlimited),
    *rate_yaw_p* ATC_RAT_YAW_P (the heading error limit). Frames: attitudes FRD→NED, rates FRD.
    """

    def __init__(self, angle_p: Vec3, accel_max_rad_s2: Vec3, rate_yaw_p: float) -> None:
        self.angle_p = angle_p
        self.set_accel_max(accel_max_rad_s2, rate_yaw_p)
        self.att_target: Quat = (1.0, 0.0, 0.0, 0.0)
        self.ang_vel_target: Vec3 = (0.0, 0.0, 0.0)

    def set_accel_max(self, accel_max_rad_s2: Vec3, rate_yaw_p: float) -> None:
        self.accel_max = accel_max_rad_s2
        ar, ap, ay = accel_max_rad_s2
        rp_lo, rp_hi = ACCEL_RP_CONTROLLER_MIN_RADSS, ACCEL_RP_CONTROLLER_MAX_RADSS
        self._ctrl_accel = (min(max(ar / 2.0, rp_lo), rp_hi) if ar > 0.0 else 0.0,
                            min(max(ap / 2.0, rp_lo), rp_hi) if ap > 0.0 else 0.0,
                            min(max(ay / 2.0, ACCEL_Y_CONTROLLER_MIN_RADSS), ACCEL_Y_CONTROLLER_MAX_RADSS)
                            if ay > 0.0 else 0.0)
        heading_accel = min(max(ay / 2.0, ACCEL_Y_CONTROLLER_MIN_RADSS), ACCEL_Y_CONTROLLER_MAX_RADSS)
        self._heading_error_max = (min(inv_sqrt_controller(1.0 / rate_yaw_p, self.angle_p[2], heading_accel),
                                       YAW_MAX_ERROR_ANGLE_RAD) if rate_yaw_p > 0.0 else math.inf)

    def reset(self, q_body: Quat, omega_frd_rad_s: Vec3) -> None:
        """Start the targets from where the vehicle is (the mode's entry: the attitude and rates now)."""
        self.att_target = q_body
        self.ang_vel_target = omega_frd_rad_s

    def update(self, rates_cmd_frd_rad_s: Vec3, q_body: Quat, gyro_frd_rad_s: Vec3, dt_s: float) -> Vec3:
        """One main-loop step: the commanded body rates → the rate PIDs' target, FRD rad/s."""
        # 1. update_attitude_target, with the shaped rate of the previous step.
        wt = self.ang_vel_target
        self.att_target = _normalize(quat_mul(self.att_target, _rotvec_quat((wt[0] * dt_s, wt[1] * dt_s,
                                                                               wt[2] * dt_s))))
        # 2. input_shaping_ang_vel, input_tc = 0: the acceleration limit only.
        shaped = []
        for k in range(3):
            want, prev, a = rates_cmd_frd_rad_s[k], wt[k], self.accel_max[k]
            if a > 0.0:
                step = a * dt_s
                want = prev - step if want < prev - step else (prev + step if want > prev + step else want)
            shaped.append(want)
        wt = self.ang_vel_target = (shaped[0], shaped[1], shaped[2])
        # 3. attitude_controller_run_quat.
        err, thrust_err = self._errors(q_body)
        p, acc = self.angle_p, self._ctrl_accel
        rate = [sqrt_controller(err[k], p[k], acc[k], dt_s) for k in range(3)]
        ff = rotate(quat_mul(_conj(q_body), self.att_target), wt)
        if thrust_err > 2.0 * THRUST_ERROR_ANGLE_RAD:
            rate[2] = gyro_frd_rad_s[2]
        elif thrust_err > THRUST_ERROR_ANGLE_RAD:
            scale = 1.0 - (thrust_err - THRUST_ERROR_ANGLE_RAD) / THRUST_ERROR_ANGLE_RAD
            rate[0] += ff[0] * scale
            rate[1] += ff[1] * scale
            rate[2] = gyro_frd_rad_s[2] * (1.0 - scale) + (rate[2] + ff[2]) * scale
        else:
            rate = [rate[0] + ff[0], rate[1] + ff[1], rate[2] + ff[2]]
        return (rate[0], rate[1], rate[2])

    def _errors(self, q_body: Quat) -> tuple[Vec3, float]:
        """``thrust_heading_rotation_angles``: (e_x, e_y, e_z) rad and the thrust error angle; limits
        the heading error by moving the target (as ArduCopter does)."""
        qt = self.att_target
        target_up, body_up = rotate(qt, _UP), rotate(q_body, _UP)
        dot = body_up[0] * target_up[0] + body_up[1] * target_up[1] + body_up[2] * target_up[2]
        thrust_err = math.acos(min(1.0, max(-1.0, dot)))
        cx = body_up[1] * target_up[2] - body_up[2] * target_up[1]
        cy = body_up[2] * target_up[0] - body_up[0] * target_up[2]
        cz = body_up[0] * target_up[1] - body_up[1] * target_up[0]
        n = math.sqrt(cx * cx + cy * cy + cz * cz)
        axis = _UP if n == 0.0 or thrust_err == 0.0 else (cx / n, cy / n, cz / n)
        axis = rotate(_conj(q_body), axis)
        correction = _from_axis_angle(axis, thrust_err)
        ex, ey, _ = _to_axis_angle(correction)
        heading = quat_mul(quat_mul(_conj(correction), _conj(q_body)), qt)
        ez = _to_axis_angle(heading)[2]
        if abs(ez) > self._heading_error_max:
            ez = max(-self._heading_error_max, min(self._heading_error_max, math.remainder(ez, math.tau)))
            self.att_target = quat_mul(quat_mul(q_body, correction), _from_axis_angle((0.0, 0.0, 1.0), ez))
        return (ex, ey, ez), thrust_err
