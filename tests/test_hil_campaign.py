"""Monte-Carlo campaigns (``offboard hil campaign``): spec loading, seeding, sampling, execution, outputs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main
from offboard.conf import ConfigError
from offboard.hil.campaign import (
    CAMPAIGN_DIR,
    Distribution,
    campaign_summary,
    curve_throttle,
    load_campaign,
    make_runs,
    nominal,
    overrides,
    run_seed,
    sample_params,
)
from offboard.hil.scenario import HIL_DIR
from sitl_mock.config import load_mock_config
from sitl_mock.multirotor import thrust_curve_factor

#: A short campaign: take-off, 15 s hover at 3 m, land (~25 s simulated, ~1.5 s wall per flight).
SHORT = f"""\
name: short
scenario: {HIL_DIR / "takeoff-hover.yaml"}
controller: robust
runs: 4
seed: 7
min_success_rate: 0.75
sample:
  mass_rel: {{dist: uniform, low: -0.2, high: 0.2}}
  hover_throttle_rel: {{dist: normal, mean: 0.0, std: 0.1, low: -0.2, high: 0.2}}
  wind_speed_m_s: {{dist: uniform, low: 0.0, high: 3.0}}
  latency_ms: {{dist: uniform, low: 0.0, high: 20.0}}
  loss_pct: {{dist: uniform, low: 0.0, high: 5.0}}
drop_criteria:
  hover_rms_error_worst_m: "its 1 cm bound is for calm air; this campaign samples wind"
