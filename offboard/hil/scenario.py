"""HIL scenario files (``config/scenarios/hil/*.yaml``), loaded strictly.

A scenario is a mapping with these keys (any other key is an error naming the key and the file):

* ``name`` (string, required), ``description`` (string);
* ``personality``: ``px4`` (default) or ``ardupilot`` — the mock's MAVLink personality;
* ``mission``: a ``config/missions`` name or file, or an inline mission (``name``, ``segments``,
  ``land_at_end``) exactly as a mission file;
* ``mock``: overrides of the mock's configuration (``config/mock/defaults.yaml``: ``disturbance``,
  ``wind_ned_m_s``, ``faults``, ``vehicle``, ``plant.*`` …); ``personality``, ``link`` and ``time`` are
  the harness's;
* ``offboard``: overrides of the daemon's settings (``config/daemon/defaults.yaml``: ``daemon.*``,
  ``controller.*`` — the controller variant, its gains, ``controller.model.*`` …);
* ``inject``: a disturbance made through the target's own simulation parameters (ArduPilot SITL's
  SIM_*, PX4 SIH's SIH_*), at a moment of the mission, on the mock and on a real SITL alike
  (:mod:`offboard.hil.disturbance`; its metrics are ``inject_*``). Such a scenario is flown on kinds
  ``mock`` and ``sitl``, where the target has the parameters (else not applicable, with the reason found
  when it was asked), never on ``vehicle``;
* ``criteria``: ``METRIC: {max: X, why: "…"}`` — each criterion has a ``why`` and one or more of
  ``max``, ``min`` (numbers; a list metric is judged by its largest / smallest element), ``equals``
  (a value), ``contains`` (a substring), ``one_of`` (a list of values). METRIC is a key of the flight's
  metrics (:data:`METRICS`) or ``segments.N.KEY`` (:data:`SEGMENT_METRICS`). These apply to every
  target kind;
* ``targets``: per target kind (:data:`TARGET_KINDS`: ``mock`` the bundled mock, ``sitl`` a simulator
  behind a URL, ``vehicle`` a real vehicle), a layer over ``criteria``:
  ``criteria`` (replacing the criterion on the same metric, or added), ``drop_criteria``
  (``METRIC: "why it does not apply"``), ``settle_tol_m`` (the settle band, m: see
  ``config/scenarios/target-kinds.yaml`` for the defaults), ``not_applicable`` ("why": the scenario
  is not flown on this kind), and per autopilot (``px4``, ``ardupilot``: the mock's personality, or the
  autopilot detected behind the URL) a further layer with ``criteria``, ``drop_criteria``,
  ``settle_tol_m``. :func:`for_target` resolves them: common → kind → autopilot.

A scenario whose ``mock`` section injects something (disturbance, wind, payload, link faults, plant
changes) needs what a URL target cannot do: it is *not applicable* on the kinds ``sitl`` and
``vehicle`` (:func:`not_applicable`); the keys that only choose *which* mock flies (``vehicle``: its
airframe, ``estimator``: truth or an EKF-like estimate, :data:`MOCK_SETUP_KEYS`) inject nothing — a
real target brings its own airframe and estimator — so they do not make a scenario mock-only. Such a
scenario is reported as such, never flown nor failed there; a criterion on
a metric that needs the mock's truth (:data:`MOCK_ONLY_METRICS`) may only apply to kind ``mock``.

The ``mock`` and ``offboard`` sections are checked at load time by building the mock's configuration,
the daemon's settings and the controller, and every (kind, autopilot) resolution of the criteria is
built, so their errors name the scenario file and the key too.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from offboard.conf import CONFIG_DIR, ConfigError, Layers, build, read_yaml
from offboard.daemon.mission import Mission, check_mission, load_mission, resolve_files
from offboard.hil.disturbance import InjectSpec, load_inject
from offboard.metrics import DISTURBANCE_RESPONSE_KEYS, EVENT_RESPONSE_KEYS, SETTLE_TOL_M

HIL_DIR = CONFIG_DIR / "scenarios" / "hil"
TARGET_KINDS_FILE = CONFIG_DIR / "scenarios" / "target-kinds.yaml"
TOP_KEYS = ("name", "description", "personality", "mission", "mock", "offboard", "inject", "criteria", "targets")
#: Target kinds: ``mock`` the bundled mock (lockstep, its truth known), ``sitl`` a simulator behind a URL,
#: ``vehicle`` a real vehicle behind a URL.
TARGET_KINDS = ("mock", "sitl", "vehicle")
AUTOPILOTS = ("px4", "ardupilot")
LAYER_KEYS = ("criteria", "drop_criteria", "settle_tol_m")
TARGET_KEYS = (*LAYER_KEYS, "not_applicable", *AUTOPILOTS)
HARNESS_MOCK_KEYS = ("personality", "link", "time")
CRITERION_KEYS = ("why", "max", "min", "equals", "contains", "one_of")

#: Metric keys a criterion may name (see offboard.metrics and offboard.hil.runner.hil_metrics).
METRICS: tuple[str, ...] = (
    # the demo's (first hover segment; settle counted from the switch into offboard)
    "ok", "reason", "flown", "settle_time_s", "final_position_error_m", "rms_position_error_m",
    "max_position_error_last_10s_m", "final_yaw_error_rad", "rms_yaw_error_rad", "u1_mean_last_period_n",
    "u1_min_n", "u1_max_n", "thrust_norm_min", "thrust_norm_max", "max_tilt_rad", "max_commanded_tilt_rad",
    "ndo_max_abs_error_after_5s", "loop_rate_hz", "loop_rate_wall_hz", "latency_p50_ms", "latency_p99_ms",
    "mode_changes", "landed", "disarmed", "sim_time_s",
    # mission
    "mission_complete", "segments_completed", "hover_rms_error_worst_m", "hover_settle_worst_s",
    "overshoot_worst_m", "overshoot_worst_pct", "tracking_rms_error_m", "tracking_max_error_m",
    "tracking_max_speed_m_s", "tracking_rms_error_steady_m", "tracking_max_error_steady_m",
    # effort, estimate, loop, modes
    "thrust_saturation_time_s", "tilt_saturation_time_s", "rate_saturation_time_s", "thrust_effort_rms",
    "rate_effort_rms_rad_s", "flying_time_s", "disturbance_estimate_rms_error", "disturbance_estimate_max_error",
    "loop_jitter_ms", "mode_change_count", "final_mode", "law_stop_reason", "handover_mode",
    "handover_confirmed", "failsafe_count", "failsafes",
    # the response to a payload change (mock only; None without one)
    *(f"payload_{k}" for k in EVENT_RESPONSE_KEYS),
    # body-rate effort and saturation share over the mission (take-off done → last segment done)
    "rate_saturation_fraction", "mission_rate_effort_rms_rad_s", "mission_rate_saturation_fraction",
    # the worst hover hold's steady offset and its wander about it
    "hover_offset_worst_m", "hover_rms_about_mean_worst_m",
    # a disturbance injected through the target's simulation parameters (inject:; None without one)
    "inject_t_s", "inject_confirmed", "inject_restored", "inject_clean_start",
    *(f"inject_{k}" for k in DISTURBANCE_RESPONSE_KEYS),
)
#: Metrics that need the mock's truth, with the reason they are unavailable on a URL target.
MOCK_ONLY_METRICS: dict[str, str] = {
    "disturbance_estimate_rms_error": "needs the true disturbance, which only the mock knows",
    "disturbance_estimate_max_error": "needs the true disturbance, which only the mock knows",
    "ndo_max_abs_error_after_5s": "needs the true disturbance, which only the mock knows",
    **{f"payload_{k}": "a payload change is the mock's injection" for k in EVENT_RESPONSE_KEYS},
}
SEGMENT_METRICS: tuple[str, ...] = (
    "kind", "flown", "completed", "t_start_s", "t_end_s", "hold_window_s", "step_m", "settle_time_s", "overshoot_m",
    "overshoot_pct",
    "rms_position_error_m", "max_position_error_last_10s_m", "final_position_error_m", "final_yaw_error_rad",
    "rms_tracking_error_m", "max_tracking_error_m", "max_speed_m_s", "steady_after_s", "rms_tracking_error_steady_m",
    "max_tracking_error_steady_m", "settle_tol_m", "mean_offset_m", "rms_about_mean_m", "rate_effort_rms_rad_s",
    "rate_saturation_fraction", "reference_max_speed_xy_m_s", "reference_max_speed_z_m_s",
    "reference_max_acc_xy_m_s2", "reference_max_acc_z_m_s2", "rms_yaw_tracking_error_rad",
)


@dataclass(frozen=True)
class Criterion:
    metric: str
    why: str
    max: float | None = None
    min: float | None = None
    equals: Any = None
    contains: str | None = None
    one_of: tuple[Any, ...] | None = None

    def describe(self) -> str:
        parts = []
        if self.min is not None:
            parts.append(f">= {self.min:g}")
        if self.max is not None:
            parts.append(f"<= {self.max:g}")
        if self.equals is not None:
            parts.append(f"== {self.equals!r}")
        if self.contains is not None:
            parts.append(f"contains {self.contains!r}")
        if self.one_of is not None:
            parts.append(f"in {list(self.one_of)!r}")
        return f"{self.metric} {' and '.join(parts)}"

    def check(self, metrics: dict[str, Any]) -> tuple[bool, Any, str]:
        """(passed, measured value, message)."""
        value = metric_value(metrics, self.metric)
        problems = []
        if self.max is not None or self.min is not None:
            nums = _numbers(value)
            if nums is None:
                problems.append(f"no value (got {value!r})")
            else:
                if self.max is not None and max(nums) > self.max:
                    problems.append(f"{_fmt(max(nums))} > {self.max:g}")
                if self.min is not None and min(nums) < self.min:
                    problems.append(f"{_fmt(min(nums))} < {self.min:g}")
        if self.equals is not None and value != self.equals:
            problems.append(f"{value!r} != {self.equals!r}")
        if self.contains is not None and (not isinstance(value, str) or self.contains not in value):
            problems.append(f"{value!r} does not contain {self.contains!r}")
        if self.one_of is not None and value not in self.one_of:
            problems.append(f"{value!r} not in {list(self.one_of)!r}")
        msg = f"{self.describe()}: " + ("ok" if not problems else "; ".join(problems))
        return not problems, value, msg


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _numbers(value: Any) -> list[float] | None:
    vals = value if isinstance(value, list | tuple) else [value]
    out = []
    for v in vals:
        if v is None or isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            return None
        out.append(float(v))
    return out or None


def metric_value(metrics: dict[str, Any], dotted: str) -> Any:
    """The value at *dotted* (``segments.1.overshoot_m`` indexes lists); None when absent."""
    node: Any = metrics
    for part in dotted.split("."):
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    return node


@dataclass(frozen=True)
class TargetLayer:
    """One layer of ``targets`` (a kind's, or an autopilot's on a kind), as written (checked at load)."""

    where: str  #: its key path, e.g. ``targets.sitl.px4``
    criteria: dict[str, Any] = field(default_factory=dict)
    drop_criteria: dict[str, str] = field(default_factory=dict)
    settle_tol_m: float | None = None


@dataclass(frozen=True)
class TargetSpec:
    layer: TargetLayer
    not_applicable: str | None = None
    autopilots: dict[str, TargetLayer] = field(default_factory=dict)


@dataclass(frozen=True)
class HilScenario:
    name: str
    path: str
    mission: Mission
    #: The mission as written: a config/missions name or file, or "inline".
    mission_ref: str
    description: str = ""
    personality: str = "px4"
    mock: dict[str, Any] = field(default_factory=dict)
    offboard: dict[str, Any] = field(default_factory=dict)
    #: The criteria: as loaded, those for every target kind; after :func:`for_target`, the resolved ones.
    criteria: tuple[Criterion, ...] = ()
    targets: dict[str, TargetSpec] = field(default_factory=dict)
    #: A disturbance made through the target's own simulation parameters (:mod:`offboard.hil.disturbance`).
    inject: InjectSpec | None = None
    #: Set by :func:`for_target`: what the criteria were resolved for, and the settle band (m) with its why.
    target_kind: str | None = None
    autopilot: str | None = None
    settle_tol_m: float = SETTLE_TOL_M
    settle_why: str = "the default settle band (offboard.metrics.SETTLE_TOL_M)"

    @property
    def stem(self) -> str:
        return Path(self.path).stem


def _err(path: Path, key: str, text: str) -> ConfigError:
    return ConfigError(f"{path}: {key}: {text}")


def _unknown(path: Path, where: str, key: str, known: tuple[str, ...]) -> ConfigError:
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"
    return _err(path, f"{where}{key}", f"unknown key {key!r}{hint}")


def _criterion(path: Path, metric: str, spec: Any, mission: Mission, prefix: str = "") -> Criterion:
    where = f"{prefix}criteria.{metric}"
    parts = metric.split(".")
    if parts[0] == "segments":
        if len(parts) != 3 or not parts[1].isdigit():
            raise _err(path, where, "a segment metric is segments.N.KEY")
        if int(parts[1]) >= len(mission.segments):
            n = len(mission.segments)
            raise _err(path, where, f"the mission has {n} segments (0..{n - 1})")
        if parts[2] not in SEGMENT_METRICS:
            raise _unknown(path, f"{prefix}criteria.segments.{parts[1]}.", parts[2], SEGMENT_METRICS)
    elif metric not in METRICS:
        close = difflib.get_close_matches(metric, list(METRICS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else " (see offboard/hil/scenario.py METRICS)"
        raise _err(path, where, f"unknown metric {metric!r}{hint}")
    if not isinstance(spec, dict):
        raise _err(path, where, f"expected a mapping like {{max: 0.03, why: ...}}, got {spec!r}")
    for key in spec:
        if key not in CRITERION_KEYS:
            raise _unknown(path, f"{where}.", str(key), CRITERION_KEYS)
    why = spec.get("why")
    if not isinstance(why, str) or not why.strip():
        raise _err(path, f"{where}.why", "every criterion needs a one-line why (a string)")
    kwargs: dict[str, Any] = {}
    for key in ("max", "min"):
        if key in spec:
            v = spec[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise _err(path, f"{where}.{key}", f"expected a number, got {v!r}")
            kwargs[key] = float(v)
    if "contains" in spec:
        if not isinstance(spec["contains"], str):
            raise _err(path, f"{where}.contains", f"expected a string, got {spec['contains']!r}")
        kwargs["contains"] = spec["contains"]
    if "equals" in spec:
        if spec["equals"] is None:
            raise _err(path, f"{where}.equals", "a value is required (got null)")
        kwargs["equals"] = spec["equals"]
    if "one_of" in spec:
        if not isinstance(spec["one_of"], list) or not spec["one_of"]:
            raise _err(path, f"{where}.one_of", f"expected a non-empty list, got {spec['one_of']!r}")
        kwargs["one_of"] = tuple(spec["one_of"])
    if not kwargs:
        raise _err(path, where, "give at least one of max, min, equals, contains, one_of")
    return Criterion(metric=metric, why=why.strip(), **kwargs)


def _mission(path: Path, raw: Any) -> tuple[Mission, str]:
    if isinstance(raw, str):
        try:
            return load_mission(raw), raw
        except ConfigError as exc:
            raise _err(path, "mission", str(exc)) from None
    if isinstance(raw, dict):
        layers = Layers().add(raw, str(path), ("mission",))
        return resolve_files(build(Mission, raw, layers, "mission"), path.parent), "inline"
    raise _err(path, "mission", f"expected a config/missions name or an inline mission mapping, got {raw!r}")


def read_header(p: Path, data: dict[str, Any], allowed: tuple[str, ...],
                required: tuple[str, ...]) -> tuple[str, str]:
    """Check a spec file's top-level keys (unknown → error naming it, with the closest allowed one;
    *required* present) and return its ``name`` and ``description``."""
    for key in data:
        if key not in allowed:
            raise _unknown(p, "", str(key), allowed)
    for key in required:
        if key not in data:
            raise _err(p, "top level", f"missing key {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise _err(p, "name", f"expected a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _err(p, "description", f"expected a string, got {description!r}")
    return name, description


def load_scenario(path: str | Path, validate: bool = True) -> HilScenario:
    """Load one scenario file strictly; with *validate*, also build the mock and daemon configuration."""
    p = Path(path)
    data = read_yaml(p)
    name, description = read_header(p, data, TOP_KEYS, ("name", "mission", "criteria"))
    personality = data.get("personality", "px4")
    if personality not in ("px4", "ardupilot"):
        raise _err(p, "personality", f"{personality!r} is not one of ['px4', 'ardupilot']")
    mission, ref = _mission(p, data["mission"])
    sections = {}
    for key in ("mock", "offboard"):
        sec = data.get(key) or {}
        if not isinstance(sec, dict):
            raise _err(p, key, f"expected a mapping, got {sec!r}")
        sections[key] = sec
    for key in HARNESS_MOCK_KEYS:
        if key in sections["mock"]:
            raise _err(p, f"mock.{key}", "set by the harness (use the top-level personality key, "
                                         "or --personality)" if key == "personality" else "set by the harness")
    crit = data["criteria"]
    if not isinstance(crit, dict) or not crit:
        raise _err(p, "criteria", "expected a non-empty mapping METRIC: {max: ..., why: ...}")
    criteria = tuple(_criterion(p, str(k), v, mission) for k, v in crit.items())
    inject = load_inject(p, data["inject"], len(mission.segments)) if "inject" in data else None
    sc = HilScenario(name=name, path=str(p), mission=mission, mission_ref=ref, description=description,
                     personality=personality, mock=sections["mock"], offboard=sections["offboard"],
                     criteria=criteria, targets=_targets(p, data.get("targets"), mission), inject=inject)
    _check_targets(sc)
    if validate:
        check_configuration(sc)
    return sc


def _number(path: Path, where: str, v: Any, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(path, where, f"expected a number, got {v!r}")
    if positive and v <= 0:
        raise _err(path, where, f"must be > 0, got {v!r}")
    return float(v)


def _drop_map(path: Path, where: str, raw: Any) -> dict[str, str]:
    if not isinstance(raw, dict):
        raise _err(path, where, f'expected a mapping METRIC: "why it does not apply", got {raw!r}')
    for k, v in raw.items():
        if not isinstance(v, str) or not v.strip():
            raise _err(path, f"{where}.{k}", "give the reason the criterion does not apply (a string)")
    return {str(k): v.strip() for k, v in raw.items()}


def _layer(path: Path, where: str, raw: Any, allowed: tuple[str, ...], mission: Mission) -> TargetLayer:
    if not isinstance(raw, dict):
        raise _err(path, where, f"expected a mapping with {', '.join(allowed)}, got {raw!r}")
    for key in raw:
        if key not in allowed:
            raise _unknown(path, f"{where}.", str(key), allowed)
    crit = raw.get("criteria") or {}
    if not isinstance(crit, dict):
        raise _err(path, f"{where}.criteria", f"expected a mapping METRIC: {{max: ..., why: ...}}, got {crit!r}")
    for k, v in crit.items():
        _criterion(path, str(k), v, mission, prefix=f"{where}.")  # checked here, built when resolved
    tol = raw.get("settle_tol_m")
    return TargetLayer(where=where, criteria={str(k): v for k, v in crit.items()},
                       drop_criteria=_drop_map(path, f"{where}.drop_criteria", raw.get("drop_criteria") or {}),
                       settle_tol_m=None if tol is None else _number(path, f"{where}.settle_tol_m", tol, True))


def _targets(path: Path, raw: Any, mission: Mission) -> dict[str, TargetSpec]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise _err(path, "targets", f"expected a mapping of target kinds ({', '.join(TARGET_KINDS)}), got {raw!r}")
    out = {}
    for kind, spec in raw.items():
        if kind not in TARGET_KINDS:
            raise _unknown(path, "targets.", str(kind), TARGET_KINDS)
        where = f"targets.{kind}"
        layer = _layer(path, where, spec, TARGET_KEYS, mission)
        na = spec.get("not_applicable")
        if na is not None:
            if not isinstance(na, str) or not na.strip():
                raise _err(path, f"{where}.not_applicable", "give the reason (a string)")
            others = sorted(k for k in spec if k != "not_applicable")
            if others:
                raise _err(path, f"{where}.{others[0]}", "the scenario is not applicable on this kind "
                                                         "(not_applicable): nothing here would be judged")
        autopilots = {a: _layer(path, f"{where}.{a}", spec[a], LAYER_KEYS, mission) for a in AUTOPILOTS if a in spec}
        out[str(kind)] = TargetSpec(layer=layer, not_applicable=na.strip() if na else None, autopilots=autopilots)
    return out


#: ``mock`` keys that choose which mock flies, not what is injected into it (see the module docstring).
MOCK_SETUP_KEYS = frozenset({"vehicle", "estimator"})


def not_applicable(sc: HilScenario, kind: str) -> str | None:
    """Why *sc* is not flown on target kind *kind* (None: it is): its ``targets.KIND.not_applicable``, or,
    on ``sitl`` and ``vehicle``, a ``mock`` section that injects something (the mock's injection, which a
    URL target cannot do; :data:`MOCK_SETUP_KEYS` inject nothing)."""
    spec = sc.targets.get(kind)
    if spec is not None and spec.not_applicable:
        return spec.not_applicable
    if sc.inject is not None and kind == "vehicle":
        return ("its disturbance is made through a simulator's own parameters (inject:), and a real vehicle is "
                "never written to")
    injected = sorted(k for k in sc.mock if k not in MOCK_SETUP_KEYS)
    if kind != "mock" and injected:
        return (f"needs the mock's injection ({', '.join(injected)}), which a {kind} target "
                "behind a URL cannot do")
    return None


def _check_targets(sc: HilScenario) -> None:
    """Every (kind, autopilot) resolution builds; kinds where the scenario is not applicable carry no layer;
    no criterion needing the mock's truth applies off the mock."""
    p = Path(sc.path)
    for kind in TARGET_KINDS:
        reason = not_applicable(sc, kind)
        spec = sc.targets.get(kind)
        if reason is not None:
            if spec is not None and not spec.not_applicable:
                raise _err(p, f"targets.{kind}", f"the scenario is not applicable on {kind} ({reason}): "
                                                 "criteria here would never be judged")
            continue
        for autopilot in AUTOPILOTS:
            resolved = for_target(sc, kind, autopilot)
            if kind != "mock":
                for c in resolved.criteria:
                    if c.metric in MOCK_ONLY_METRICS:
                        raise _err(p, _source_key(sc, kind, autopilot, c.metric),
                                   f"{c.metric} {MOCK_ONLY_METRICS[c.metric]}: such a criterion applies to kind "
                                   "mock only (put it under targets.mock)")


