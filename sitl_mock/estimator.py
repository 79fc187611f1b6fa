"""What the mock's autopilot *believes*: an estimator model between the physics' truth and every
message derived from the estimate (ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ODOMETRY,
GLOBAL_POSITION_INT) and the autopilot's own Hold / Land / Takeoff control.

A real autopilot never reports truth. PX4's EKF2 on SIH is 0.1-0.4 m off in position and up to
0.4 m/s in velocity, wandering over seconds; ArduPilot's EKF3 in SITL is millimetre-level
(``../shared/sitl/README.md``). ``estimator.model: ideal`` reports truth (the analytic tests, the
paper's reproduction, the demo); ``ekf`` (the default of both personalities) reports

    estimate(t) = truth(t − delay_s) + error(t)

per axis, with ``error = mean + s(t) + q(t)``, where ``s`` is a first-order Gauss-Markov process
(standard deviation ``sigma``, correlation time ``tau_s``) passed through a first-order lag
``smooth_s``, and ``q`` a second, fast Gauss-Markov process (``fast_sigma``, ``fast_tau_s``):

    g[k+1] = φ g[k] + sigma·√(1 − φ²)·w[k],   φ = exp(−Δt / tau_s),   w ~ N(0, 1)
    s[k+1] = s[k] + β (g[k+1] − s[k]),         β = 1 − exp(−Δt / smooth_s)   (β = 1 when smooth_s = 0)
    q[k+1] = φ_f q[k] + fast_sigma·√(1 − φ_f²)·w'[k],   φ_f = exp(−Δt / fast_tau_s)

The lagged slow part carries the wander and falls off as f⁻⁴ above 1/(2π smooth_s); the fast part
sets the sample-to-sample jitter and the high-frequency floor. Together they match a real
estimate's spectrum band by band (PX4 EKF2's velocity error falls as f⁻³ between 0.3 and 3 Hz and
flattens to f⁻¹·⁷ above): a single Gauss-Markov process of the same σ and τ has 3-5× too much power
at 1-3 Hz — where a position loop crosses over, so a law flown on it chatters twice as much as on
the real SITL — and jitters 2-3× more from one sample to the next.
Position and velocity errors are independent processes, as measured: PX4's estimated velocity is
0.1-0.4 m/s off while the derivative of its estimated position is only 0.05-0.1 m/s off, so the
two are *not* kinematically consistent. Attitude errors are added to the ZYX Euler angles (FRD
from NED). Body rates are the gyro's: the rate loop's filtered gyro (ArduPilot's INS_GYRO_FILTER, the
``gyro_frd_rad_s`` of :class:`~sitl_mock.multirotor.Multirotor`; truth without a filter) plus white
noise ``gyro_noise_rad_s`` per sample.

**Publication.** The estimate is published at ``position_rate_hz`` (position + velocity; PX4 SIH:
125 Hz, ``vehicle_local_position``) and ``attitude_rate_hz`` (``vehicle_attitude``: 250 Hz), at
exact multiples of the period in simulated time (the first physics step at or after it), and each
message carries the time of the sample it reports: a 100 Hz LOCAL_POSITION_NED stream from a 125 Hz
estimate steps its ``time_boot_ms`` by 8 or 16 ms, as on real PX4.

**Determinism.** One NumPy generator seeded by ``estimator.seed``, drawn in a fixed order (position,
velocity — each slow part, then its fast part if it has one —, attitude, gyro) at each publication:
lockstep runs stay identical. The noise sequence
depends only on the seed and the publication schedule, never on the link.

The fitted values live in ``config/mock/px4.yaml`` and ``config/mock/ardupilot.yaml`` with how they
were measured; :func:`error_statistics` is the same windowed estimator the fit used, so the fidelity
check compares like with like.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from offboard.conf import bounds
from offboard.frames import euler_from_quat, quat_from_euler

if TYPE_CHECKING:
    from sitl_mock.multirotor import Multirotor

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
_ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class AxisErrors:
    """Error model of one three-axis quantity (see the module docstring): mean + lagged Gauss-Markov."""

    #: Constant part of the error, per axis (units of the quantity).
    mean: Vec3
    #: Standard deviation of the Gauss-Markov part, per axis (units of the quantity).
    sigma: Vec3 = field(metadata=bounds(ge=0))
    #: Correlation time of the Gauss-Markov part, per axis, s.
    tau_s: Vec3 = field(metadata=bounds(gt=0))
    #: Time constant of the first-order lag applied to it, per axis, s (0: none).
    smooth_s: Vec3 = field(metadata=bounds(ge=0))
    #: Standard deviation of the fast Gauss-Markov part, per axis (0: none).
    fast_sigma: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0))
    #: Its correlation time, per axis, s.
    fast_tau_s: Vec3 = field(default=(0.05, 0.05, 0.05), metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        for name in ("mean", "sigma", "tau_s", "smooth_s", "fast_sigma", "fast_tau_s"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise ValueError(f"{name} must be finite")


@dataclass(frozen=True, slots=True)
class EstimatorConfig:
    """``estimator`` section of the mock's configuration."""

    #: ``ideal``: report truth; ``ekf``: report truth through the error model.
    model: Literal["ideal", "ekf"]
    #: Seed of the error processes.
    seed: int
    #: Publication rate of position + velocity, Hz.
    position_rate_hz: float = field(metadata=bounds(gt=0, le=1000))
    #: Publication rate of attitude + body rates, Hz.
    attitude_rate_hz: float = field(metadata=bounds(gt=0, le=1000))
    #: Age of the truth the estimate describes, s (0: an output predictor that cancels the delay).
    delay_s: float = field(metadata=bounds(ge=0, le=1))
    #: NED position error, m.
    position_ned_m: AxisErrors
    #: NED velocity error, m/s.
    velocity_ned_m_s: AxisErrors
    #: Error of the ZYX Euler angles (roll, pitch, yaw) of FRD from NED, rad.
    attitude_rad: AxisErrors
    #: White noise on the reported body rates (FRD), rad/s, per sample.
    gyro_noise_rad_s: float = field(metadata=bounds(ge=0))


