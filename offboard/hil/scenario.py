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
* ``criteria``: ``METRIC: {max: X, why: "…"}`` — each criterion has a ``why`` and one or more of
  ``max``, ``min`` (numbers; a list metric is judged by its largest / smallest element), ``equals``
  (a value), ``contains`` (a substring), ``one_of`` (a list of values). METRIC is a key of the flight's
  metrics (:data:`METRICS`) or ``segments.N.KEY`` (:data:`SEGMENT_METRICS`).

The ``mock`` and ``offboard`` sections are checked at load time by building the mock's configuration,
the daemon's settings and the controller, so their errors name the scenario file too.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from offboard.conf import CONFIG_DIR, ConfigError, Layers, build, read_yaml
from offboard.daemon.mission import Mission, load_mission
from offboard.metrics import EVENT_RESPONSE_KEYS

HIL_DIR = CONFIG_DIR / "scenarios" / "hil"
TOP_KEYS = ("name", "description", "personality", "mission", "mock", "offboard", "criteria")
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
)
SEGMENT_METRICS: tuple[str, ...] = (
    "kind", "flown", "completed", "t_start_s", "t_end_s", "hold_window_s", "step_m", "settle_time_s", "overshoot_m",
    "overshoot_pct",
    "rms_position_error_m", "max_position_error_last_10s_m", "final_position_error_m", "final_yaw_error_rad",
    "rms_tracking_error_m", "max_tracking_error_m", "max_speed_m_s", "steady_after_s", "rms_tracking_error_steady_m",
    "max_tracking_error_steady_m",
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
    criteria: tuple[Criterion, ...] = ()

    @property
    def stem(self) -> str:
        return Path(self.path).stem


def _err(path: Path, key: str, text: str) -> ConfigError:
    return ConfigError(f"{path}: {key}: {text}")


def _unknown(path: Path, where: str, key: str, known: tuple[str, ...]) -> ConfigError:
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"
    return _err(path, f"{where}{key}", f"unknown key {key!r}{hint}")


def _criterion(path: Path, metric: str, spec: Any, mission: Mission) -> Criterion:
    where = f"criteria.{metric}"
    parts = metric.split(".")
    if parts[0] == "segments":
        if len(parts) != 3 or not parts[1].isdigit():
            raise _err(path, where, "a segment metric is segments.N.KEY")
        if int(parts[1]) >= len(mission.segments):
            n = len(mission.segments)
            raise _err(path, where, f"the mission has {n} segments (0..{n - 1})")
        if parts[2] not in SEGMENT_METRICS:
            raise _unknown(path, f"criteria.segments.{parts[1]}.", parts[2], SEGMENT_METRICS)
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
        return build(Mission, raw, layers, "mission"), "inline"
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
    sc = HilScenario(name=name, path=str(p), mission=mission, mission_ref=ref, description=description,
                     personality=personality, mock=sections["mock"], offboard=sections["offboard"],
                     criteria=criteria)
    if validate:
        check_configuration(sc)
    return sc


def check_configuration(sc: HilScenario, personality: str | None = None, controller: str | None = None) -> None:
    """Build the mock's configuration, the daemon's settings and the controller (errors name the file)."""
    from offboard.control import make_controller
    from offboard.daemon.config import load_daemon_settings
    from sitl_mock.config import load_mock_config

    load_mock_config(personality or sc.personality, overrides=[(sc.mock, sc.path)])
    settings = load_daemon_settings(overrides=offboard_layers(sc, controller))
    try:
        make_controller(settings.controller, output="rates")
    except ValueError as exc:
        raise ConfigError(f"{sc.path}: offboard.controller: {exc}") from None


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
    import dataclasses

    src = Path(source)
    known = {c.metric for c in sc.criteria}
    for metric in drop:
        if metric not in known:
            raise _err(src, f"drop_criteria.{metric}",
                       f"scenario {sc.stem!r} has no criterion on {metric!r} (it has: {', '.join(sorted(known))})")
    new = {str(k): _criterion(src, str(k), v, sc.mission) for k, v in overrides.items()}
    kept = [new.pop(c.metric, c) for c in sc.criteria if c.metric not in drop]
    criteria = (*kept, *new.values())
    if not criteria:
        raise _err(src, "drop_criteria", "no criterion left to judge a flight by")
    return dataclasses.replace(sc, criteria=tuple(criteria))
