"""Linear drag in the horizontal channels' model (offboard/control/drag.py) and the tuning profiles."""

from __future__ import annotations

import math

import pytest

from offboard.conf import ConfigError
from offboard.control.config import DragConfig
from offboard.control.drag import LinearDrag
from offboard.daemon.config import load_daemon_settings

CFG = DragConfig(enabled=True, initial_1_s=None, adaptive=True, gain_s_m2=0.2, min_speed_m_s=0.3, max_1_s=2.0)


def test_adaptation_converges_geometrically_to_the_true_drag() -> None:
    """With the residual d = −(D − D̂) v the update is D − D̂ ← (D − D̂)(1 − γ h |v|²): exactly geometric."""
    drag, true_d, h = LinearDrag(CFG, model_drag_1_s=0.175), 1.0, 0.01
    v = (1.2, -0.9)
    for k in range(1, 2001):
        resid = -(true_d - drag.d_1_s)
        drag.adapt(h, resid * v[0], resid * v[1], *v)
        expect = true_d - (true_d - 0.175) * (1 - 0.2 * h * (v[0] ** 2 + v[1] ** 2)) ** k
        assert drag.d_1_s == pytest.approx(expect, abs=1e-12)
    assert drag.d_1_s == pytest.approx(1.0, abs=2e-4)  # 0.825 (1 − 0.0045)^2000 = 1.0e-4 left


def test_held_in_hover_projected_and_reset_to_the_model() -> None:
    drag = LinearDrag(CFG, model_drag_1_s=0.35)
    drag.adapt(0.01, 5.0, 5.0, 0.2, 0.2)  # |v| = 0.28 m/s <= 0.3: nothing to learn from
    assert drag.d_1_s == 0.35
    for _ in range(10000):
        drag.adapt(0.01, -50.0, 0.0, 1.0, 0.0)  # pushes D̂ up without bound: projected
    assert drag.d_1_s == 2.0
    for _ in range(10000):
        drag.adapt(0.01, 50.0, 0.0, 1.0, 0.0)
    assert drag.d_1_s == 0.0
    drag.reset()
    assert drag.d_1_s == 0.35
    fixed = LinearDrag(DragConfig(enabled=True, initial_1_s=0.5, adaptive=False, gain_s_m2=0.2, min_speed_m_s=0.3,
                                  max_1_s=2.0), model_drag_1_s=0.35)
    fixed.adapt(0.01, -5.0, 0.0, 2.0, 0.0)
    assert fixed.d_1_s == 0.5  # not adaptive: the configured value, not the model's


def test_drag_belongs_to_rate_output_mode_and_feeds_the_model() -> None:
    """A step with velocity and no disturbance: the x channel's U includes +D̂ v / g (f = −D̂ v)."""
    from offboard.control.ndo_sbc import NdoSbcController
    from offboard.control.types import Reference, VehicleState

    cfg = load_daemon_settings().controller
    assert cfg.drag.enabled and cfg.drag.initial_1_s is None
    ctrl = NdoSbcController(cfg, output="rates")
    af = cfg.model.airframe
    assert af is not None and ctrl.drag is not None
    assert ctrl.drag.d_1_s == pytest.approx(af.drag_coeff_frd_n_per_m_s[0] / cfg.model.mass_kg)
    assert NdoSbcController(cfg, output="torque").drag is None  # the paper's plant has no drag
    st = VehicleState(pos_enu_m=(0.0, 0.0, 3.0), vel_enu_m_s=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, 0.0),
                      euler_rate_rad_s=(0.0, 0.0, 0.0))
    out = ctrl.step(0.0, st, Reference(pos_enu_m=(0.0, 0.0, 3.0), yaw_rad=0.0))
    assert out.signals.drag_1_s == ctrl.drag.d_1_s


def test_tuning_profiles_layer_over_the_defaults_and_unknown_ones_are_named() -> None:
    default = load_daemon_settings()
    assert default.tuning is None and default.controller.gains.x.a == 2.0
    exact = load_daemon_settings(sets=["tuning=exact-telemetry"])
    g = exact.controller.gains
    assert (g.x.c, g.x.k, g.x.h, g.x.a, g.x.boundary_width, g.roll.c) == (1.0, 1.0, 2.0, 30.0, 1.0, 6.5)
    assert not exact.controller.velocity_filter.enabled and not exact.controller.drag.enabled
    # --set still wins over the profile
    assert load_daemon_settings(sets=["tuning=exact-telemetry", "controller.gains.x.a=7"]).controller.gains.x.a == 7
    with pytest.raises(ConfigError, match=r"no tuning profile 'exact-telemetri'.*exact-telemetry"):
        load_daemon_settings(sets=["tuning=exact-telemetri"])


