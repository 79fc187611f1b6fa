"""Monte-Carlo campaigns (``offboard hil campaign SPEC.yaml``): one HIL scenario flown N times against the
mock with sampled vehicle, wind and link parameters, judged by the scenario's criteria.

A campaign spec (``config/scenarios/campaigns/*.yaml``) is a mapping with these keys (any other key is an
error naming the key and the file):

* ``name`` (string, required), ``description`` (string);
* ``scenario`` (required): a ``config/scenarios/hil`` name or a scenario file — the base flight;
* ``controller``: a controller variant (default: the scenario's); ``personality``: ``px4`` | ``ardupilot``
  (default: the scenario's);
* ``runs`` (int >= 1), ``seed`` (int >= 0, the master seed), ``min_success_rate`` (0..1): all required;
* ``sample``: ``PARAM: {dist: uniform, low: A, high: B}`` or ``{dist: normal, mean: M, std: S, low: A,
  high: B}`` (a normal draw clipped to [A, B]); PARAM is one of :data:`PARAMS`;
* ``criteria``: criteria replacing the scenario's on the same metric, or added (the scenario file's format);
  ``drop_criteria``: ``METRIC: "why it does not apply"``;
* ``max_sim_time_s``, ``timeout_s`` (per flight, default 300), ``worst_cases`` (default 5).

**Reproducibility.** Run *i*'s seed is drawn from the master seed and *i* alone
(:func:`run_seed`: NumPy ``SeedSequence(master, spawn_key=(i,))``), and every parameter is drawn from its own
generator seeded by (run seed, parameter name) (:func:`sample_params`), so a run is re-flown alone from its
seed (``--rerun SEED``) with the same parameters, and adding a parameter to ``sample`` does not change the
others' values. The mock is deterministic in lockstep, so the same parameters give the same flight (only the
wall-clock metrics, e.g. ``latency_p99_ms``, differ).

**Parameters** (:data:`PARAMS`; nominal = the base scenario's configuration):

* ``mass_rel``: flown mass m = m0 (1 + x). The motors stay the same (max thrust and the thrust-curve factor
  f of ``sitl_mock/multirotor.py``), so the plant's hover throttle moves to the throttle where the curve gives
  m g. The controller's model is not changed (it still believes m0).
* ``inertia_rel``: Ixx, Iyy, Izz of the plant times (1 + x).
* ``hover_throttle_rel``: the controller's hover-throttle belief h = h0 (1 + x) (``controller.model``, as
  ``hover-throttle-low/high.yaml``). The ``curve`` thrust map exists only for m g / T_max <= h <= sqrt(m g /
  T_max) (curve factor in [0, 1]); beyond that the run uses PX4's linear ``hover`` map, as
  ``hover-throttle-high.yaml`` does (the run's ``derived.thrust_model`` says which).
* ``wind_speed_m_s``: a constant horizontal wind of that speed, direction uniform in [0, 360) deg (it replaces
  the scenario's ``wind_ned_m_s``).
* ``latency_ms``, ``loss_pct``: the mock's link faults, the same value on both directions.

Every run also sets the mock's ``faults.seed`` to its run seed (loss patterns differ between runs).
"""

from __future__ import annotations

import math
import re
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from offboard.conf import CONFIG_DIR, ConfigError, read_yaml
from offboard.controller_files import VARIANTS
from offboard.hil.runner import Job
from offboard.hil.scenario import (
    Criterion,
    HilScenario,
    _err,
    _numbers,
    _unknown,
    find_scenarios,
    for_target,
    load_scenario,
    metric_value,
    not_applicable,
    offboard_layers,
    read_header,
    with_criteria,
)

CAMPAIGN_DIR = CONFIG_DIR / "scenarios" / "campaigns"
SPEC_KEYS = ("name", "description", "scenario", "controller", "personality", "runs", "seed", "min_success_rate",
             "sample", "criteria", "drop_criteria", "max_sim_time_s", "timeout_s", "worst_cases")
DIST_KEYS = {"uniform": ("dist", "low", "high"), "normal": ("dist", "mean", "std", "low", "high")}

