"""Body-rate PIDs (PX4 and ArduPilot) and the quad-X mixer: (thrust 0..1, rate setpoint FRD) → motor commands 0..1.

:func:`make_rate_control` builds the loop a vehicle file's ``rate_control.style`` names:
:class:`RateControl` (``px4``) or :class:`ArduPilotRateControl` (``ardupilot``).

:class:`RateControl` follows PX4 ``src/lib/rate_control/rate_control.cpp``::

    τ = P ⊙ (ω_sp − ω) + ∫ − D ⊙ ω̇ + FF ⊙ ω_sp            (normalized torque, clipped to [−1, 1])
    ∫ += i_factor · I ⊙ e · dt,  i_factor = max(0, 1 − (e / 400°/s)²),  |∫| ≤ int_lim

with the integrator frozen while landed, and not driven further into a saturation the mixer reported
on the previous step (PX4's ``control_allocator_status.unallocated_torque`` feedback). The D term acts
on the measured angular acceleration, not on the error (no derivative kick on setpoint steps).

Optional stages (``RateControlGains``; all off by default, and then they cost nothing):

* ``error_cutoff_hz`` — a first-order low-pass on the error of the P term (ArduPilot ATC_RAT_*_FLTE);
* ``yaw_torque_cutoff_hz`` — a first-order low-pass on the yaw torque output (PX4 MC_YAW_TQ_CUTOFF,
  ``mc_rate_control``'s ``_output_lpf_yaw``, an AlphaFilter).

:func:`mix_quad_x` is PX4's ``ControlAllocationSequentialDesaturation::mixAirmodeDisabled`` (MC_AIRMODE
= 0) for the normalized quad-X matrix, motors in PX4 order (see :mod:`sitl_mock.multirotor`)::

    motor   position      spin   roll      pitch     yaw   thrust
    1       front-right   CCW    −1/√2     +1/√2     +1    1
    2       rear-left     CCW    +1/√2     −1/√2     +1    1
    3       front-left    CW     +1/√2     +1/√2     −1    1
    4       rear-right    CW     −1/√2     −1/√2     −1    1

Priorities when a motor saturates: thrust is only ever *reduced* (never raised to make room), then
roll and pitch are scaled back, then yaw (allowed 15 % over the top), then thrust reduced again; the
result is clipped to [0, 1].

:class:`ArduPilotRateControl` follows ArduCopter's ``AC_AttitudeControl_Multi::rate_controller_run``,
one ``AC_PID::update_all`` per axis (``libraries/AC_PID/AC_PID.cpp``) on the gyro after
INS_GYRO_FILTER (``LowPassFilter2p``, a 2-pole Butterworth at the IMU rate)::

    ω_f = LPF2p(ω)                                   (gyro_cutoff_hz)
    T  += α_T (ω_sp − T)                             (target_cutoff_hz, ATC_RAT_*_FLTT)
    E  += α_E ((T − ω_f) − E)                        (error_cutoff_hz, FLTE)
    D  += α_D ((E − E_prev)/dt − D)                  (derivative_cutoff_hz, FLTD)
    I  += I_gain E dt   unless the mixer saturated the axis and that would grow |I|;  |I| ≤ IMAX
    τ   = P E + I + D_gain D + FF T                  (clipped to [−1, 1])

α = dt / (dt + 1/(2π f)) (1 with f = 0). Unlike PX4's, the D term acts on the error, so a change of
the *target* kicks it: ArduPilot's rate loop leads the target by D/P (0.0036/0.135: 27 ms). The
filters start from the first sample (``_reset_filter``). It runs every physics step (ArduCopter: 400 Hz).
"""

from __future__ import annotations

import math

from offboard.vehicle import RateControlGains

Vec3 = tuple[float, float, float]
Motors = tuple[float, float, float, float]
#: Per-axis saturation seen by the mixer: +1 (more positive torque impossible), −1, or 0.
Saturation = tuple[int, int, int]