def _source_key(sc: HilScenario, kind: str, autopilot: str, metric: str) -> str:
    """The key path where the criterion on *metric* that applies to (*kind*, *autopilot*) is written."""
    spec = sc.targets.get(kind)
    if spec is not None:
        for layer in (spec.autopilots.get(autopilot), spec.layer):
            if layer is not None and metric in layer.criteria:
                return f"{layer.where}.criteria.{metric}"
    return f"criteria.{metric}"


@functools.cache
def target_defaults() -> dict[str, dict[str, tuple[float, str]]]:
    """``config/scenarios/target-kinds.yaml``: the default settle band (m, why) per kind and autopilot
    (key ``""``: the kind's own)."""
    p = TARGET_KINDS_FILE
    data = read_yaml(p)
    out: dict[str, dict[str, tuple[float, str]]] = {}

    def band(where: str, raw: Any) -> tuple[float, str]:
        why = raw.get("why")
        if not isinstance(why, str) or not why.strip():
            raise _err(p, f"{where}.why", "every settle band needs a why (a string)")
        return _number(p, f"{where}.settle_tol_m", raw.get("settle_tol_m"), True), why.strip()

    for kind, raw in data.items():
        if kind not in TARGET_KINDS:
            raise _unknown(p, "", str(kind), TARGET_KINDS)
        if not isinstance(raw, dict):
            raise _err(p, kind, f"expected a mapping, got {raw!r}")
        out[kind] = {}
        for key, v in raw.items():
            if key not in ("settle_tol_m", "why", *AUTOPILOTS):
                raise _unknown(p, f"{kind}.", str(key), ("settle_tol_m", "why", *AUTOPILOTS))
            if key in AUTOPILOTS:
                if not isinstance(v, dict):
                    raise _err(p, f"{kind}.{key}", f"expected a mapping {{settle_tol_m: ..., why: ...}}, got {v!r}")
                for k2 in v:
                    if k2 not in ("settle_tol_m", "why"):
                        raise _unknown(p, f"{kind}.{key}.", str(k2), ("settle_tol_m", "why"))
                out[kind][key] = band(f"{kind}.{key}", v)
        if "settle_tol_m" in raw:
            out[kind][""] = band(kind, raw)
    return out