#: Sampled parameters: name → (smallest allowed low, largest allowed high, meaning).
PARAMS: dict[str, tuple[float, float, str]] = {
    "mass_rel": (-0.99, math.inf, "flown mass m0 (1 + x), same motors"),
    "inertia_rel": (-0.99, math.inf, "plant Ixx, Iyy, Izz times (1 + x)"),
    "hover_throttle_rel": (-0.99, math.inf, "controller's hover-throttle belief h0 (1 + x)"),
    "wind_speed_m_s": (0.0, math.inf, "constant horizontal wind, m/s, random direction"),
    "latency_ms": (0.0, math.inf, "link latency both ways, ms"),
    "loss_pct": (0.0, 100.0, "packet loss both ways, %"),
}

#: Metrics summarised over the runs (percentiles), when the flights have them.
SUMMARY_METRICS: tuple[str, ...] = (
    "rms_position_error_m", "hover_rms_error_worst_m", "settle_time_s", "hover_settle_worst_s",
    "final_position_error_m", "max_position_error_last_10s_m", "final_yaw_error_rad", "overshoot_worst_pct",
    "tracking_rms_error_steady_m", "tracking_max_error_steady_m", "max_tilt_rad", "max_commanded_tilt_rad",
    "thrust_norm_max", "thrust_saturation_time_s", "rate_saturation_time_s", "thrust_effort_rms",
    "disturbance_estimate_rms_error", "failsafe_count", "sim_time_s",
)


@dataclass(frozen=True)
class Distribution:
    dist: str  #: uniform | normal
    low: float
    high: float
    mean: float | None = None
    std: float | None = None

    def draw(self, rng: np.random.Generator) -> float:
        if self.dist == "uniform":
            return float(rng.uniform(self.low, self.high))
        assert self.mean is not None and self.std is not None
        return float(np.clip(rng.normal(self.mean, self.std), self.low, self.high))

    def describe(self) -> str:
        if self.dist == "uniform":
            return f"uniform [{self.low:g}, {self.high:g}]"
        return f"normal(mean {self.mean:g}, std {self.std:g}) clipped to [{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    path: str
    scenario: HilScenario  #: the base scenario with the spec's criteria changes applied
    runs: int
    seed: int
    min_success_rate: float
    description: str = ""
    controller: str | None = None
    personality: str = "px4"
    sample: dict[str, Distribution] = field(default_factory=dict)
    criteria: dict[str, Any] = field(default_factory=dict)
    drop_criteria: dict[str, str] = field(default_factory=dict)
    max_sim_time_s: float = 300.0
    timeout_s: float = 300.0
    worst_cases: int = 5
    raw: dict[str, Any] = field(default_factory=dict)