_S = math.sqrt(0.5)
_NO_SATURATION: Saturation = (0, 0, 0)
#: PX4 rate_control.cpp: the I gain fades out with the rate error, to half at 400 deg/s.
_I_FADE_RAD_S = math.radians(400.0)
#: PX4 mixYaw: yaw may push motors 15 % above the top before it is scaled back.
_YAW_MARGIN = 0.15
#: PX4 mc_rate_control: an axis is saturated when |unallocated torque| > FLT_EPSILON.
_FLT_EPSILON = 1.1920929e-07

# PX4 mix columns. The thrust column is negative because PX4's thrust setpoint is along body −z.
_ROLL: Motors = (-_S, _S, _S, -_S)
_PITCH: Motors = (_S, -_S, _S, -_S)
_YAW: Motors = (1.0, 1.0, -1.0, -1.0)
_THRUST_Z: Motors = (-1.0, -1.0, -1.0, -1.0)


class RateControl:
    """PID on body-rate error (FRD, rad/s) → normalized torque (−1..1 per axis)."""

    __slots__ = ("_err", "_err_fc", "_int", "_sat", "_shaped", "_yaw_fc", "_yaw_out", "d", "ff", "i", "int_lim", "p")

    def __init__(self, gains: RateControlGains) -> None:
        self.p, self.i, self.d = gains.p, gains.i, gains.d
        self.ff, self.int_lim = gains.ff, gains.int_lim
        self._err_fc = gains.error_cutoff_hz
        self._yaw_fc = gains.yaw_torque_cutoff_hz
        #: The error filter is on (see the module docstring).
        self._shaped = any(self._err_fc)
        self._int = [0.0, 0.0, 0.0]
        self._sat: Saturation = _NO_SATURATION
        self._err = [0.0, 0.0, 0.0]
        self._yaw_out = 0.0

    @property
    def integral(self) -> Vec3:
        """The integrator state, normalized torque per axis."""
        return (self._int[0], self._int[1], self._int[2])

    def reset_integral(self) -> None:
        """Clear the integrators and the optional stages' filter states (PX4 does so while disarmed)."""
        self._int = [0.0, 0.0, 0.0]
        self._err = [0.0, 0.0, 0.0]
        self._yaw_out = 0.0

    def _filter_error(self, e: Vec3, dt_s: float) -> Vec3:
        """The optional first-order error filter (per axis; an axis with cutoff 0 passes through)."""
        err = self._err
        for k in range(3):
            fc = self._err_fc[k]
            if fc > 0.0:
                err[k] += dt_s / (dt_s + 1.0 / (2.0 * math.pi * fc)) * (e[k] - err[k])
            else:
                err[k] = e[k]
        return (err[0], err[1], err[2])

    def set_saturation(self, saturation: Saturation) -> None:
        """Mixer feedback for anti-windup: +1/−1 where more positive/negative torque was not achieved."""
        self._sat = saturation

    def update(self, rate_frd_rad_s: Vec3, rate_sp_frd_rad_s: Vec3, angular_accel_frd_rad_s2: Vec3,
               dt_s: float, landed: bool) -> Vec3:
        """One controller step; returns the normalized torque (roll, pitch, yaw), each in [−1, 1]."""
        # The three axes written out (the same operations, in the same order, as one loop over
        # them): this runs every physics step, and the loop's indexing was a third of its cost.
        p0, p1, p2 = self.p
        d0, d1, d2 = self.d
        f0, f1, f2 = self.ff
        w0, w1, w2 = rate_frd_rad_s
        a0, a1, a2 = angular_accel_frd_rad_s2
        integ = self._int
        g0, g1, g2 = integ
        s0, s1, s2 = rate_sp_frd_rad_s
        e0, e1, e2 = s0 - w0, s1 - w1, s2 - w2
        q0, q1, q2 = self._filter_error((e0, e1, e2), dt_s) if self._shaped else (e0, e1, e2)
        t0 = p0 * q0 + g0 - d0 * a0 + f0 * s0
        t1 = p1 * q1 + g1 - d1 * a1 + f1 * s1
        t2 = p2 * q2 + g2 - d2 * a2 + f2 * s2
        if self._yaw_fc > 0.0:
            a = dt_s / (dt_s + 1.0 / (2.0 * math.pi * self._yaw_fc))
            self._yaw_out += a * ((-1.0 if t2 < -1.0 else (1.0 if t2 > 1.0 else t2)) - self._yaw_out)
            t2 = self._yaw_out
        if not landed:
            i0, i1, i2 = self.i
            l0, l1, l2 = self.int_lim
            sat0, sat1, sat2 = self._sat
            # Do not wind further into a saturation the mixer reported.
            if (sat0 > 0 and e0 > 0.0) or (sat0 < 0 and e0 < 0.0):
                e0 = 0.0
            if (sat1 > 0 and e1 > 0.0) or (sat1 < 0 and e1 < 0.0):
                e1 = 0.0
            if (sat2 > 0 and e2 > 0.0) or (sat2 < 0 and e2 < 0.0):
                e2 = 0.0
            fade = e0 / _I_FADE_RAD_S
            fade = 1.0 - fade * fade
            if fade > 0.0:
                v = g0 + fade * i0 * e0 * dt_s
                integ[0] = -l0 if v < -l0 else (l0 if v > l0 else v)
            fade = e1 / _I_FADE_RAD_S
            fade = 1.0 - fade * fade
            if fade > 0.0:
                v = g1 + fade * i1 * e1 * dt_s
                integ[1] = -l1 if v < -l1 else (l1 if v > l1 else v)
            fade = e2 / _I_FADE_RAD_S
            fade = 1.0 - fade * fade
            if fade > 0.0:
                v = g2 + fade * i2 * e2 * dt_s
                integ[2] = -l2 if v < -l2 else (l2 if v > l2 else v)
        return (-1.0 if t0 < -1.0 else (1.0 if t0 > 1.0 else t0),
                -1.0 if t1 < -1.0 else (1.0 if t1 > 1.0 else t1),
                -1.0 if t2 < -1.0 else (1.0 if t2 > 1.0 else t2))