def for_target(sc: HilScenario, kind: str, autopilot: str | None) -> HilScenario:
    """*sc* with its criteria resolved for target kind *kind* and *autopilot* (None: not known, the kind's
    layer only): the common criteria, then ``targets.KIND``, then ``targets.KIND.AUTOPILOT`` (each replacing
    the criterion on the same metric, adding, dropping); the settle band from the same layers, else
    ``config/scenarios/target-kinds.yaml``, else 5 cm."""
    if kind not in TARGET_KINDS:
        raise ConfigError(f"target kind {kind!r}: not one of {list(TARGET_KINDS)}")
    p = Path(sc.path)
    spec = sc.targets.get(kind)
    layers = [] if spec is None else [spec.layer, *([spec.autopilots[autopilot]] if autopilot in spec.autopilots
                                                   else [])]
    criteria = sc.criteria
    tol, why = SETTLE_TOL_M, "the default settle band (offboard.metrics.SETTLE_TOL_M)"
    defaults = target_defaults().get(kind, {})
    for key in ("", autopilot or ""):
        if key in defaults:
            tol, why = defaults[key][0], f"{defaults[key][1]} ({TARGET_KINDS_FILE.name})"
    for layer in layers:
        criteria = _layered(criteria, layer.criteria, layer.drop_criteria, p, f"{layer.where}.", sc.mission,
                            sc.stem)
        if layer.settle_tol_m is not None:
            tol, why = layer.settle_tol_m, f"{layer.where}.settle_tol_m of {p.name}"
    if not criteria:
        raise _err(p, f"targets.{kind}", "no criterion left to judge a flight by")
    return dataclasses.replace(sc, criteria=criteria, target_kind=kind, autopilot=autopilot, settle_tol_m=tol,
                               settle_why=why)


