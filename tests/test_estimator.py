"""The mock's estimator model (sitl_mock/estimator.py): exact statistics of its error processes,
publication timing, delay, determinism, and — when ../shared/sitl is present — the fit to PX4's EKF."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from offboard.frames import euler_from_quat, quat_from_euler
from sitl_mock.config import load_mock_config
from sitl_mock.estimator import AxisErrors, Estimator, EstimatorConfig, correlation_time_s, error_statistics

SITL = Path(__file__).resolve().parents[2] / "shared" / "sitl"
ZERO = AxisErrors(mean=(0.0, 0.0, 0.0), sigma=(0.0, 0.0, 0.0), tau_s=(1.0, 1.0, 1.0), smooth_s=(0.0, 0.0, 0.0))


class FakePhysics:
    """The attributes the estimator reads, set by the test."""

    def __init__(self) -> None:
        self.pos_ned_m = (1.0, 2.0, -3.0)
        self.vel_ned_m_s = (0.1, -0.2, 0.3)
        self.q_ned_frd = quat_from_euler(0.1, -0.2, 0.3)
        self.omega_frd_rad_s = (0.01, 0.02, 0.03)
        self.specific_force_frd_m_s2 = (0.0, 0.0, -9.81)

    @property
    def gyro_frd_rad_s(self):  # no gyro filter: the true rates (Multirotor.gyro_frd_rad_s)
        return self.omega_frd_rad_s


def config(**kw) -> EstimatorConfig:
    base = EstimatorConfig(model="ekf", seed=7, position_rate_hz=125.0, attitude_rate_hz=250.0, delay_s=0.0,
                           position_ned_m=ZERO, velocity_ned_m_s=ZERO, attitude_rad=ZERO, gyro_noise_rad_s=0.0)
    return replace(base, **kw)


def run(est: Estimator, seconds: float, dt_us: int = 1000) -> dict[str, np.ndarray]:
    """Step the estimator at the physics rate; one row per position publication."""
    rows: dict[str, list] = {"t": [], "pos": [], "vel": [], "att": []}
    last = -1
    for k in range(1, round(seconds * 1e6 / dt_us) + 1):
        est.update(k * dt_us)
        if est.t_position_us != last:
            last = est.t_position_us
            rows["t"].append(last * 1e-6)
            rows["pos"].append(est.pos_ned_m)
            rows["vel"].append(est.vel_ned_m_s)
            rows["att"].append(euler_from_quat(est.q_ned_frd))
    return {k: np.asarray(v) for k, v in rows.items()}


def test_ideal_is_the_physics_itself() -> None:
    phys = FakePhysics()
    est = Estimator(config(model="ideal"), phys, 1000)  # type: ignore[arg-type]
    assert est.output is phys
    est.update(5000)
    assert est.position_stamp_us(5000) == 5000 and est.attitude_stamp_us(5000) == 5000


def test_zero_error_model_reports_truth_and_publishes_on_its_own_schedule() -> None:
    phys = FakePhysics()
    est = Estimator(config(), phys, 1000)  # type: ignore[arg-type]
    est.reset(0)
    assert est.output is est
    times_pos, times_att = set(), set()
    for k in range(1, 101):
        est.update(k * 1000)
        times_pos.add(est.t_position_us)
        times_att.add(est.t_attitude_us)
    # 125 Hz = every 8 ms, 250 Hz = every 4 ms, at exact multiples (the physics steps are 1 ms).
    assert sorted(times_pos) == list(range(0, 100_001, 8000))
    assert sorted(times_att) == list(range(0, 100_001, 4000))
    assert est.pos_ned_m == phys.pos_ned_m and est.vel_ned_m_s == phys.vel_ned_m_s
    assert est.q_ned_frd == pytest.approx(phys.q_ned_frd, abs=1e-15)
    assert est.omega_frd_rad_s == phys.omega_frd_rad_s
    assert est.specific_force_frd_m_s2 == phys.specific_force_frd_m_s2  # the accelerometer: not estimated


def test_gauss_markov_statistics_match_the_model() -> None:
    """With no lag, each axis is AR(1) at the publication interval: std = sigma, and the
    autocorrelation at lag k is exp(-k·dt/tau), so the 1/e lag is tau rounded up to a sample."""
    sig, tau = (0.1, 0.4, 0.2), (0.5, 1.0, 2.0)
    ax = AxisErrors(mean=(0.5, -0.25, 0.0), sigma=sig, tau_s=tau, smooth_s=(0.0, 0.0, 0.0))
    est = Estimator(config(position_ned_m=ax), FakePhysics(), 1000)  # type: ignore[arg-type]
    est.reset(0)
    out = run(est, 2000.0, dt_us=8000)  # one update per publication
    err = out["pos"] - np.array(FakePhysics().pos_ned_m)
    for i in range(3):
        e = err[:, i]
        n_eff = len(e) * 0.008 / (2 * tau[i])  # independent samples of an AR(1) mean/variance
        assert e.mean() == pytest.approx(ax.mean[i], abs=4 * sig[i] / math.sqrt(n_eff))
        assert e.std() == pytest.approx(sig[i], rel=4 / math.sqrt(n_eff))
        assert correlation_time_s(e, 0.008) == pytest.approx(math.ceil(tau[i] / 0.008) * 0.008, abs=0.15 * tau[i])
    # the other quantities were configured error-free
    assert np.abs(out["vel"] - np.array(FakePhysics().vel_ned_m_s)).max() == 0.0


def test_lag_shrinks_the_increments_as_the_cascade_predicts() -> None:
    """s = β/(1 − c z⁻¹) g, c = 1 − β, g AR(1) with φ: var(s) = β²σ²(1 + cφ)/((1 − c²)(1 − cφ)),
    and the increments of s are those of a smooth process: much smaller than g's √(2(1 − φ))σ."""
    sig, tau, sm, dt = 0.4, 6.0, 0.02, 0.008
    ax = AxisErrors(mean=(0.0, 0.0, 0.0), sigma=(sig, sig, sig), tau_s=(tau, tau, tau), smooth_s=(sm, sm, sm))
    est = Estimator(config(velocity_ned_m_s=ax), FakePhysics(), 1000)  # type: ignore[arg-type]
    est.reset(0)
    out = run(est, 1500.0, dt_us=8000)
    e = (out["vel"] - np.array(FakePhysics().vel_ned_m_s)).ravel(order="F")
    phi, beta = math.exp(-dt / tau), 1 - math.exp(-dt / sm)
    c = 1 - beta
    var_s = beta**2 * sig**2 * (1 + c * phi) / ((1 - c * c) * (1 - c * phi))
    assert np.var(e) == pytest.approx(var_s, rel=0.15)
    inc = np.diff((out["vel"] - np.array(FakePhysics().vel_ned_m_s))[:, 1])
    raw = math.sqrt(2 * (1 - phi)) * sig
    assert inc.std() < 0.5 * raw  # the point of the lag: PX4's EKF output is smoother than a bare GM