class _LowPass2p:
    """ArduPilot's ``LowPassFilter2p`` (``DigitalBiquadFilter``): a 2-pole Butterworth at *cutoff_hz*
    sampled at *sample_hz*, started at the first input (its DC state)."""

    __slots__ = ("_a1", "_a2", "_b0", "_d1", "_d2", "_started")

    def __init__(self, sample_hz: float, cutoff_hz: float) -> None:
        ohm = math.tan(math.pi * cutoff_hz / sample_hz)
        c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
        self._b0 = ohm * ohm / c  # b1 = 2 b0, b2 = b0
        self._a1 = 2.0 * (ohm * ohm - 1.0) / c
        self._a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
        self._d1 = self._d2 = 0.0
        self._started = False

    def reset(self) -> None:
        self._started = False

    def apply(self, x: float) -> float:
        if not self._started:
            self._started = True
            self._d1 = self._d2 = x / (4.0 * self._b0)  # b0 + b1 + b2 = 4 b0: the output starts at x
        d0 = x - self._d1 * self._a1 - self._d2 * self._a2
        out = self._b0 * (d0 + 2.0 * self._d1 + self._d2)
        self._d2, self._d1 = self._d1, d0
        return out


def _alpha(cutoff_hz: float, dt_s: float) -> float:
    """AC_PID's first-order filter factor dt / (dt + 1/(2π f)); 1 (no filter) for f = 0."""
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz)) if cutoff_hz > 0.0 else 1.0