def _number(path: Path, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(path, key, f"expected a number, got {v!r}")
    return float(v)


def _int(path: Path, key: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise _err(path, key, f"expected an integer >= {lo}, got {v!r}")
    return int(v)


def _distribution(path: Path, name: str, raw: Any) -> Distribution:
    where = f"sample.{name}"
    if not isinstance(raw, dict):
        raise _err(path, where, f"expected a mapping like {{dist: uniform, low: -0.25, high: 0.25}}, got {raw!r}")
    kind = raw.get("dist")
    if kind not in DIST_KEYS:
        raise _err(path, f"{where}.dist", f"{kind!r} is not one of {list(DIST_KEYS)}")
    for key in raw:
        if key not in DIST_KEYS[kind]:
            raise _unknown(path, f"{where}.", str(key), DIST_KEYS[kind])
    for key in DIST_KEYS[kind]:
        if key not in raw:
            raise _err(path, where, f"missing key {key!r} ({kind}: {', '.join(DIST_KEYS[kind][1:])})")
    vals = {k: _number(path, f"{where}.{k}", raw[k]) for k in DIST_KEYS[kind][1:]}
    lo_ok, hi_ok, _ = PARAMS[name]
    if vals["low"] > vals["high"]:
        raise _err(path, where, f"low {vals['low']:g} > high {vals['high']:g}")
    if vals["low"] < lo_ok:
        raise _err(path, f"{where}.low", f"must be >= {lo_ok:g}, got {vals['low']:g}")
    if vals["high"] > hi_ok:
        raise _err(path, f"{where}.high", f"must be <= {hi_ok:g}, got {vals['high']:g}")
    if kind == "normal" and vals["std"] < 0:
        raise _err(path, f"{where}.std", f"must be >= 0, got {vals['std']:g}")
    return Distribution(dist=kind, **vals)


def resolve_spec(arg: str) -> Path:
    p = Path(arg)
    if p.exists():
        return p
    if (CAMPAIGN_DIR / f"{arg}.yaml").exists():
        return CAMPAIGN_DIR / f"{arg}.yaml"
    known = ", ".join(sorted(q.stem for q in CAMPAIGN_DIR.glob("*.yaml")))
    raise ConfigError(f"{arg}: no such campaign file (campaigns in {CAMPAIGN_DIR}: {known})")


def load_campaign(path: str | Path) -> CampaignSpec:
    """Load a campaign spec strictly and check every sampled range's end points build a valid configuration."""
    p = Path(path)
    data = read_yaml(p)
    name, description = read_header(p, data, SPEC_KEYS, ("name", "scenario", "runs", "seed", "min_success_rate"))
    if not isinstance(data["scenario"], str):
        raise _err(p, "scenario", f"expected a scenario name or file, got {data['scenario']!r}")
    try:
        (sc_path,) = find_scenarios([data["scenario"]])
        base = load_scenario(sc_path)
    except ConfigError as exc:
        raise _err(p, "scenario", str(exc)) from None
    controller = data.get("controller")
    if controller is not None and controller not in VARIANTS:
        raise _err(p, "controller", f"{controller!r} is not one of {list(VARIANTS)}")
    personality = data.get("personality", base.personality)
    if personality not in ("px4", "ardupilot"):
        raise _err(p, "personality", f"{personality!r} is not one of ['px4', 'ardupilot']")
    runs = _int(p, "runs", data["runs"], 1)
    seed = _int(p, "seed", data["seed"], 0)
    rate = _number(p, "min_success_rate", data["min_success_rate"])
    if not 0.0 <= rate <= 1.0:
        raise _err(p, "min_success_rate", f"must be in [0, 1], got {rate:g}")
    sample_raw = data.get("sample") or {}
    if not isinstance(sample_raw, dict):
        raise _err(p, "sample", f"expected a mapping PARAM: {{dist: ...}}, got {sample_raw!r}")
    sample = {}
    for k, v in sample_raw.items():
        if k not in PARAMS:
            raise _unknown(p, "sample.", str(k), tuple(PARAMS))
        sample[str(k)] = _distribution(p, str(k), v)
    criteria = data.get("criteria") or {}
    if not isinstance(criteria, dict):
        raise _err(p, "criteria", f"expected a mapping METRIC: {{max: ..., why: ...}}, got {criteria!r}")
    drop = data.get("drop_criteria") or {}
    if not isinstance(drop, dict):
        raise _err(p, "drop_criteria", f"expected a mapping METRIC: \"why it does not apply\", got {drop!r}")
    for k, v in drop.items():
        if not isinstance(v, str) or not v.strip():
            raise _err(p, f"drop_criteria.{k}", "give the reason the criterion does not apply (a string)")
    reason = not_applicable(base, "mock")
    if reason is not None:
        raise _err(p, "scenario", f"{base.stem} is not applicable on the mock ({reason}): a campaign flies the mock")
    # The criteria a mock flight of this personality is judged by (common → targets.mock → its personality).
    sc = with_criteria(for_target(base, "mock", personality), criteria, tuple(str(k) for k in drop), str(p))
    limits = {}
    for key in ("max_sim_time_s", "timeout_s"):
        limits[key] = _number(p, key, data.get(key, 300.0))
        if limits[key] <= 0:
            raise _err(p, key, f"must be > 0, got {limits[key]:g}")
    worst = _int(p, "worst_cases", data.get("worst_cases", 5), 0)
    spec = CampaignSpec(name=name, path=str(p), scenario=sc, runs=runs, seed=seed, min_success_rate=rate,
                        description=description, controller=controller, personality=personality, sample=sample,
                        criteria=dict(criteria), drop_criteria={str(k): v.strip() for k, v in drop.items()},
                        worst_cases=worst, raw=data, **limits)
    _check_ranges(spec)
    return spec


# -- sampling -------------------------------------------------------------------------------------------

def run_seed(master: int, index: int) -> int:
    """The seed of run *index* of a campaign with master seed *master* (a 32-bit integer)."""
    return int(np.random.SeedSequence(master, spawn_key=(index,)).generate_state(1, dtype=np.uint32)[0])


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(stream.encode())]))