def _layered(criteria: tuple[Criterion, ...], overrides: dict[str, Any], drop: Iterable[str], path: Path,
             prefix: str, mission: Mission, stem: str) -> tuple[Criterion, ...]:
    """*criteria* with those of *overrides* replacing the one on the same metric or added, and without those
    on the metrics in *drop* (each must exist); errors name *path* and the key under *prefix*."""
    known = {c.metric for c in criteria}
    drop = tuple(drop)
    for metric in drop:
        if metric not in known:
            raise _err(path, f"{prefix}drop_criteria.{metric}",
                       f"scenario {stem!r} has no criterion on {metric!r} (it has: {', '.join(sorted(known))})")
    new = {str(k): _criterion(path, str(k), v, mission, prefix=prefix) for k, v in overrides.items()}
    kept = [new.pop(c.metric, c) for c in criteria if c.metric not in drop]
    return (*kept, *new.values())


def check_configuration(sc: HilScenario, personality: str | None = None, controller: str | None = None) -> None:
    """Build the mock's configuration, the daemon's settings and the controller — a law of this project; the
    ``autopilot`` variant has none (errors name the file)."""
    from offboard.control import make_controller
    from offboard.control.config import AUTOPILOT_VARIANT
    from offboard.daemon.config import load_daemon_settings
    from sitl_mock.config import load_mock_config

    load_mock_config(personality or sc.personality, overrides=[(sc.mock, sc.path)])
    settings = load_daemon_settings(overrides=offboard_layers(sc, controller))
    try:
        if settings.controller.variant != AUTOPILOT_VARIANT:  # the autopilot's own position control: no law to build
            make_controller(settings.controller, output="rates")
    except ValueError as exc:
        raise ConfigError(f"{sc.path}: offboard.controller: {exc}") from None
    check_mission(sc.mission, settings, f"{sc.path}: mission")


