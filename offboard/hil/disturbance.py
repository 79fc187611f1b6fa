"""A scenario's disturbance injected through the target's own simulation parameters (sans-IO).

A HIL scenario's ``inject`` section names one physical disturbance and when it starts; this module turns
it into the parameter changes that make it on the autopilot flown — ArduPilot SITL's SIM_* or PX4 SIH's
SIH_* (their semantics: :mod:`sitl_mock.sim_params`, which gives the mock the same parameters) — or
says why it cannot be made there. :mod:`offboard.hil.inject` does the I/O (read, set, confirm, restore).

``inject`` keys (the loader is strict: an unknown key or a bad value is an error naming it and the file):

* ``at: {segment: N, after_reached_s: S}`` — S seconds of vehicle time after mission segment N was
  reached (the mission runner's "segment N reached"): the same moment of the flight for every
  controller and every target. The changes are put back when segment N is done (the hold ends), or when
  the flight ends however it ends, whichever comes first.
* ``disturbance`` — ``kind`` and its values:

  - ``wind``: ``speed_m_s``, ``from_deg`` (clockwise from north: where it blows from), ``turbulence_m_s``
    (0), ``height_profile`` (false: the vehicle feels ``speed_m_s`` at any height; true: the SITL's
    own profile, ArduPilot's square law below SIM_WIND_T_ALT), ``time_constant_s`` (ArduPilot's
    SIM_WIND_TC, 0.1 — its smallest: a rise of 16 ms);
  - ``payload``: ``add_mass_pct``; ``duration_s`` for the force equivalent (ArduPilot);
  - ``weak_motor``: ``motor`` (1..4), ``engine_mul`` (ArduPilot's SIM_ENGINE_MUL), ``thrust_scale_all``
    (every motor's thrust, where one motor cannot be weakened: PX4 SIH's SIH_T_MAX);
  - ``shove``: ``accel_frd_m_s2`` [x, y, z] (body FRD), ``duration_s``.

* ``metrics`` — ``peak_window_s`` (10: the peak deviation is taken over [t, t + 10 s]) and
  ``steady_window_s`` ([10, 20]: RMS and mean offset over [t + 10, t + 20] s), t the injection.

The mapping (:func:`needed`, :func:`plan`; the table with its reasons: docs/disturbances.md), in the
order the parameters are set:

* wind — ArduPilot: SIM_WIND_TC, SIM_WIND_T (1, no height profile, unless ``height_profile``),
  SIM_WIND_DIR, SIM_WIND_TURB, SIM_WIND_SPD; PX4 SIH: SIH_WIND_E, SIH_WIND_N (the wind *from* north /
  east), turbulence not mapped;
* payload — ArduPilot: SIM_SHOVE_Z = g·pct/100 body-down, SIM_SHOVE_TIME = ``duration_s`` (a force
  equivalent: ArduPilot SITL has no mass parameter); PX4 SIH: SIH_MASS × (1 + pct/100);
* weak_motor — ArduPilot: SIM_ENGINE_MUL, SIM_ENGINE_FAIL | bit (motor − 1); PX4 SIH: SIH_T_MAX ×
  ``thrust_scale_all`` (it cannot weaken one motor);
* shove — ArduPilot: SIM_SHOVE_X, _Y, _Z, SIM_SHOVE_TIME; PX4 SIH: not mapped (no such parameter).

The changes are made in the order listed (the last one is the one that starts the disturbance: its
confirmation time is the injection time) and put back in the reverse order (SIM_ENGINE_FAIL before
SIM_ENGINE_MUL: with the default MUL 0 a motor in FAIL is cut).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from offboard.conf import ConfigError

G_M_S2 = 9.80665  #: standard gravity (ArduPilot GRAVITY_MSS): the payload's force equivalent
KINDS = ("wind", "payload", "weak_motor", "shove")
AUTOPILOTS = ("px4", "ardupilot")
#: Values at which a simulation parameter disturbs nothing: anything else before a flight is a disturbance
#: left by another run or tool (reported; the flight's ``inject_clean_start`` is then false).
NEUTRAL: dict[str, float] = {"SIM_WIND_SPD": 0.0, "SIM_WIND_TURB": 0.0, "SIM_ENGINE_FAIL": 0.0,
                             "SIM_SHOVE_TIME": 0.0, "SIH_WIND_N": 0.0, "SIH_WIND_E": 0.0}


@dataclass(frozen=True)
class At:
    """When the disturbance starts: *after_reached_s* of vehicle time after mission segment *segment* was reached."""

    segment: int
    after_reached_s: float


@dataclass(frozen=True)
class Disturbance:
    """One physical disturbance (module docstring); unused fields stay None."""

    kind: str
    speed_m_s: float | None = None
    from_deg: float | None = None
    turbulence_m_s: float = 0.0
    height_profile: bool = False
    time_constant_s: float = 0.1
    add_mass_pct: float | None = None
    duration_s: float | None = None
    motor: int | None = None
    engine_mul: float | None = None
    thrust_scale_all: float | None = None
    accel_frd_m_s2: tuple[float, float, float] | None = None

    def describe(self) -> str:
        if all(v is None for v in (self.speed_m_s, self.add_mass_pct, self.motor, self.accel_frd_m_s2)):
            return self.kind  # only its kind known (read back from a recording's events)
        if self.kind == "wind":
            turb = f", turbulence {self.turbulence_m_s:g} m/s" if self.turbulence_m_s else ""
            return f"wind {self.speed_m_s:g} m/s from {self.from_deg:g} deg{turb}"
        if self.kind == "payload":
            return f"payload +{self.add_mass_pct:g} %"
        if self.kind == "weak_motor":
            return (f"motor {self.motor} at SIM_ENGINE_MUL {self.engine_mul:g} (or every motor's thrust x "
                    f"{self.thrust_scale_all:g})")
        ax, ay, az = self.accel_frd_m_s2 or (0.0, 0.0, 0.0)
        return f"shove ({ax:g}, {ay:g}, {az:g}) m/s^2 body for {self.duration_s:g} s"


@dataclass(frozen=True)
class InjectSpec:
    """A scenario's ``inject`` section."""

    at: At
    disturbance: Disturbance
    peak_window_s: float = 10.0
    steady_window_s: tuple[float, float] = (10.0, 20.0)

    @property
    def response_window_s(self) -> float:
        """How long after the injection the metrics look: the later of the two windows' ends, s."""
        return max(self.peak_window_s, self.steady_window_s[1])


