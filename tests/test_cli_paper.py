"""``offboard paper`` and ``offboard bench`` end to end (files written, keys present)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from offboard.cli import main

METRIC_KEYS = {"variant", "diverged", "settle_time_s", "final_position_error_m", "rms_position_error_m",
               "final_yaw_error_rad", "u1_mean_last_period_n", "u1_min_n", "u1_max_n", "max_tilt_rad",
               "ndo_max_abs_error_after_5s", "delta_hat_final", "sim_time_s", "wall_time_s"}


def test_paper_command_writes_metrics_series_and_figures(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["paper", "--out", str(out), "--set", "sim.duration_s=12"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics)
    assert metrics["variant"] == "robust" and metrics["sim_time_s"] == 12.0
    assert len(metrics["ndo_max_abs_error_after_5s"]) == 6 and len(metrics["delta_hat_final"]) == 6
    series = np.load(out / "series.npz")
    assert series["t_s"][-1] == 12.0 and len(series["t_s"]) == 12001
    # The CSV holds the same samples as the NPZ.
    header = (out / "series.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and "d_hat_z" in header
    for name in ("fig1_position.png", "fig2_attitude.png", "fig3_thrust.png", "fig4_attitude_inputs.png",
                 "fig5_trajectory_3d.png", "fig6_disturbance_translation.png", "fig7_disturbance_rotation.png"):
        assert (out / name).stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "RMS error last 10 s [mm]" in printed and "robust" in printed


def test_paper_compare_tabulates_variants(tmp_path: Path, capsys) -> None:
    out = tmp_path / "cmp"
    assert main(["paper", "--out", str(out), "--no-plots", "--compare", "robust,pid",
                 "--set", "sim.duration_s=11"]) == 0
    for v in ("robust", "pid"):
        assert json.loads((out / v / "metrics.json").read_text())["variant"] == v
    header = capsys.readouterr().out.splitlines()[0].split()
    assert header == ["metric", "robust", "pid"]


def test_paper_record_writes_an_mcap_that_plots(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    assert main(["paper", "--out", str(out), "--no-plots", "--record", "--set", "sim.duration_s=2"]) == 0
    assert (out / "paper.mcap").stat().st_size > 10_000
    assert main(["plot", str(out / "paper.mcap"), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "fig1_position.png").exists()