class ArduPilotRateControl:
    """ArduCopter's rate loop (AC_PID per axis on a filtered gyro) → normalized torque (−1..1 per axis).

    The same interface as :class:`RateControl`; the equations are in the module docstring.
    """

    __slots__ = ("_alphas", "_d", "_dt", "_e", "_gains", "_gyro", "_int", "_lpf", "_sat", "_started", "_t",
                 "d", "ff", "i", "int_lim", "p")

    def __init__(self, gains: RateControlGains) -> None:
        self._gains = gains
        self.p, self.i, self.d = gains.p, gains.i, gains.d
        self.ff, self.int_lim = gains.ff, gains.int_lim
        self._dt = 0.0
        self._alphas: tuple[tuple[float, float, float], ...] = ()
        self._lpf: list[_LowPass2p] = []
        self._int = [0.0, 0.0, 0.0]
        self._sat: Saturation = _NO_SATURATION
        self.reset_integral()

    @property
    def integral(self) -> Vec3:
        return (self._int[0], self._int[1], self._int[2])

    @property
    def gyro(self) -> Vec3 | None:
        """The filtered gyro of the last step, FRD rad/s (None before the first step)."""
        return self._gyro

    def reset_integral(self) -> None:
        """Clear the integrators and restart every filter from its next input (AC_PID ``reset_filter``)."""
        self._int = [0.0, 0.0, 0.0]
        self._t = [0.0, 0.0, 0.0]
        self._e = [0.0, 0.0, 0.0]
        self._d = [0.0, 0.0, 0.0]
        self._started = False
        self._gyro: Vec3 | None = None
        for f in self._lpf:
            f.reset()

    def set_saturation(self, saturation: Saturation) -> None:
        """Mixer feedback: an axis that saturated (either sign) may only shrink its integrator."""
        self._sat = saturation

    def _setup(self, dt_s: float) -> None:
        g = self._gains
        self._dt = dt_s
        self._alphas = tuple((_alpha(g.target_cutoff_hz[k], dt_s), _alpha(g.error_cutoff_hz[k], dt_s),
                              _alpha(g.derivative_cutoff_hz[k], dt_s)) for k in range(3))
        self._lpf = [_LowPass2p(1.0 / dt_s, g.gyro_cutoff_hz) for _ in range(3)] if g.gyro_cutoff_hz > 0.0 else []

    def update(self, rate_frd_rad_s: Vec3, rate_sp_frd_rad_s: Vec3, angular_accel_frd_rad_s2: Vec3,
               dt_s: float, landed: bool) -> Vec3:
        """One loop step; returns the normalized torque (roll, pitch, yaw), each in [−1, 1]."""
        if dt_s != self._dt:
            self._setup(dt_s)
        lpf = self._lpf
        gyro = (lpf[0].apply(rate_frd_rad_s[0]), lpf[1].apply(rate_frd_rad_s[1]),
                lpf[2].apply(rate_frd_rad_s[2])) if lpf else rate_frd_rad_s
        self._gyro = gyro
        tgt, err, der, integ = self._t, self._e, self._d, self._int
        out = [0.0, 0.0, 0.0]
        for k in range(3):
            a_t, a_e, a_d = self._alphas[k]
            if not self._started:
                tgt[k] = rate_sp_frd_rad_s[k]
                err[k] = tgt[k] - gyro[k]
                der[k] = 0.0
            else:
                tgt[k] += a_t * (rate_sp_frd_rad_s[k] - tgt[k])
                last = err[k]
                err[k] += a_e * (tgt[k] - gyro[k] - err[k])
                der[k] += a_d * ((err[k] - last) / dt_s - der[k])
            e = err[k]
            if not landed:
                v = integ[k]
                # AC_PID::update_i: with the axis limited, the integrator may only move toward zero.
                if self._sat[k] == 0 or (v > 0.0 > e) or (v < 0.0 < e):
                    lim = self.int_lim[k]
                    v += self.i[k] * e * dt_s
                    integ[k] = -lim if v < -lim else (lim if v > lim else v)
            t = self.p[k] * e + integ[k] + self.d[k] * der[k] + self.ff[k] * tgt[k]
            out[k] = -1.0 if t < -1.0 else (1.0 if t > 1.0 else t)
        self._started = True
        return (out[0], out[1], out[2])


def make_rate_control(gains: RateControlGains) -> RateControl | ArduPilotRateControl:
    """The rate loop *gains* describe (``style``)."""
    return ArduPilotRateControl(gains) if gains.style == "ardupilot" else RateControl(gains)