def test_attitude_errors_add_to_the_euler_angles_and_gyro_noise_is_white() -> None:
    ax = AxisErrors(mean=(0.01, -0.02, 0.03), sigma=(0.0, 0.0, 0.0), tau_s=(1.0, 1.0, 1.0), smooth_s=(0.0, 0.0, 0.0))
    phys = FakePhysics()
    est = Estimator(config(attitude_rad=ax, gyro_noise_rad_s=0.05), phys, 1000)  # type: ignore[arg-type]
    est.reset(0)
    omegas = []
    for k in range(1, 20001):
        est.update(k * 1000)
        if k % 4 == 0:
            omegas.append(est.omega_frd_rad_s)
    assert euler_from_quat(est.q_ned_frd) == pytest.approx((0.11, -0.22, 0.33), abs=1e-12)
    w = np.asarray(omegas) - np.array(phys.omega_frd_rad_s)
    assert w.std(axis=0) == pytest.approx([0.05] * 3, rel=0.05)
    assert abs(np.corrcoef(w[1:, 0], w[:-1, 0])[0, 1]) < 0.05


def test_delay_reports_the_truth_of_delay_s_ago() -> None:
    phys = FakePhysics()
    est = Estimator(config(delay_s=0.02), phys, 1000)  # type: ignore[arg-type]
    est.reset(0)
    for k in range(1, 200):
        t_us = k * 1000
        phys.pos_ned_m = (t_us * 1e-6, 0.0, 0.0)  # x = t
        est.update(t_us)
    # last publication at 192 ms reports the truth of the newest update at or before 172 ms:
    # updates run at every 4 ms (attitude) and 8 ms (position) publication, so 172 ms itself.
    assert est.t_position_us == 192_000
    assert est.pos_ned_m[0] == pytest.approx(0.172, abs=1e-12)


def test_same_seed_same_errors_other_seed_other_errors() -> None:
    cfg = load_mock_config("px4").estimator
    a = run(Estimator(cfg, FakePhysics(), 1000), 5.0)  # type: ignore[arg-type]
    b = run(Estimator(cfg, FakePhysics(), 1000), 5.0)  # type: ignore[arg-type]
    c = run(Estimator(replace(cfg, seed=cfg.seed + 1), FakePhysics(), 1000), 5.0)  # type: ignore[arg-type]
    assert np.array_equal(a["pos"], b["pos"]) and np.array_equal(a["att"], b["att"])
    assert not np.array_equal(a["pos"], c["pos"])


def test_shipped_defaults_ekf_for_both_personalities() -> None:
    assert load_mock_config("px4").estimator.model == "ekf"
    assert load_mock_config("ardupilot").estimator.model == "ekf"
    assert load_mock_config("px4", sets=["estimator.model=ideal"]).estimator.model == "ideal"