"""
#: Metrics that come from the simulated flight alone (wall-clock ones such as latency_p99_ms do not repeat).
SIM_METRICS = ("rms_position_error_m", "hover_rms_error_worst_m", "hover_settle_worst_s", "max_tilt_rad",
               "final_position_error_m", "thrust_norm_max", "sim_time_s")


def _write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _same_flight(a: dict, b: dict) -> None:
    assert a["seed"] == b["seed"] and a["params"] == b["params"] and a["status"] == b["status"]
    for key in SIM_METRICS:
        va, vb = a["metrics"].get(key), b["metrics"].get(key)
        assert (va is None) == (vb is None), key
        # Lockstep flights repeat bit for bit, across processes and on Dask (tests/test_lockstep_determinism.py).
        assert va == vb, key


def test_run_seeds_depend_only_on_the_master_seed_and_the_index() -> None:
    seeds = [run_seed(7, i) for i in range(50)]
    assert seeds == [run_seed(7, i) for i in range(50)]
    assert len(set(seeds)) == 50 and all(0 <= s < 2**32 for s in seeds)
    assert seeds[:10] != [run_seed(8, i) for i in range(10)]
    # The same as NumPy's spawned children: run i of a campaign of N does not depend on N.
    child = np.random.SeedSequence(7).spawn(5)[3]
    assert run_seed(7, 3) == int(child.generate_state(1, dtype=np.uint32)[0])


def test_sampling_is_reproducible_within_ranges_and_per_parameter() -> None:
    uni = Distribution("uniform", -0.25, 0.25)
    wide = Distribution("normal", -0.25, 0.25, mean=0.0, std=1.0)  # mostly clipped
    values = [sample_params({"mass_rel": uni, "hover_throttle_rel": wide, "wind_speed_m_s":
                             Distribution("uniform", 0.0, 5.0)}, run_seed(1, i)) for i in range(400)]
    m = np.array([v["mass_rel"] for v in values])
    h = np.array([v["hover_throttle_rel"] for v in values])
    w = np.array([v["wind_direction_deg"] for v in values])
    assert m.min() >= -0.25 and m.max() <= 0.25 and m.std() == pytest.approx(0.5 / math.sqrt(12), rel=0.15)
    assert h.min() == -0.25 and h.max() == 0.25  # clipped, never past
    assert 0.6 < np.mean(np.abs(h) == 0.25) < 0.9  # P(|N(0, 1)| > 0.25) = 0.80
    assert w.min() >= 0.0 and w.max() < 360.0
    seed = run_seed(1, 0)
    assert sample_params({"mass_rel": uni}, seed) == sample_params({"mass_rel": uni}, seed)
    # Adding a parameter does not move the others' values.
    assert sample_params({"mass_rel": uni, "loss_pct": Distribution("uniform", 0, 5)}, seed)["mass_rel"] == \
        sample_params({"mass_rel": uni}, seed)["mass_rel"]


def test_sampled_values_reach_the_mock_and_the_controller(tmp_path: Path) -> None:
    spec = load_campaign(_write(tmp_path, SHORT))
    nom = nominal(spec)
    assert nom.mass_kg == 2.0 and nom.model_hover_throttle == 0.5 and nom.thrust_model == "curve"
    assert nom.plant_curve_factor == pytest.approx(2.0 / 3.0)
    mock, offb, derived = overrides({"mass_rel": 0.25, "hover_throttle_rel": 0.25, "wind_speed_m_s": 5.0,
                                     "wind_direction_deg": 90.0, "latency_ms": 30.0, "loss_pct": 10.0}, nom, 42)
    cfg = load_mock_config("px4", overrides=[(spec.scenario.mock, spec.scenario.path), (mock, "test")])
    # Same motors: the curve factor stays 2/3 and the 2.5 kg vehicle hovers where (2/3) u^2 + u/3 = 2.5 g / 58.86.
    assert thrust_curve_factor(cfg.plant) == pytest.approx(2.0 / 3.0)
    u = max(np.roots([2 / 3, 1 / 3, -2.5 * 9.81 / 58.86]))
    assert cfg.plant.mass_kg == 2.5 and cfg.plant.hover_throttle == pytest.approx(u)
    assert u == pytest.approx(0.579, abs=1e-3)
    assert cfg.wind_ned_m_s == pytest.approx((0.0, 5.0, 0.0), abs=1e-12)  # 90 deg: air moving east
    assert cfg.faults.seed == 42 and cfg.faults.inbound.latency_ms == 30.0 and cfg.faults.outbound.loss_pct == 10.0
    # Belief 0.625 is past sqrt(1/3) = 0.577, where no thrust curve exists: PX4's linear map (hover-throttle-high).
    assert offb == {"controller": {"model": {"hover_throttle": 0.625}, "thrust_model": "hover"}}
    _, offb_low, _ = overrides({"hover_throttle_rel": -0.25}, nom, 0)
    assert offb_low["controller"]["thrust_model"] == "curve"
    assert derived["plant_hover_throttle"] == pytest.approx(u)
    assert curve_throttle(0.0, 0.4) == 0.4 and curve_throttle(1.0, 0.25) == pytest.approx(0.5)


def test_curve_thrust_map_never_exceeds_full_scale() -> None:
    # Found by the robustness campaign: for 1 in 3 curve factors the inverse curve at full thrust rounded to
    # 1 + 1 ulp, and the daemon's setpoint check (thrust in [0, 1]) stopped the law mid-climb.
    from offboard.control.thrust_model import ThrustModel

    for f in np.linspace(0.01, 1.0, 500):
        tm = ThrustModel(58.86, float(f))
        assert tm.normalize(1e3) <= 1.0 and tm.normalize(58.86) <= 1.0
        assert tm.normalize(1e3) == pytest.approx(1.0, abs=1e-12)
        assert tm.normalize(0.5 * 58.86) == pytest.approx(curve_throttle(float(f), 0.5), abs=1e-12)


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda s: s + "run: 3\n", "run: unknown key 'run' (did you mean 'runs'?)"),
    (lambda s: s.replace("  mass_rel:", "  mass:"), "sample.mass: unknown key 'mass' (did you mean 'mass_rel'?)"),
    (lambda s: s.replace("low: -0.2, high: 0.2}\n  hover", "low: -0.2, hihg: 0.2}\n  hover"),
     "sample.mass_rel.hihg: unknown key 'hihg'"),
    (lambda s: s.replace("dist: normal", "dist: gauss"), "sample.hover_throttle_rel.dist: 'gauss' is not one of"),
    (lambda s: s.replace("high: 5.0}", "high: 150.0}"), "sample.loss_pct.high: must be <= 100"),
    (lambda s: s.replace("low: -0.2, high: 0.2}\n  hover", "low: -0.2, high: 2.0}\n  hover"),
     "sample.mass_rel.high: mass_rel = 2 gives no valid vehicle"),
    (lambda s: s.replace("min_success_rate: 0.75", "min_success_rate: 1.5"), "min_success_rate: must be in [0, 1]"),
    (lambda s: s.replace("seed: 7", "seed: -1"), "seed: expected an integer >= 0"),
    (lambda s: s.replace("runs: 4\n", ""), "top level: missing key 'runs'"),
    (lambda s: s.replace("controller: robust", "controller: robst"), "controller: 'robst' is not one of"),
    (lambda s: s.replace("hover_rms_error_worst_m:", "hover_rms_eror:"), "drop_criteria.hover_rms_eror: scenario"),
    (lambda s: s + "criteria:\n  landed: {equals: true}\n", "criteria.landed.why: every criterion needs"),
    (lambda s: s + "criteria:\n  landedd: {equals: true, why: x}\n", "criteria.landedd: unknown metric"),
])
def test_spec_errors_name_the_key_and_the_file_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                          edit, needle: str) -> None:
    p = _write(tmp_path, edit(SHORT))
    with pytest.raises(ConfigError) as exc:
        load_campaign(p)
    assert str(p) in str(exc.value) and needle in str(exc.value), str(exc.value)
    assert main(["hil", "campaign", str(p), "--out", str(tmp_path / "out")]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing flew


def test_bad_flags_exit_2(tmp_path: Path) -> None:
    p = _write(tmp_path, SHORT)
    assert main(["hil", "campaign", str(p), "--scheduler", "127.0.0.1:8786"]) == 2
    assert main(["hil", "campaign", str(p), "--rerun-index", "4"]) == 2
    assert main(["hil", "campaign", str(p), "--jobs", "0"]) == 2
    assert main(["hil", "campaign", "no-such-campaign"]) == 2


def test_shipped_robustness_campaign_matches_the_issue() -> None:
    spec = load_campaign(CAMPAIGN_DIR / "robustness-200.yaml")
    assert spec.runs == 200 and spec.min_success_rate == 0.99
    assert spec.controller == "robust" and spec.personality == "px4" and spec.scenario.stem == "paper-hover"
    s = spec.sample
    assert (s["mass_rel"].low, s["mass_rel"].high) == (-0.25, 0.25)
    assert (s["hover_throttle_rel"].low, s["hover_throttle_rel"].high) == (-0.25, 0.25)
    assert (s["wind_speed_m_s"].low, s["wind_speed_m_s"].high) == (0.0, 5.0)
    kept = {c.metric for c in spec.scenario.criteria}
    assert {"rms_position_error_m", "settle_time_s", "final_yaw_error_rad", "max_tilt_rad", "landed"} <= kept
    assert set(spec.drop_criteria) == {"disturbance_estimate_rms_error"}


def test_success_rate_decides_the_verdict(tmp_path: Path) -> None:
    spec = load_campaign(_write(tmp_path, SHORT))  # min_success_rate 0.75
    entries = [{"status": st, "metrics": {}, "seed": i, "index": i, "params": {}, "derived": {}, "failures": [],
                "error": None, "worst_criterion": None} for i, st in enumerate(["passed"] * 3 + ["failed"])]
    assert campaign_summary(spec, "c", entries, {})["ok"]
    entries[0]["status"] = "error"
    s = campaign_summary(spec, "c", entries, {})
    assert not s["ok"] and s["success_rate"] == 0.5 and s["errors"] == 1
    assert s["worst_cases"][0]["seed"] == 0 and "--rerun 0" in s["worst_cases"][0]["rerun"]


@pytest.mark.slow
def test_campaign_local_rerun_and_dask_give_the_same_flights(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    distributed = pytest.importorskip("distributed")
    p = _write(tmp_path, SHORT)
    rc = main(["hil", "campaign", str(p), "--jobs", "2", "--out", str(tmp_path / "local")])
    err = capsys.readouterr().err
    res = json.loads((tmp_path / "local" / "campaign.json").read_text())
    assert rc == (0 if res["success_rate"] >= 0.75 else 1), err
    assert "[4/4]" in err and "ETA" in err
    spec = load_campaign(p)
    runs = res["runs"]
    assert [r["seed"] for r in runs] == [run_seed(7, i) for i in range(4)]
    assert [r["params"] for r in runs] == [r.params for r in make_runs(spec, tmp_path / "x")]
    for r in runs:
        for name, d in spec.sample.items():
            assert d.low <= r["params"][name] <= d.high
    assert res["passed"] == 4, [r["failures"] or r["error"] for r in runs]  # small perturbations: all fly
    d = res["distributions"]["rms_position_error_m"]
    assert d["n"] == 4 and d["p5"] <= d["p50"] <= d["p95"] <= d["max"]
    assert all(w["rerun"] == f"offboard hil campaign {p} --rerun {w['seed']} --record" for w in res["worst_cases"])
    assert "## Worst cases" in (tmp_path / "local" / "campaign.md").read_text()

    # One run alone from its seed: the same parameters and the same flight; with series, figures and MCAP.
    pick = runs[2]
    assert main(["hil", "campaign", str(p), "--rerun", str(pick["seed"]), "--record",
                 "--out", str(tmp_path / "rerun")]) == (0 if pick["status"] == "passed" else 1)
    (again,) = json.loads((tmp_path / "rerun" / "campaign.json").read_text())["runs"]
    _same_flight(pick, again)
    folder = Path(again["flight_dir"])
    assert (folder / "flight.mcap").stat().st_size > 10_000 and (folder / "series.npz").exists()

    # The same campaign on a Dask cluster (one in-process worker).
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        rc_dask = main(["hil", "campaign", str(p), "--runs", "2", "--scheduler", cluster.scheduler_address,
                        "--out", str(tmp_path / "dask")])
    dres = json.loads((tmp_path / "dask" / "campaign.json").read_text())
    assert rc_dask == 0 and dres["executor"].startswith("dask tcp://")
    assert len(dres["runs"]) == 2
    for a, b in zip(runs[:2], dres["runs"]):
        _same_flight(a, b)


def test_success_below_the_minimum_is_exit_1(tmp_path: Path) -> None:
    strict = SHORT.replace("runs: 4", "runs: 1") + \
        "criteria:\n  hover_settle_worst_s: {max: 0.001, why: \"impossible on purpose\"}\n"
    p = _write(tmp_path, strict)
    assert main(["hil", "campaign", str(p), "--out", str(tmp_path / "out")]) == 1
    res = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert res["success_rate"] == 0.0 and not res["ok"]
    (w,) = res["worst_cases"]
    assert w["status"] == "failed" and w["worst_criterion"]["metric"] == "hover_settle_worst_s"
    assert w["worst_criterion"]["usage"] > 1000  # settles in seconds, not in 1 ms