def _desaturation_gain(vec: Motors, u: list[float], u_max: float) -> float:
    """PX4 computeDesaturationGain: the k that brings u + k·vec back inside [0, u_max] as far as possible.

    Each motor out of range asks for k_i = (bound − u_i)/vec_i; the result is min(0, k_i) + max(0, k_i).
    (PX4 skips motors with |vec_i| < 0.2; every quad-X entry is ≥ 1/√2.)
    """
    k_min = k_max = 0.0
    for j in range(4):
        a = u[j]
        if a < 0.0:
            k = -a / vec[j]
        elif a > u_max:
            k = (u_max - a) / vec[j]
        else:
            continue
        if k < k_min:
            k_min = k
        if k > k_max:
            k_max = k
    return k_min + k_max


def _desaturate(u: list[float], vec: Motors, increase_only: bool = False, u_max: float = 1.0) -> None:
    """PX4 desaturateActuators (in place): one full correction, then half of the remaining one."""
    if 0.0 <= u[0] <= u_max and 0.0 <= u[1] <= u_max and 0.0 <= u[2] <= u_max and 0.0 <= u[3] <= u_max:
        return  # both gains would be 0
    gain = _desaturation_gain(vec, u, u_max)
    if increase_only and gain < 0.0:
        return
    u[0] += gain * vec[0]
    u[1] += gain * vec[1]
    u[2] += gain * vec[2]
    u[3] += gain * vec[3]
    gain = 0.5 * _desaturation_gain(vec, u, u_max)
    u[0] += gain * vec[0]
    u[1] += gain * vec[1]
    u[2] += gain * vec[2]
    u[3] += gain * vec[3]


def mix_quad_x(roll: float, pitch: float, yaw: float, thrust: float) -> tuple[Motors, Saturation]:
    """Normalized torques (−1..1) and collective thrust (0..1) → motor commands 0..1 (PX4 order).

    Returns the commands and the per-axis saturation flags for :meth:`RateControl.set_saturation`.
    """
    r, q = roll * _S, pitch * _S
    a1, a2, a3, a4 = thrust - r + q, thrust + r - q, thrust + r + q, thrust - r - q
    u1, u2, u3, u4 = a1 + yaw, a2 + yaw, a3 - yaw, a4 - yaw
    # Fast path: nothing saturates before or after adding yaw, so every PX4 desaturation is a no-op.
    if (0.0 <= a1 <= 1.0 and 0.0 <= a2 <= 1.0 and 0.0 <= a3 <= 1.0 and 0.0 <= a4 <= 1.0
            and 0.0 <= u1 <= 1.0 and 0.0 <= u2 <= 1.0 and 0.0 <= u3 <= 1.0 and 0.0 <= u4 <= 1.0):
        return (u1, u2, u3, u4), _NO_SATURATION
    u = [a1, a2, a3, a4]
    _desaturate(u, _THRUST_Z, increase_only=True)  # only ever reduce thrust (airmode off)
    _desaturate(u, _ROLL)
    _desaturate(u, _PITCH)
    u[0] += yaw
    u[1] += yaw
    u[2] -= yaw
    u[3] -= yaw
    _desaturate(u, _YAW, u_max=1.0 + _YAW_MARGIN)
    _desaturate(u, _THRUST_Z, increase_only=True)
    c1, c2, c3, c4 = (0.0 if x < 0.0 else (1.0 if x > 1.0 else x) for x in u)
    # Achieved torque from the clipped commands: the mix columns are orthogonal, so each axis is the
    # projection c·col / |col|² (|roll|² = |pitch|² = 2, |yaw|² = 4); unallocated = wanted − achieved.
    sat = (_sign_eps(roll - _S * (-c1 + c2 + c3 - c4) * 0.5),
           _sign_eps(pitch - _S * (c1 - c2 + c3 - c4) * 0.5),
           _sign_eps(yaw - (c1 + c2 - c3 - c4) * 0.25))
    return (c1, c2, c3, c4), sat


def _sign_eps(unallocated: float) -> int:
    return 1 if unallocated > _FLT_EPSILON else (-1 if unallocated < -_FLT_EPSILON else 0)