class _Process:
    """Three lagged Gauss-Markov processes (one quantity), stepped at a fixed interval."""

    __slots__ = ("_a", "_af", "_b", "_beta", "_bf", "_fast", "_g", "_mean", "_q", "_s", "value")

    def __init__(self, errors: AxisErrors, dt_s: float, rng: np.random.Generator) -> None:
        phi = [math.exp(-dt_s / tau) for tau in errors.tau_s]
        self._a = phi
        self._b = [sig * math.sqrt(max(0.0, 1.0 - p * p)) for sig, p in zip(errors.sigma, phi)]
        self._beta = [1.0 if sm <= 0.0 else 1.0 - math.exp(-dt_s / sm) for sm in errors.smooth_s]
        phi_f = [math.exp(-dt_s / tau) for tau in errors.fast_tau_s]
        self._af = phi_f
        self._bf = [sig * math.sqrt(max(0.0, 1.0 - p * p)) for sig, p in zip(errors.fast_sigma, phi_f)]
        #: Draws for the fast part only when it exists, so a model without it keeps its noise sequence.
        self._fast = any(errors.fast_sigma)
        self._mean = errors.mean
        # Start in the stationary distribution, so the first seconds are like any others.
        self._g = [sig * float(w) for sig, w in zip(errors.sigma, rng.standard_normal(3))]
        self._s = list(self._g)
        self._q = ([sig * float(w) for sig, w in zip(errors.fast_sigma, rng.standard_normal(3))] if self._fast
                   else [0.0, 0.0, 0.0])
        q = self._q
        self.value: Vec3 = tuple(m + s + qi for m, s, qi in zip(self._mean, self._s, q))  # type: ignore[assignment]

    def step(self, w: Sequence[float], rng: np.random.Generator) -> Vec3:
        """One step with the standard-normal draws *w*. (The three axes written out, on plain floats:
        the same operations in the same order as a loop over numpy scalars, at a fraction of the cost.)"""
        g, s, a, b, beta, mean, q = self._g, self._s, self._a, self._b, self._beta, self._mean, self._q
        w0, w1, w2 = w
        g0 = g[0] = a[0] * g[0] + b[0] * w0
        g1 = g[1] = a[1] * g[1] + b[1] * w1
        g2 = g[2] = a[2] * g[2] + b[2] * w2
        s0 = s[0] = s[0] + beta[0] * (g0 - s[0])
        s1 = s[1] = s[1] + beta[1] * (g1 - s[1])
        s2 = s[2] = s[2] + beta[2] * (g2 - s[2])
        if self._fast:
            f0, f1, f2 = rng.standard_normal(3).tolist()
            af, bf = self._af, self._bf
            q[0] = af[0] * q[0] + bf[0] * f0
            q[1] = af[1] * q[1] + bf[1] * f1
            q[2] = af[2] * q[2] + bf[2] * f2
        self.value = (mean[0] + s0 + q[0], mean[1] + s1 + q[1], mean[2] + s2 + q[2])
        return self.value