def test_the_demo_flies_exact_telemetry_tuning_only_on_an_ideal_mock() -> None:
    from offboard.demo import exact_telemetry_tuning
    from sitl_mock.config import load_mock_config

    assert exact_telemetry_tuning(load_mock_config("px4", sets=["estimator.model=ideal"])) == [
        ({"tuning": "exact-telemetry"}, "the embedded mock reports exact truth (estimator.model: ideal)")]
    assert exact_telemetry_tuning(load_mock_config("px4")) == []
    assert math.isfinite(load_mock_config("px4").estimator.position_rate_hz)


def _figure8_tracking_rms(extra: list[str]) -> tuple[float, float]:
    """Tracking RMS after half a lap (m) and the learnt drag (1/s): the defaults flown on PX4 SIH's airframe
    with exact telemetry (the calibrated estimate off, so only the model errors are left)."""
    import asyncio

    import numpy as np

    from offboard.demo import run_demo
    from offboard.hil.runner import segment_times
    from offboard.metrics import tracking_segment_metrics

    run = asyncio.run(run_demo("px4", sets=["mission=figure8", "mock.vehicle=px4-sih-quadx",
                                            "mock.estimator.model=ideal", "mock.disturbance=[]",
                                            "offboard.tuning=null", *extra]))
    series = {k: np.asarray(v, dtype=float) for k, v in run.result.record.rows.items()}
    t_last = float(series["t_s"][series["flying"] > 0.5][-1])
    (_, t0, t1, _, _), = [s for s in segment_times(run.mission_log, t_last) if s[0] == 1]
    m = tracking_segment_metrics(series, t0, t1, steady_after_s=run.mission.segments[1].period_s / 2)
    return m["rms_tracking_error_steady_m"], float(run.result.record.rows.get("drag_1_s", [math.nan])[-1])


@pytest.mark.slow
def test_learnt_drag_carries_the_figure_eight_feed_forward() -> None:
    """SIH's drag is 1.0 1/s (SIH_KDV / SIH_MASS), which the paper's model (f = 0) leaves to an observer that the
    defaults keep slow (a = 2): on exact telemetry the defaults track the figure-eight within 4 cm after half a
    lap (measured 28 mm), and without the drag model more than 4x that (measured 189 mm)."""
    with_drag, _ = _figure8_tracking_rms([])
    without, _ = _figure8_tracking_rms(["offboard.controller.drag.enabled=false"])
    assert with_drag < 0.04, with_drag
    assert without > 4 * with_drag, (with_drag, without)


def test_x_y_take_the_thrust_the_z_observer_says_acts() -> None:
    """With ``xy_thrust_from_observer`` the x, y channels divide their acceleration by u1/m + d̂_z/cos tilt (the
    thrust per mass that acts, by the z observer) instead of u1/m: here the z observer says 1.5 m/s² of thrust is
    missing, so the same reference acceleration asks for u1/m / (u1/m − 1.5) times the tilt."""
    from offboard.control.ndo_sbc import NdoSbcController
    from offboard.control.types import Reference, VehicleState

    st = VehicleState(pos_enu_m=(0.0, 0.0, 3.0), vel_enu_m_s=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, 0.0),
                      euler_rate_rad_s=(0.0, 0.0, 0.0))
    ref = Reference(pos_enu_m=(0.0, 0.0, 3.0), yaw_rad=0.0, acc_enu_m_s2=(1.0, 0.0, 0.0))

    def first_step(on: bool) -> tuple[float, float]:
        cfg = load_daemon_settings(sets=[f"controller.xy_thrust_from_observer={str(on).lower()}",
                                         "controller.prefilter.enabled=false"]).controller
        ctrl = NdoSbcController(cfg, output="rates")
        ctrl.observers[2].reset(d_hat=-1.5)  # the first step advances no observer: d̂_z stays −1.5
        out = ctrl.step(0.0, st, ref)
        assert out.signals.d_hat[2] == -1.5
        return out.signals.u_xy_cmd[0], out.thrust_n / cfg.model.mass_kg

    ux_off, spec = first_step(False)
    ux_on, spec_on = first_step(True)
    assert spec_on == spec  # the z channel is the same either way
    assert ux_on / ux_off == pytest.approx(spec / (spec - 1.5), rel=1e-9)