def sample_params(sample: dict[str, Distribution], seed: int) -> dict[str, float]:
    """The sampled values of one run: each parameter from its own generator (run seed, parameter name)."""
    out = {name: d.draw(_rng(seed, name)) for name, d in sample.items()}
    if "wind_speed_m_s" in out:
        out["wind_direction_deg"] = float(_rng(seed, "wind_direction").uniform(0.0, 360.0))
    return out


@dataclass(frozen=True)
class Nominal:
    """The base scenario's plant and controller model, which the relative parameters scale."""

    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    gravity_m_s2: float
    max_thrust_n: float
    plant_curve_factor: float
    model_hover_throttle: float
    model_weight_n: float
    model_max_thrust_n: float
    thrust_model: str


def nominal(spec: CampaignSpec) -> Nominal:
    from offboard.daemon.config import load_daemon_settings
    from sitl_mock.config import load_mock_config
    from sitl_mock.multirotor import thrust_curve_factor

    sc = spec.scenario
    plant = load_mock_config(spec.personality, overrides=[(sc.mock, sc.path)]).plant
    ctl = load_daemon_settings(overrides=offboard_layers(sc, spec.controller)).controller
    return Nominal(mass_kg=plant.mass_kg, inertia_kg_m2=(plant.ixx_kg_m2, plant.iyy_kg_m2, plant.izz_kg_m2),
                   gravity_m_s2=plant.gravity_m_s2, max_thrust_n=plant.max_thrust_n,
                   plant_curve_factor=thrust_curve_factor(plant), model_hover_throttle=ctl.model.hover_throttle,
                   model_weight_n=ctl.model.weight_n, model_max_thrust_n=ctl.model.max_thrust_n,
                   thrust_model=ctl.thrust_model)


def curve_throttle(f: float, thrust_ratio: float) -> float:
    """The throttle u with f u² + (1 − f) u = *thrust_ratio* (T / T_max): the inverse of the motor curve."""
    if f <= 1e-12:
        return thrust_ratio
    b = 1.0 - f
    return (-b + math.sqrt(b * b + 4.0 * f * thrust_ratio)) / (2.0 * f)


def overrides(params: dict[str, float], nom: Nominal, seed: int) -> tuple[dict[str, Any], dict[str, Any],
                                                                           dict[str, Any]]:
    """(mock overrides, offboard overrides, derived values) of one run's sampled *params*."""
    mock: dict[str, Any] = {"faults": {"seed": seed}}
    offb: dict[str, Any] = {}
    derived: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    if "mass_rel" in params:
        m = nom.mass_kg * (1.0 + params["mass_rel"])
        h = curve_throttle(nom.plant_curve_factor, m * nom.gravity_m_s2 / nom.max_thrust_n)
        plant.update(mass_kg=m, hover_throttle=h)
        derived.update(mass_kg=m, plant_hover_throttle=h)
    if "inertia_rel" in params:
        k = 1.0 + params["inertia_rel"]
        plant.update(ixx_kg_m2=nom.inertia_kg_m2[0] * k, iyy_kg_m2=nom.inertia_kg_m2[1] * k,
                     izz_kg_m2=nom.inertia_kg_m2[2] * k)
    if plant:
        mock["plant"] = plant
    if "wind_speed_m_s" in params:
        s, psi = params["wind_speed_m_s"], math.radians(params["wind_direction_deg"])
        mock["wind_ned_m_s"] = [s * math.cos(psi), s * math.sin(psi), 0.0]
        derived["wind_ned_m_s"] = mock["wind_ned_m_s"]
    link: dict[str, float] = {}
    if "latency_ms" in params:
        link["latency_ms"] = params["latency_ms"]
    if "loss_pct" in params:
        link["loss_pct"] = params["loss_pct"]
    if link:
        mock["faults"].update(inbound=dict(link), outbound=dict(link))
    if "hover_throttle_rel" in params:
        h = nom.model_hover_throttle * (1.0 + params["hover_throttle_rel"])
        kind = nom.thrust_model
        if kind == "curve":
            w = nom.model_weight_n / nom.model_max_thrust_n
            if not w * (1 - 1e-9) <= h <= math.sqrt(w) * (1 + 1e-9):
                kind = "hover"  # no monotonic convex curve through (h, m g): PX4's linear map
        offb["controller"] = {"model": {"hover_throttle": h}, "thrust_model": kind}
        derived.update(model_hover_throttle=h, thrust_model=kind)
    return mock, offb, derived


