"""Why the daemon's defaults are what they are: the x/y position loop of rate-output mode, linearized at
hover, on the rate-loop responses of the airframes we fly (docs/control-law.md, "A law that stays calm").

Loop (per horizontal axis, small angles, g folded into U): ẍ = φ·g with U = −(K_p e + K_d ė)/g the sliding
backstepping law with δ̂ at δ_max (K_p = kc + 1 + h(k + c) + (δ_max/ε)(k + c), K_d = k + h + δ_max/ε);
φd → command filter ω²/(s + ω)² → p = φ̇_ref + c(φ_ref − φ) → φ = G_r/s · p with the autopilot's rate
response G_r = e^(−τ_d s)/(τ s + 1), so φ/φ_ref = G_r (s + c)/(s + c G_r); plus the link latency e^(−τ_l s).
The observer is fed the realized input, so on an exact model it is outside this loop.

Rate responses: PX4 SIH, fitted to the real recordings (commanded vs measured body rate, 60 ms lag + 44 ms
delay: docs/mock-fidelity.md); the bundled mock's quad-x (30 ms motor lag, rate loop at 78 rad/s: 15 ms lag
+ 5 ms delay). Latency 10 ms (100 Hz loop, telemetry and setpoint about half a period each).
"""

from __future__ import annotations

import numpy as np

from offboard.daemon.config import load_daemon_settings

SIH = (0.06, 0.044)
QUAD_X = (0.015, 0.005)
LATENCY_S = 0.01


def margins(settings, rate_response: tuple[float, float]) -> tuple[float, float]:
    """(phase margin deg, gain margin dB) of the x loop."""
    c = settings.controller
    gx = c.gains.x
    sw = c.adaptation.delta_max / gx.boundary_width
    kp = gx.k * gx.c + 1 + gx.h * (gx.k + gx.c) + sw * (gx.k + gx.c)
    kd = gx.k + gx.h + sw
    w = np.logspace(-1, 2.5, 20000)
    s = 1j * w
    tau, delay = rate_response
    gr = np.exp(-delay * s) / (tau * s + 1)
    wcf = c.command_filter.omega_n_rad_s
    c_att = c.gains.roll.c
    loop = (kd * s + kp) / s**2 * wcf**2 / (s + wcf) ** 2 * gr * (s + c_att) / (s + c_att * gr) * np.exp(-LATENCY_S * s)
    mag, ph = np.abs(loop), np.unwrap(np.angle(loop)) * 180 / np.pi
    pm = 180 + ph[np.argmin(np.abs(mag - 1))]
    gm = -20 * np.log10(mag[np.argmin(np.abs(ph + 180))])
    return float(pm), float(gm)


def test_defaults_keep_margin_on_px4_sih_and_the_exact_telemetry_tuning_does_not() -> None:
    pm, gm = margins(load_daemon_settings(), SIH)
    assert pm >= 45 and gm >= 8, (pm, gm)
    exact = load_daemon_settings(sets=["tuning=exact-telemetry"])
    pm_fast, gm_fast = margins(exact, SIH)
    assert pm_fast < 15 and gm_fast < 3, (pm_fast, gm_fast)  # 8 deg, 0.7 dB: the chattering of the recordings
    pm_mock, gm_mock = margins(exact, QUAD_X)
    assert pm_mock >= 45 and gm_mock >= 10, (pm_mock, gm_mock)  # fine where it was tuned: the fast mock


def test_a_lower_attitude_gain_alone_does_not_save_the_fast_position_loop() -> None:
    """The issue's probe: 'a lower attitude c made things worse'. With the fast position loop, c = 4 instead of
    6.5 still leaves under 15 deg: the position loop's crossover has to come down first."""
    exact = load_daemon_settings(sets=["tuning=exact-telemetry", "controller.gains.roll.c=4",
                                       "controller.gains.pitch.c=4"])
    assert margins(exact, SIH)[0] < 15