def test_a_typo_in_the_estimator_names_the_key() -> None:
    from offboard.conf import ConfigError
    with pytest.raises(ConfigError, match=r"estimator\.position_ned_m\.sigmaa"):
        load_mock_config("px4", sets=["estimator.position_ned_m.sigmaa=[0, 0, 0]"])
    with pytest.raises(ConfigError, match=r"estimator\.velocity_ned_m_s\.tau_s"):
        load_mock_config("px4", sets=["estimator.velocity_ned_m_s.tau_s=[0.0, 1.0, 1.0]"])


# -- the fit (when ../shared/sitl is present) ------------------------------------------------------

def _px4_ulog_error(name: str, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pyulog = pytest.importorskip("pyulog")
    path = SITL / name
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/sitl is optional)")
    log = pyulog.ULog(str(path), ["vehicle_local_position", "vehicle_local_position_groundtruth"])
    topics = {d.name: d.data for d in log.data_list}
    est, gt = topics["vehicle_local_position"], topics["vehicle_local_position_groundtruth"]
    tg = gt["timestamp"] * 1e-6
    m = (tg > t0) & (tg < t1)
    te = est["timestamp"] * 1e-6
    err = np.column_stack([np.interp(tg[m], te, est[k]) - gt[k][m] for k in ("vx", "vy", "vz")])
    me = (te > t0) & (te < t1)
    inc = np.column_stack([np.diff(est[k][me]) for k in ("vx", "vy", "vz")])
    return tg[m], err, inc


@pytest.mark.parametrize("name,window", [("px4-sih-hover-2p5-30-robust.ulg", (30.0, 70.0)),
                                         ("px4-sih-hover-2p5-30-pid.ulg", (155.0, 195.0))])
def test_px4_velocity_error_model_matches_the_real_ekf(name: str, window: tuple[float, float]) -> None:
    """The model, measured like the real EKF (40 s windows, estimate − SIH truth on truth's 50 Hz
    grid; increments at the 125 Hz publication), against PX4's own ULog. Tolerances: the spread of
    a 40 s window of a process with a 2-6 s correlation time is about ±30 % in std (8-20 independent
    stretches), so each axis must land within a factor 1.5; the increments, averaged over 5 000
    samples, within ±35 %."""
    t, err, inc = _px4_ulog_error(name, *window)
    real = error_statistics(t, err)
    cfg = load_mock_config("px4").estimator
    stds, taus, incs = [], [], []
    for seed in range(8):
        out = run(Estimator(replace(cfg, seed=seed), FakePhysics(), 1000), 40.0)  # type: ignore[arg-type]
        e = out["vel"] - np.array(FakePhysics().vel_ned_m_s)
        grid = np.arange(0.0, 40.0, 0.02)
        s = error_statistics(grid, np.column_stack([np.interp(grid, out["t"], e[:, i]) for i in range(3)]))
        stds.append(s.std)
        taus.append(s.correlation_time_s)
        incs.append(np.diff(e, axis=0).std(axis=0))
    model_std, model_tau, model_inc = (np.mean(x, axis=0) for x in (stds, taus, incs))
    for i in range(3):
        assert model_std[i] / real.std[i] == pytest.approx(1.0, abs=0.5), (i, model_std, real.std)
        assert model_tau[i] / real.correlation_time_s[i] == pytest.approx(1.0, abs=0.5)
        assert model_inc[i] / inc.std(axis=0)[i] == pytest.approx(1.0, abs=0.35), (i, model_inc, inc.std(axis=0))


@pytest.mark.parametrize("name,window", [("px4-sih-hover-2p5-30-robust.ulg", (30.0, 70.0)),
                                         ("px4-sih-hover-2p5-30-pid.ulg", (155.0, 195.0))])
def test_px4_position_estimate_is_as_smooth_as_the_real_ekf(name: str, window: tuple[float, float]) -> None:
    """What a law differentiates: the second differences of the published position (8 ms apart).
    The real ones also hold the vehicle's own accelerations, so the model's may be smaller but not
    larger: within [0.4, 1.2] × the real ones per axis (a bare Gauss-Markov error of the same σ and
    τ would be 10-20× rougher)."""
    pyulog = pytest.importorskip("pyulog")
    path = SITL / name
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/sitl is optional)")
    est = next(d.data for d in pyulog.ULog(str(path), ["vehicle_local_position"]).data_list)
    te = est["timestamp"] * 1e-6
    m = (te > window[0]) & (te < window[1])
    real = np.array([np.diff(est[k][m], 2).std() for k in ("x", "y", "z")])
    cfg = load_mock_config("px4").estimator
    model = np.mean([np.diff(run(Estimator(replace(cfg, seed=seed), FakePhysics(), 1000), 40.0)["pos"], 2, axis=0)
                     .std(axis=0) for seed in range(4)], axis=0)  # type: ignore[arg-type]
    ratio = model / real
    assert np.all((ratio > 0.4) & (ratio < 1.2)), (model, real)