def _check_ranges(spec: CampaignSpec) -> None:
    """Each sampled parameter at its low and its high end must give a mock, daemon and controller that build."""
    from offboard.control import make_controller
    from offboard.control.config import AUTOPILOT_VARIANT
    from offboard.daemon.config import load_daemon_settings
    from sitl_mock.config import load_mock_config

    nom = nominal(spec)
    sc = spec.scenario
    for name, d in spec.sample.items():
        for end in ("low", "high"):
            params = {name: getattr(d, end)}
            if name == "wind_speed_m_s":
                params["wind_direction_deg"] = 0.0
            mock, offb, _ = overrides(params, nom, 0)
            try:
                load_mock_config(spec.personality, overrides=[(sc.mock, sc.path), (mock, f"sample.{name}.{end}")])
                settings = load_daemon_settings(overrides=[*offboard_layers(sc, spec.controller),
                                                           (offb, f"sample.{name}.{end}")])
                if settings.controller.variant != AUTOPILOT_VARIANT:  # the autopilot's own control: no law to build
                    make_controller(settings.controller, output="rates")
            except (ConfigError, ValueError) as exc:
                raise _err(Path(spec.path), f"sample.{name}.{end}",
                           f"{name} = {getattr(d, end):g} gives no valid vehicle / controller: {exc}") from None


# -- jobs ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CampaignRun:
    index: int | None  #: None: a --rerun by seed
    seed: int
    params: dict[str, float]
    derived: dict[str, Any]
    job: Job


def make_runs(spec: CampaignSpec, out: Path, indices: list[int] | None = None, seeds: list[int] | None = None,
              record: bool = False, series: bool = False, figures: bool = False) -> list[CampaignRun]:
    """The runs of *spec* (all, or the given *indices* / run *seeds*), each with its Job."""
    nom = nominal(spec)
    wanted: list[tuple[int | None, int]]
    if seeds:
        wanted = [(None, s) for s in seeds]
    else:
        wanted = [(i, run_seed(spec.seed, i)) for i in (indices if indices is not None else range(spec.runs))]
    runs = []
    for index, seed in wanted:
        params = sample_params(spec.sample, seed)
        mock, offb, derived = overrides(params, nom, seed)
        label = f"{index:04d}-seed{seed}" if index is not None else f"seed{seed}"
        job = Job(str(Path(spec.scenario.path).resolve()), spec.controller, spec.personality,
                  str((out / "runs" / label).resolve()), figures=figures, timeout_s=spec.timeout_s,
                  max_sim_time_s=spec.max_sim_time_s, record=record, save_series=series, mock_overrides=mock,
                  offboard_overrides=offb, overrides_source=f"{spec.path} (run seed {seed})",
                  criteria_overrides=spec.criteria or None, drop_criteria=tuple(spec.drop_criteria),
                  criteria_source=str(spec.path))
        runs.append(CampaignRun(index, seed, params, derived, job))
    return runs


ProgressFn = Callable[[int, int, dict[str, Any]], None]


def run_local(jobs: list[Job], n_jobs: int, progress: ProgressFn | None = None) -> list[dict[str, Any]]:
    from offboard.hil.runner import run_jobs

    return run_jobs(jobs, n_jobs, progress)


class SchedulerUnreachable(RuntimeError):
    """The Dask scheduler did not answer."""


def check_scheduler_address(address: str) -> None:
    if not re.fullmatch(r"(tcp|tls|ucx|inproc)://\S+", address):
        raise ConfigError(f"--scheduler {address!r}: expected tcp://HOST:PORT (a dask.distributed scheduler)")