class Estimator:
    """The estimate the autopilot publishes, updated after every physics step (:meth:`update`).

    Read it like the physics: ``pos_ned_m``, ``vel_ned_m_s``, ``q_ned_frd``, ``omega_frd_rad_s``
    (and ``specific_force_frd_m_s2`` / ``accel_ned_m_s2``, from the accelerometer, passed through); ``t_position_us`` /
    ``t_attitude_us`` are the times of the samples held. With ``model: ideal`` it *is* the physics:
    :attr:`output` is the :class:`~sitl_mock.multirotor.Multirotor` itself and every stamp is the
    current time, so an ideal mock reports exactly what it did before this module existed.
    """

    def __init__(self, cfg: EstimatorConfig, phys: Multirotor, dt_us: int) -> None:
        self.cfg, self.phys = cfg, phys
        self.ideal = cfg.model == "ideal"
        self._pos_us = max(dt_us, round(1e6 / cfg.position_rate_hz))
        self._att_us = max(dt_us, round(1e6 / cfg.attitude_rate_hz))
        self._delay_us = round(cfg.delay_s * 1e6)
        self._rng = np.random.default_rng(cfg.seed)
        rng = self._rng
        self._pos = _Process(cfg.position_ned_m, self._pos_us * 1e-6, rng)
        self._vel = _Process(cfg.velocity_ned_m_s, self._pos_us * 1e-6, rng)
        self._att = _Process(cfg.attitude_rad, self._att_us * 1e-6, rng)
        # Truth history for the delay: (t_us, pos, vel, q, omega), newest last.
        self._hist: deque[tuple[int, Vec3, Vec3, Quat, Vec3]] = deque()
        self.pos_ned_m: Vec3 = _ZERO3
        self.vel_ned_m_s: Vec3 = _ZERO3
        self.q_ned_frd: Quat = (1.0, 0.0, 0.0, 0.0)
        self.omega_frd_rad_s: Vec3 = _ZERO3
        self.t_position_us = 0
        self.t_attitude_us = 0
        self._next_pos_us = 0
        self._next_att_us = 0

    @property
    def output(self) -> Estimator | Multirotor:
        """What telemetry and the autopilot's own control read: the physics when ideal."""
        return self.phys if self.ideal else self

    @property
    def specific_force_frd_m_s2(self) -> Vec3:
        """The accelerometer (sensors are not estimated)."""
        return self.phys.specific_force_frd_m_s2

    @property
    def accel_ned_m_s2(self) -> Vec3:
        """Acceleration, NED: passed through — the EKF's comes from the accelerometer, not its states."""
        return self.phys.accel_ned_m_s2

    def reset(self, t_us: int) -> None:
        """Publish a first sample at *t_us* (boot, or the physics reset to a new state)."""
        if self.ideal:
            return
        self._hist.clear()
        self._next_pos_us = self._next_att_us = t_us
        self.update(t_us)

    def position_stamp_us(self, t_us: int) -> int:
        """Time of the position sample a message sent at *t_us* reports."""
        return t_us if self.ideal else self.t_position_us

    def attitude_stamp_us(self, t_us: int) -> int:
        return t_us if self.ideal else self.t_attitude_us

    def update(self, t_us: int) -> None:
        """After the physics step that ended at *t_us*: publish the samples that are due."""
        if self.ideal or (t_us < self._next_pos_us and t_us < self._next_att_us):
            return
        truth = self._truth(t_us)
        _, pos, vel, q, omega = truth
        normal = self._rng.standard_normal
        if t_us >= self._next_pos_us:
            ep = self._pos.step(normal(3).tolist(), self._rng)  # plain floats: the same values
            ev = self._vel.step(normal(3).tolist(), self._rng)
            self.pos_ned_m = (pos[0] + ep[0], pos[1] + ep[1], pos[2] + ep[2])
            self.vel_ned_m_s = (vel[0] + ev[0], vel[1] + ev[1], vel[2] + ev[2])
            self.t_position_us = t_us
            self._next_pos_us = (t_us // self._pos_us + 1) * self._pos_us
        if t_us >= self._next_att_us:
            ea = self._att.step(normal(3).tolist(), self._rng)
            roll, pitch, yaw = euler_from_quat(q)
            self.q_ned_frd = quat_from_euler(roll + ea[0], pitch + ea[1], yaw + ea[2])
            sig = self.cfg.gyro_noise_rad_s
            if sig > 0.0:
                wn = normal(3).tolist()
                self.omega_frd_rad_s = (omega[0] + sig * wn[0], omega[1] + sig * wn[1], omega[2] + sig * wn[2])
            else:
                self.omega_frd_rad_s = omega
            self.t_attitude_us = t_us
            self._next_att_us = (t_us // self._att_us + 1) * self._att_us

    def _truth(self, t_us: int) -> tuple[int, Vec3, Vec3, Quat, Vec3]:
        p = self.phys
        now = (t_us, p.pos_ned_m, p.vel_ned_m_s, p.q_ned_frd, p.gyro_frd_rad_s)
        if self._delay_us <= 0:
            return now
        hist = self._hist
        hist.append(now)
        # The newest sample at least delay old (the oldest one while the history is shorter).
        cutoff = t_us - self._delay_us
        while len(hist) > 1 and hist[1][0] <= cutoff:
            hist.popleft()
        return hist[0]


@dataclass(frozen=True)
class ErrorStatistics:
    """Windowed statistics of an error series (estimate − truth), per axis."""

    mean: Vec3
    std: Vec3
    #: Lag at which the autocorrelation of the (mean-removed) error first falls below 1/e, s.
    correlation_time_s: Vec3


def error_statistics(t_s: np.ndarray, err: np.ndarray) -> ErrorStatistics:
    """Statistics of *err* (N × 3, estimate − truth) sampled at times *t_s*, resampled on a uniform
    grid at the median interval — the estimator the fit in ``config/mock/px4.yaml`` used."""
    t_s = np.asarray(t_s, dtype=float)
    err = np.asarray(err, dtype=float)
    if t_s.ndim != 1 or err.shape != (len(t_s), 3) or len(t_s) < 10:
        raise ValueError("error_statistics needs at least 10 samples of a 3-axis error")
    dt = float(np.median(np.diff(t_s)))
    grid = np.arange(t_s[0], t_s[-1], dt)
    means, stds, taus = [], [], []
    for i in range(3):
        e = np.interp(grid, t_s, err[:, i])
        means.append(float(e.mean()))
        stds.append(float(e.std()))
        taus.append(correlation_time_s(e, dt))
    return ErrorStatistics(tuple(means), tuple(stds), tuple(taus))  # type: ignore[arg-type]


def correlation_time_s(e: np.ndarray, dt_s: float) -> float:
    """First lag (s) where the autocorrelation of *e* (mean removed) drops below 1/e."""
    e = np.asarray(e, dtype=float) - float(np.mean(e))
    energy = float(e @ e)
    if energy <= 0.0:
        return 0.0
    n = len(e)
    spec = np.fft.rfft(e, 2 * n)
    ac = np.fft.irfft(spec * np.conj(spec))[:n] / energy
    below = np.nonzero(ac < 1.0 / math.e)[0]
    return float(below[0] * dt_s) if len(below) else float(n * dt_s)