def offboard_layers(sc: HilScenario, controller: str | None) -> list[tuple[dict[str, Any], str]]:
    layers: list[tuple[dict[str, Any], str]] = [(sc.offboard, sc.path)]
    if controller is not None:
        layers.append(({"controller": {"variant": controller}}, f"--controller {controller}"))
    return layers


def find_scenarios(args: list[str]) -> list[Path]:
    """Files and folders (every ``*.yaml`` in it, sorted) → scenario files; a bare name looks in HIL_DIR."""
    out: list[Path] = []
    for a in args:
        p = Path(a)
        if p.is_dir():
            found = sorted(p.glob("*.yaml"))
            if not found:
                raise ConfigError(f"{p}: no *.yaml scenario files in this folder")
            out += found
        elif p.exists():
            out.append(p)
        elif (HIL_DIR / f"{a}.yaml").exists():
            out.append(HIL_DIR / f"{a}.yaml")
        else:
            known = ", ".join(sorted(q.stem for q in HIL_DIR.glob("*.yaml")))
            raise ConfigError(f"{a}: no such scenario file or folder (scenarios in {HIL_DIR}: {known})")
    return out


def with_criteria(sc: HilScenario, overrides: dict[str, Any], drop: tuple[str, ...] | list[str],
                  source: str) -> HilScenario:
    """*sc* with the criteria of *overrides* (``METRIC: {max: …, why: …}``, replacing the scenario's
    criterion on the same metric or adding one) and without those on the metrics in *drop*; errors
    name *source* (e.g. a campaign spec)."""
    criteria = _layered(sc.criteria, overrides, drop, Path(source), "", sc.mission, sc.stem)
    if not criteria:
        raise _err(Path(source), "drop_criteria", "no criterion left to judge a flight by")
    return dataclasses.replace(sc, criteria=criteria)