@dataclass(frozen=True)
class ParamChange:
    """One parameter set: *value* over *original* (as read), of MAV_PARAM_TYPE *param_type*."""

    name: str
    value: float
    original: float
    param_type: int


@dataclass(frozen=True)
class InjectionPlan:
    """The changes that make a disturbance on one target, in the order they are set (restored in reverse),
    and what could only be approximated or not mapped."""

    autopilot: str
    description: str
    changes: tuple[ParamChange, ...]
    notes: tuple[str, ...] = ()


class NotMappable(Exception):
    """The disturbance cannot be made on this target; the message says why."""


# ------------------------------------------------------------------------------------------ loading
def _err(path: Path, key: str, text: str) -> ConfigError:
    return ConfigError(f"{path}: {key}: {text}")


def _num(path: Path, key: str, v: Any, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(path, key, f"expected a number, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise _err(path, key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
    if hi is not None and v > hi:
        raise _err(path, key, f"must be <= {hi:g}, got {v!r}")
    return float(v)


def _keys(path: Path, where: str, raw: Any, required: tuple[str, ...], optional: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise _err(path, where, f"expected a mapping, got {raw!r}")
    allowed = (*required, *optional)
    for k in raw:
        if k not in allowed:
            raise _err(path, f"{where}.{k}", f"unknown key {k!r} (known: {', '.join(allowed)})")
    for k in required:
        if k not in raw:
            raise _err(path, where, f"missing key {k!r}")
    return raw


_KIND_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "wind": (("speed_m_s", "from_deg"), ("turbulence_m_s", "height_profile", "time_constant_s")),
    "payload": (("add_mass_pct",), ("duration_s",)),
    "weak_motor": (("motor", "engine_mul", "thrust_scale_all"), ()),
    "shove": (("accel_frd_m_s2", "duration_s"), ()),
}


def load_inject(path: Path, raw: Any, n_segments: int) -> InjectSpec:
    """The ``inject`` section of scenario *path* (its mission has *n_segments* segments), checked strictly."""
    sec = _keys(path, "inject", raw, ("at", "disturbance"), ("metrics",))
    at_raw = _keys(path, "inject.at", sec["at"], ("segment", "after_reached_s"), ())
    seg = at_raw["segment"]
    if isinstance(seg, bool) or not isinstance(seg, int) or not 0 <= seg < n_segments:
        raise _err(path, "inject.at.segment", f"a segment index of the mission (0..{n_segments - 1}), got {seg!r}")
    at = At(seg, _num(path, "inject.at.after_reached_s", at_raw["after_reached_s"], 0.0))
    d_raw = sec["disturbance"]
    if not isinstance(d_raw, dict) or d_raw.get("kind") not in KINDS:
        kind = d_raw.get("kind") if isinstance(d_raw, dict) else d_raw
        raise _err(path, "inject.disturbance.kind", f"{kind!r} is not one of {list(KINDS)}")
    kind = d_raw["kind"]
    req, opt = _KIND_KEYS[kind]
    d = _keys(path, "inject.disturbance", {k: v for k, v in d_raw.items() if k != "kind"}, req, opt)
    w = "inject.disturbance."
    kw: dict[str, Any] = {"kind": kind}
    if kind == "wind":
        kw["speed_m_s"] = _num(path, w + "speed_m_s", d["speed_m_s"], 0.0)
        kw["from_deg"] = _num(path, w + "from_deg", d["from_deg"], -360.0, 360.0)
        kw["turbulence_m_s"] = _num(path, w + "turbulence_m_s", d.get("turbulence_m_s", 0.0), 0.0)
        prof = d.get("height_profile", False)
        if not isinstance(prof, bool):
            raise _err(path, w + "height_profile", f"expected true or false, got {prof!r}")
        kw["height_profile"] = prof
        kw["time_constant_s"] = _num(path, w + "time_constant_s", d.get("time_constant_s", 0.1), 0.1)
    elif kind == "payload":
        kw["add_mass_pct"] = _num(path, w + "add_mass_pct", d["add_mass_pct"], -90.0, 500.0)
        if "duration_s" in d:
            kw["duration_s"] = _num(path, w + "duration_s", d["duration_s"], 0.0, 2.0e6, lo_open=True)
    elif kind == "weak_motor":
        motor = d["motor"]
        if isinstance(motor, bool) or not isinstance(motor, int) or not 1 <= motor <= 4:
            raise _err(path, w + "motor", f"a motor number 1..4, got {motor!r}")
        kw["motor"] = motor
        kw["engine_mul"] = _num(path, w + "engine_mul", d["engine_mul"], 0.0, 1.0)
        kw["thrust_scale_all"] = _num(path, w + "thrust_scale_all", d["thrust_scale_all"], 0.0, 1.0, lo_open=True)
    else:
        acc = d["accel_frd_m_s2"]
        if not isinstance(acc, list) or len(acc) != 3:
            raise _err(path, w + "accel_frd_m_s2", f"expected [x, y, z] in m/s^2, got {acc!r}")
        kw["accel_frd_m_s2"] = tuple(_num(path, f"{w}accel_frd_m_s2[{i}]", a) for i, a in enumerate(acc))
        kw["duration_s"] = _num(path, w + "duration_s", d["duration_s"], 0.001, 2.0e6)
    spec = InjectSpec(at, Disturbance(**kw))
    if "metrics" in sec:
        m = _keys(path, "inject.metrics", sec["metrics"], (), ("peak_window_s", "steady_window_s"))
        peak = _num(path, "inject.metrics.peak_window_s", m.get("peak_window_s", 10.0), 0.0, lo_open=True)
        sw = m.get("steady_window_s", [10.0, 20.0])
        if not isinstance(sw, list) or len(sw) != 2:
            raise _err(path, "inject.metrics.steady_window_s", f"expected [start, end] in s, got {sw!r}")
        s0 = _num(path, "inject.metrics.steady_window_s[0]", sw[0], 0.0)
        s1 = _num(path, "inject.metrics.steady_window_s[1]", sw[1], s0, lo_open=True)
        spec = InjectSpec(at, spec.disturbance, peak, (s0, s1))
    if kind == "payload" and spec.disturbance.duration_s is None:
        spec = InjectSpec(at, Disturbance(**{**kw, "duration_s": spec.response_window_s}), spec.peak_window_s,
                          spec.steady_window_s)
    return spec


# ------------------------------------------------------------------------------------------ mapping
def needed(d: Disturbance, autopilot: str) -> tuple[str, ...]:
    """The parameters *d* touches on *autopilot*, to be read before flying; :class:`NotMappable` when the
    autopilot's simulator has no way to make it."""
    if autopilot == "ardupilot":
        if d.kind == "wind":
            return ("SIM_WIND_TC", "SIM_WIND_T", "SIM_WIND_DIR", "SIM_WIND_TURB", "SIM_WIND_SPD")
        if d.kind == "payload":
            return ("SIM_SHOVE_Z", "SIM_SHOVE_TIME")
        if d.kind == "weak_motor":
            return ("SIM_ENGINE_MUL", "SIM_ENGINE_FAIL")
        return ("SIM_SHOVE_X", "SIM_SHOVE_Y", "SIM_SHOVE_Z", "SIM_SHOVE_TIME")
    if autopilot == "px4":
        if d.kind == "wind":
            return ("SIH_WIND_E", "SIH_WIND_N")
        if d.kind == "payload":
            return ("SIH_MASS",)
        if d.kind == "weak_motor":
            return ("SIH_T_MAX",)
        raise NotMappable("PX4 SIH has no parameter that pushes the vehicle (no impulse or external force in "
                          "sih_params.yaml; SIM_SHOVE_* is ArduPilot SITL's)")
    raise NotMappable(f"no simulation parameters known for autopilot {autopilot!r}")


def missing_reason(missing: list[str], autopilot: str) -> str:
    """Why a target without the parameters *missing* is not disturbed (a real vehicle, an older SITL)."""
    names = ", ".join(missing)
    hint = ""
    if autopilot == "px4" and any(n.startswith("SIH_WIND") for n in missing):
        hint = " (SIH_WIND_N / SIH_WIND_E exist in PX4 since PR 26467, February 2026)"
    elif autopilot == "px4":
        hint = " (PX4 SIH's parameters: is this a SIH SITL?)"
    elif autopilot == "ardupilot":
        hint = " (ArduPilot's SIM_* parameters exist only in SITL builds)"
    return f"the target has no {names}{hint}: not a simulator that can be disturbed this way"


def _f32(x: float) -> float:
    """*x* as the float32 the parameter carries (what its PARAM_VALUE will read back)."""
    import struct

    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def plan(d: Disturbance, autopilot: str, values: dict[str, tuple[float, int]]) -> InjectionPlan:
    """The changes that make *d* on *autopilot*, from the parameters' current *values* (name → (value,
    MAV_PARAM_TYPE), every name of :func:`needed`)."""
    names = needed(d, autopilot)
    missing = [n for n in names if n not in values]
    if missing:
        raise NotMappable(missing_reason(missing[:1], autopilot))
    new: dict[str, float] = {}
    notes: list[str] = []
    if autopilot == "ardupilot":
        if d.kind == "wind":
            assert d.speed_m_s is not None and d.from_deg is not None
            new["SIM_WIND_TC"] = d.time_constant_s
            new["SIM_WIND_T"] = values["SIM_WIND_T"][0] if d.height_profile else 1.0  # 1: WIND_TYPE_NO_LIMIT
            new["SIM_WIND_DIR"] = d.from_deg
            new["SIM_WIND_TURB"] = d.turbulence_m_s
            new["SIM_WIND_SPD"] = d.speed_m_s
            notes.append(f"SIM_WIND_TC {d.time_constant_s:g} s: the speed and direction rise through a low-pass of "
                         f"{d.time_constant_s / (2 * math.pi) * 1e3:.0f} ms")
        elif d.kind == "payload":
            assert d.add_mass_pct is not None and d.duration_s is not None
            new["SIM_SHOVE_Z"] = G_M_S2 * d.add_mass_pct / 100.0
            new["SIM_SHOVE_TIME"] = float(round(d.duration_s * 1000.0))
            notes.append("ArduPilot SITL has no mass parameter: the payload is its weight's force equivalent, "
                         f"SIM_SHOVE_Z {new['SIM_SHOVE_Z']:.3f} m/s^2 body-down for {d.duration_s:g} s (the same "
                         "steady thrust as the real payload; at the change it accelerates g*dm/m0 rather than "
                         "g*dm/m1, and mass, inertia and drag response stay the airframe's)")
        elif d.kind == "weak_motor":
            assert d.motor is not None and d.engine_mul is not None
            new["SIM_ENGINE_MUL"] = d.engine_mul
            new["SIM_ENGINE_FAIL"] = float(int(values["SIM_ENGINE_FAIL"][0]) | (1 << (d.motor - 1)))
            notes.append(f"SIM_ENGINE_MUL {d.engine_mul:g} scales motor {d.motor}'s PWM above 1000: with the SITL "
                         "quad's MOT_SPIN_MIN 0.15 and thrust expo 0.65 that is about 55 % of its thrust at "
                         "hover for 0.75 (sitl_mock/sim_params.py)")
        else:
            assert d.accel_frd_m_s2 is not None and d.duration_s is not None
            for axis, a in zip("XYZ", d.accel_frd_m_s2):
                new[f"SIM_SHOVE_{axis}"] = a
            new["SIM_SHOVE_TIME"] = float(round(d.duration_s * 1000.0))
    else:
        if d.kind == "wind":
            assert d.speed_m_s is not None and d.from_deg is not None
            r = math.radians(d.from_deg)
            new["SIH_WIND_E"] = d.speed_m_s * math.sin(r)
            new["SIH_WIND_N"] = d.speed_m_s * math.cos(r)
            if d.turbulence_m_s:
                notes.append(f"turbulence {d.turbulence_m_s:g} m/s not mapped: PX4 SIH's wind is a constant "
                             "(no turbulence model in sih.cpp); the mean wind only")
            if d.height_profile:
                notes.append("height_profile: PX4 SIH's wind has none; the vehicle feels the full speed")
        elif d.kind == "payload":
            assert d.add_mass_pct is not None
            new["SIH_MASS"] = values["SIH_MASS"][0] * (1.0 + d.add_mass_pct / 100.0)
            notes.append("SIH_MASS: SIH's inertia (SIH_IXX ...) is not changed: a payload at the centre of mass")
        else:  # weak_motor (shove raised NotMappable in needed())
            assert d.thrust_scale_all is not None
            new["SIH_T_MAX"] = values["SIH_T_MAX"][0] * d.thrust_scale_all
            notes.append(f"PX4 SIH cannot weaken one motor: every motor's thrust x {d.thrust_scale_all:g} "
                         "(SIH_T_MAX; the yaw torque SIH_Q_MAX unchanged)")
    # A parameter already at the value wanted is not set (nor put back).
    changes = tuple(ParamChange(n, _f32(new[n]), values[n][0], values[n][1]) for n in names
                    if n in new and _f32(new[n]) != _f32(values[n][0]))
    return InjectionPlan(autopilot, d.describe(), changes, tuple(notes))


def preexisting(values: dict[str, tuple[float, int]]) -> list[str]:
    """The parameters among *values* that already disturb before the flight (not at their :data:`NEUTRAL`
    value), as "NAME is V (neutral N)"."""
    return [f"{n} is {v:g} (neutral {NEUTRAL[n]:g})" for n, (v, _) in values.items()
            if n in NEUTRAL and v != NEUTRAL[n]]