def run_dask(jobs: list[Job], address: str, progress: ProgressFn | None = None,
             connect_timeout_s: float = 10.0) -> list[dict[str, Any]]:
    """Run *jobs* on the Dask cluster at *address*; the workers need this package installed (and the
    scenario files at the same paths). Results in the order of *jobs*."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install 'offboard-ndo-sbc[cluster]'") from None
    from offboard.hil.runner import run_job

    try:
        client = Client(address, timeout=f"{connect_timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise SchedulerUnreachable(f"{address}: {exc}") from None
    with client:
        futures = client.map(run_job, jobs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[dict[str, Any] | None] = [None] * len(jobs)
        try:
            for done, fut in enumerate(as_completed(futures), start=1):
                i = index[fut.key]
                results[i] = fut.result()
                if progress:
                    progress(done, len(jobs), results[i])  # type: ignore[arg-type]
        except BaseException:
            client.cancel(futures)
            raise
    return [r for r in results if r is not None]


# -- summary -------------------------------------------------------------------------------------------

def criterion_usage(c: Criterion, metrics: dict[str, Any]) -> float | None:
    """How much of a numeric criterion's room a flight used: value / max (1 = at the limit, > 1 failed);
    for a min, min / value (positive min) or value / min (negative min). None: no numeric bound."""
    if c.max is None and c.min is None:
        return None
    nums = _numbers(metric_value(metrics, c.metric))
    if nums is None:
        return math.inf
    use = []
    if c.max is not None and c.max > 0:
        use.append(max(nums) / c.max)
    if c.min is not None and c.min > 0:
        use.append(c.min / min(nums) if min(nums) > 0 else math.inf)
    elif c.min is not None and c.min < 0:
        use.append(min(nums) / c.min)
    return max(use) if use else None


def _scalar(v: Any) -> float | None:
    nums = _numbers(v)
    return max(nums) if nums else None


def summarize_run(run: CampaignRun, res: dict[str, Any], criteria: tuple[Criterion, ...]) -> dict[str, Any]:
    m = res.get("metrics") or {}
    usage = {c.metric: criterion_usage(c, m) for c in criteria}
    return {
        "index": run.index, "seed": run.seed, "params": run.params, "derived": run.derived,
        "status": res["status"], "error": res.get("error"),
        "failures": [f["message"] for f in res.get("failures", [])],
        #: value / limit of each numeric criterion (inf: no value); see rank_worst_criteria.
        "usage": {k: u for k, u in usage.items() if u is not None},
        "worst_criterion": None,
        "metrics": {k: m.get(k) for k in SUMMARY_METRICS if k in m},
        "checks": {c["metric"]: c["value"] for c in res.get("checks", [])},
        "wall_time_s": res.get("wall_time_s"), "flight_dir": res.get("flight_dir"),
    }


def rank_worst_criteria(entries: list[dict[str, Any]]) -> list[str]:
    """Set each entry's ``worst_criterion``: its numeric criterion closest to (or past) its limit, among the
    criteria that tell runs apart. A criterion whose usage is the same in every run — e.g. the commanded tilt
    held at the law's 30° limit during every climb — ranks nothing and is left out (unless no other is left).
    Returns the criteria left out."""
    metrics = list(dict.fromkeys(k for e in entries for k in e.get("usage", {})))
    flat = []
    for k in metrics:
        vals = [e["usage"][k] for e in entries if k in e.get("usage", {})]
        finite = [v for v in vals if math.isfinite(v)]
        if len(vals) > 1 and len(finite) == len(vals) and max(finite) - min(finite) < 1e-6:
            flat.append(k)
    use = [k for k in metrics if k not in flat] or metrics
    for e in entries:
        cand = [(e["usage"][k], k) for k in use if k in e.get("usage", {})]
        if cand:
            u, k = max(cand)
            e["worst_criterion"] = {"metric": k, "usage": None if math.isinf(u) else u}
    return [k for k in flat if k not in use]


def distributions(entries: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """p5 / p50 / p95 / max (and min, mean) of each summary metric over the runs that have a value."""
    out = {}
    for key in SUMMARY_METRICS:
        vals = [_scalar(e["metrics"].get(key)) for e in entries if key in e["metrics"]]
        if not vals:
            continue
        nums = np.array([v for v in vals if v is not None], dtype=float)
        row: dict[str, Any] = {"n": int(nums.size), "missing": len(vals) - int(nums.size)}
        if nums.size:
            p5, p50, p95 = np.percentile(nums, [5, 50, 95])
            row.update(min=float(nums.min()), p5=float(p5), p50=float(p50), p95=float(p95), max=float(nums.max()),
                       mean=float(nums.mean()))
        out[key] = row
    return out


def rerun_command(spec_arg: str, seed: int) -> str:
    return f"offboard hil campaign {spec_arg} --rerun {seed} --record"


def worst_cases(entries: list[dict[str, Any]], n: int, spec_arg: str) -> list[dict[str, Any]]:
    rank = {"error": 0, "failed": 1, "passed": 2}

    def key(e: dict[str, Any]) -> tuple[int, float]:
        wc = e.get("worst_criterion") or {}
        u = wc.get("usage")
        return rank.get(e["status"], 0), -(math.inf if u is None and wc else (u or 0.0))

    out = []
    for e in sorted(entries, key=key)[:n]:
        out.append({**{k: e[k] for k in ("index", "seed", "status", "params", "derived", "failures", "error",
                                         "worst_criterion")}, "rerun": rerun_command(spec_arg, e["seed"])})
    return out


# -- outputs -------------------------------------------------------------------------------------------

DEG = 180.0 / math.pi
#: (label, metric, scale, digits) of the distribution table in campaign.md.
MD_METRICS: tuple[tuple[str, str, float, int], ...] = (
    ("RMS hover error, last 10 s [mm]", "rms_position_error_m", 1e3, 2),
    ("RMS error, worst hover [mm]", "hover_rms_error_worst_m", 1e3, 2),
    ("settle time [s]", "settle_time_s", 1.0, 2),
    ("settle, worst hover [s]", "hover_settle_worst_s", 1.0, 2),
    ("final position error [mm]", "final_position_error_m", 1e3, 2),
    ("max error, last 10 s [mm]", "max_position_error_last_10s_m", 1e3, 2),
    ("final yaw error [mrad]", "final_yaw_error_rad", 1e3, 2),
    ("overshoot, worst [%]", "overshoot_worst_pct", 1.0, 2),
    ("tracking RMS, steady [mm]", "tracking_rms_error_steady_m", 1e3, 2),
    ("tracking max, steady [mm]", "tracking_max_error_steady_m", 1e3, 2),
    ("max tilt [°]", "max_tilt_rad", DEG, 2),
    ("max commanded tilt [°]", "max_commanded_tilt_rad", DEG, 2),
    ("max normalized thrust", "thrust_norm_max", 1.0, 3),
    ("thrust saturated [s]", "thrust_saturation_time_s", 1.0, 2),
    ("rate saturated [s]", "rate_saturation_time_s", 1.0, 2),
    ("thrust effort RMS", "thrust_effort_rms", 1.0, 3),
    ("d̂ error RMS, worst axis [m/s²]", "disturbance_estimate_rms_error", 1.0, 3),
    ("failsafes", "failsafe_count", 1.0, 0),
    ("simulated time [s]", "sim_time_s", 1.0, 1),
)


def campaign_summary(spec: CampaignSpec, spec_arg: str, entries: list[dict[str, Any]],
                     meta: dict[str, Any]) -> dict[str, Any]:
    not_ranking = rank_worst_criteria(entries)
    n = len(entries)
    passed = sum(e["status"] == "passed" for e in entries)
    rate = passed / n if n else 0.0
    return {
        **meta,
        "spec_file": spec.path,
        "spec": spec.raw,
        "scenario": spec.scenario.path,
        "controller": spec.controller or "default",
        "personality": spec.personality,
        "master_seed": spec.seed,
        "criteria": [{"metric": c.metric, "criterion": c.describe(), "why": c.why} for c in spec.scenario.criteria],
        "dropped_criteria": spec.drop_criteria,
        "sample": {k: {"describe": d.describe(), "meaning": PARAMS[k][2]} for k, d in spec.sample.items()},
        "runs_flown": n,
        "passed": passed,
        "failed": sum(e["status"] == "failed" for e in entries),
        "errors": sum(e["status"] == "error" for e in entries),
        "success_rate": rate,
        "min_success_rate": spec.min_success_rate,
        "ok": n > 0 and rate >= spec.min_success_rate,
        "distributions": distributions(entries),
        "worst_cases": worst_cases(entries, spec.worst_cases, spec_arg),
        "criteria_not_ranking": not_ranking,
        "runs": entries,
    }


def _f(v: Any, scale: float = 1.0, digits: int = 2) -> str:
    if v is None or isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return "—"
    return f"{v * scale:.{digits}f}"


def _params_text(params: dict[str, float]) -> str:
    parts = []
    for k, v in params.items():
        if k.endswith("_rel"):
            parts.append(f"{k[:-4]} {v * 100:+.1f} %")
        else:
            parts.append(f"{k} {v:.3g}")
    return ", ".join(parts) or "nominal"


def write_campaign(summary: dict[str, Any], out: Path) -> tuple[Path, Path]:
    import json

    from offboard.hil.runner import _plain

    jpath = out / "campaign.json"
    jpath.write_text(json.dumps(_plain(summary), indent=1, default=str) + "\n")
    s = summary
    lines = [f"# Campaign {s['spec'].get('name')}", ""]
    if s["spec"].get("description"):
        lines += [str(s["spec"]["description"]).strip(), ""]
    verdict = "PASS" if s["ok"] else "FAIL"
    lines += [f"**{verdict}**: {s['passed']} of {s['runs_flown']} runs passed (success rate "
              f"{s['success_rate'] * 100:.1f} %, required {s['min_success_rate'] * 100:.1f} %); "
              f"{s['failed']} failed, {s['errors']} errors. {s.get('wall_time_s', 0.0):.0f} s wall on "
              f"{s.get('executor')}, {s.get('started', '')}.", ""]
    lines += [f"Scenario `{s['scenario']}`, controller `{s['controller']}`, personality `{s['personality']}`, "
              f"master seed {s['master_seed']} (spec `{s['spec_file']}`).", ""]
    lines += ["## Sampled parameters", "", "| parameter | distribution | meaning |", "|---|---|---|"]
    lines += [f"| `{k}` | {v['describe']} | {v['meaning']} |" for k, v in s["sample"].items()]
    lines += ["", "## Criteria", ""]
    lines += [f"- `{c['criterion']}` — {c['why']}" for c in s["criteria"]]
    lines += [f"- dropped: `{k}` — {why}" for k, why in s["dropped_criteria"].items()]
    lines += ["", "## Distributions over the runs", "",
              "| metric | n | p5 | p50 | p95 | max |", "|---|---|---|---|---|---|"]
    for label, key, scale, digits in MD_METRICS:
        d = s["distributions"].get(key)
        if d is None or not d["n"]:
            continue
        miss = f" ({d['missing']} none)" if d["missing"] else ""
        lines.append(f"| {label} | {d['n']}{miss} | " + " | ".join(_f(d[q], scale, digits)
                                                                  for q in ("p5", "p50", "p95", "max")) + " |")
    flat = ", ".join(f"`{k}`" for k in s.get("criteria_not_ranking", []))
    lines += ["", "## Worst cases", "", "Failed runs first, then by the criterion closest to its limit "
              "(usage = value / limit)" + (f"; {flat}: the same in every run, not ranked" if flat else "") + ".",
              "", "| run | seed | result | worst criterion | parameters | re-run |",
              "|---|---|---|---|---|---|"]
    for w in s["worst_cases"]:
        wc = w.get("worst_criterion") or {}
        use = f"{wc.get('metric')} {_f(wc.get('usage'), 100, 0)} %" if wc else "—"
        res = {"passed": "PASS", "failed": "FAIL", "error": "ERROR"}.get(w["status"], w["status"])
        lines.append(f"| {w['index'] if w['index'] is not None else '—'} | {w['seed']} | {res} | {use} | "
                     f"{_params_text(w['params'])} | `{w['rerun']}` |")
    bad = [e for e in s["runs"] if e["status"] != "passed"]
    if bad:
        lines += ["", "## Failed runs", ""]
        for e in bad[:50]:
            why = e.get("error") or "; ".join(e["failures"])
            lines.append(f"- run {e['index']} seed {e['seed']} ({_params_text(e['params'])}): {why}")
        if len(bad) > 50:
            lines.append(f"- … and {len(bad) - 50} more (campaign.json)")
    mpath = out / "campaign.md"
    mpath.write_text("\n".join(lines) + "\n")
    return jpath, mpath
