"""Closed-loop fidelity of the mock: the daemon flies each real SITL recording's configuration and
mission against the mock, in lockstep, and named closed-loop observables are compared with the
recording's.

``offboard fidelity [--recordings DIR]`` prints the whole check: the mock's open-loop rows
(:func:`sitl_mock.fidelity.evaluate`, also ``sitl-mock fidelity``) and these closed-loop rows; it
exits 1 if a row fails. The closed-loop rows live here, not in :mod:`sitl_mock`, because they fly
the control law, which the mock never imports (tests/test_layering.py).

Per recording (``../shared/sitl/*.mcap``, README there), with the recorded law exactly
(:func:`offboard.replay.mcap_replay.settings_from_recording`: the configuration it flew, keys added
since taking the values that reproduce it) and the mission it flew, on the personality's default
mock (its SITL airframe, the fitted EKF-like estimate with seeds :data:`SEEDS`, calm air), both
sides measured by the harness's own metrics (:func:`offboard.hil.runner.hil_metrics`, the figures of
``offboard hil judge``):

``cl_hover_rms_mm``
    RMS of the estimated position minus the target over the last 10 s of the (first) hover hold;
``cl_hover_offset_mm``
    the norm of the mean of that error — the steady offset;
``cl_track_rms_mm``
    figure-eights: RMS error against the mission's reference from half a lap on;
``cl_rate_effort_rad_s``
    RMS of the body-rate setpoint norm over the mission (take-off done → last segment done);
``cl_rate_limit_pct``
    the share of the mission's ticks with a body-rate setpoint at the law's limit, %.

The mock's value is the mean over the seeds; the row passes when the real value lies within the
observable's tolerance of it (:data:`TOLERANCES`, why each: docs/mock-fidelity.md, "Closed loop").

**Disturbed the same way.** A recording of a flight disturbed through the simulator's own parameters
(``offboard hil run`` of a ``config/scenarios/disturbances`` scenario against a SITL: its ``inject`` events)
is flown on the mock with the same parameter sets, at the same moment of the mission, through the same
code path (PARAM_SET over MAVLink, :func:`offboard.hil.runner.fly_mock_scenario` with ``replay``), and the
responses are compared (:func:`offboard.metrics.disturbance_response_metrics`, the settle band of kind
``sitl``): ``cl_inject_peak_mm`` (the peak deviation), ``cl_inject_recovery_s`` (back into the band),
``cl_inject_steady_rms_mm`` and ``cl_inject_steady_offset_mm`` (the steady window). Their tolerances
(:data:`TOLERANCES`) are provisional until the first such real recordings: those of the hover rows, for the
same reasons (PX4 SIH's wandering estimate, ArduCopter's mm-level one).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from offboard.conf import to_plain
from offboard.daemon.mission import Figure8, Hover, Mission, load_mission, mission_from_json
from offboard.hil.inject import InjectRecord, recorded_injection
from offboard.hil.judge import RecordedFlight, read_flight
from offboard.hil.runner import _has_observer, _max_rates, hil_metrics, inject_record_of, inject_response
from offboard.hil.scenario import HilScenario, target_defaults
from offboard.metrics import SETTLE_TOL_M
from sitl_mock.fidelity import Table

#: Estimator seeds of the mock flights (the EKF-like estimate's error realisations).
SEEDS: tuple[int, ...] = (1, 2)
#: The missions of the recordings made before recordings held their mission (../shared/sitl/README.md).
RECORDED_MISSIONS: tuple[tuple[str, str], ...] = (("px4-sih-hover-2p5-30-", "hover-2p5-30"),
                                                   ("ardupilot-takeoff-hover-", "hover-3m"), ("-figure8-", "figure8"))


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """Within when |real − mock| ≤ max(rel · |real|, abs_), or, with *ratio* > 1, when real and mock are
    within a factor *ratio* of each other (1/ratio ≤ mock/real ≤ ratio) — per autopilot and observable."""

    rel: float = 0.0
    abs_: float = 0.0
    ratio: float = 0.0

    def within(self, real: float, mock: float) -> bool:
        if not math.isfinite(mock):
            return False
        if self.ratio > 1.0:
            return real > 0.0 and mock > 0.0 and 1.0 / self.ratio <= mock / real <= self.ratio
        return abs(mock - real) <= max(self.rel * abs(real), self.abs_)

    def text(self, unit: str) -> str:
        if self.ratio > 1.0:
            return f"×/÷ {self.ratio:g}"
        parts = [f"±{self.rel:.0%}"] if self.rel else []
        if self.abs_:
            parts.append(f"±{self.abs_:g} {unit}")
        return " or ".join(parts) if parts else "=="


#: (autopilot, observable) → tolerance; docs/mock-fidelity.md ("Closed loop") says why each.
TOLERANCES: dict[tuple[str, str], Tolerance] = {
    # PX4 SIH: one 10 s window of EKF2's 3-10 s wander; 6 mock seeds span a factor 2.4-2.6, three real
    # robust hovers 128-225 mm.
    ("px4", "cl_hover_rms_mm"): Tolerance(ratio=2.0),
    ("px4", "cl_hover_offset_mm"): Tolerance(ratio=2.0),
    ("px4", "cl_track_rms_mm"): Tolerance(ratio=2.0),
    ("px4", "cl_rate_effort_rad_s"): Tolerance(rel=0.25),
    ("px4", "cl_rate_limit_pct"): Tolerance(abs_=0.5),
    # ArduCopter: EKF3 is mm-level; the offset follows its velocity bias (window-to-window 10-24 %).
    ("ardupilot", "cl_hover_rms_mm"): Tolerance(rel=0.3, abs_=2.0),
    ("ardupilot", "cl_hover_offset_mm"): Tolerance(rel=0.3, abs_=2.0),
    ("ardupilot", "cl_track_rms_mm"): Tolerance(rel=0.3, abs_=2.0),
    ("ardupilot", "cl_rate_effort_rad_s"): Tolerance(rel=0.4, abs_=0.005),
    ("ardupilot", "cl_rate_limit_pct"): Tolerance(abs_=0.5),
    # Disturbed the same way (module docstring): provisional, as the hover rows; a recovery may be 0 (never
    # left the band), so it is compared by difference.
    ("px4", "cl_inject_peak_mm"): Tolerance(ratio=2.0),
    ("px4", "cl_inject_recovery_s"): Tolerance(rel=0.5, abs_=1.0),
    ("px4", "cl_inject_steady_rms_mm"): Tolerance(ratio=2.0),
    ("px4", "cl_inject_steady_offset_mm"): Tolerance(ratio=2.0),
    ("ardupilot", "cl_inject_peak_mm"): Tolerance(rel=0.3, abs_=5.0),
    ("ardupilot", "cl_inject_recovery_s"): Tolerance(rel=0.5, abs_=0.5),
    ("ardupilot", "cl_inject_steady_rms_mm"): Tolerance(rel=0.3, abs_=2.0),
    ("ardupilot", "cl_inject_steady_offset_mm"): Tolerance(rel=0.3, abs_=2.0),
}
#: Closed-loop rows outside their tolerance today, and why (docs/mock-fidelity.md, "Closed loop").
KNOWN_DEVIATIONS: dict[tuple[str, str], str] = {
    ("px4-sih-hover-2p5-30-pid", "cl_hover_rms_mm"):
        "the mock's EKF2 model lets the pid law wander 1.2-3.2x the real hover (6 seeds: 325-856 mm vs 268 mm): "
        "its slow velocity error (east 0.50 m/s, 10 s) outruns the pid position loop; the earlier model "
        "(0.40 m/s, 6 s) gave 250-451 mm but made the robust law chatter (effort 2.1-2.3 rad/s vs 1.28)",
    ("px4-sih-hover-2p5-30-pid", "cl_hover_offset_mm"): "the same slow velocity error (6 seeds: 164-810 mm vs 148 mm)",
    ("px4-sih-figure8-robust", "cl_track_rms_mm"):
        "the same estimate model, in motion (2 seeds: 395-512 mm vs 217 mm)",
    ("ardupilot-figure8-robust", "cl_track_rms_mm"):
        "EKF3's error grows in motion (XKF1 - SIM2: 27-31 mm std in the figure-eight, 4-7 mm in hover); the "
        "mock's estimate error is the hover-fitted, motion-independent model (with an exact estimate the mock "
        "tracks to 1.3 mm)",
}
UNITS = {"cl_hover_rms_mm": "mm", "cl_hover_offset_mm": "mm", "cl_track_rms_mm": "mm",
         "cl_rate_effort_rad_s": "rad/s", "cl_rate_limit_pct": "%", "cl_inject_peak_mm": "mm",
         "cl_inject_recovery_s": "s", "cl_inject_steady_rms_mm": "mm", "cl_inject_steady_offset_mm": "mm"}
#: The disturbance observables: name → (the ``inject_*`` metric, scale).
INJECT_OBSERVABLES = {"cl_inject_peak_mm": ("inject_peak_error_m", 1e3),
                      "cl_inject_recovery_s": ("inject_recovery_time_s", 1.0),
                      "cl_inject_steady_rms_mm": ("inject_steady_rms_m", 1e3),
                      "cl_inject_steady_offset_mm": ("inject_steady_offset_m", 1e3)}


def recorded_mission(flight: RecordedFlight, path: Path) -> Mission:
    """The mission *path* flew: its ``mission_json`` metadata, else :data:`RECORDED_MISSIONS` by name."""
    if "mission_json" in flight.metadata:
        return mission_from_json(flight.metadata["mission_json"], f"{path}: mission_json")
    for pattern, name in RECORDED_MISSIONS:
        if pattern in path.name:
            return load_mission(name)
    raise ValueError(f"{path.name}: the recording does not hold its mission and none is known for it")


def observables(result: Any, mission: Mission, mission_log: list[tuple[float, str]], settings: Any,
                disturbed: tuple[HilScenario, InjectRecord | None] | None = None) -> dict[str, float]:
    """The closed-loop observables (module docstring) of one flight, recorded or flown; with *disturbed*
    (the scenario of the injection, its record) also those of the disturbance's response."""
    sc = disturbed[0] if disturbed is not None else None
    tol = sc.settle_tol_m if sc is not None else SETTLE_TOL_M
    m = hil_metrics({}, result, mission, mission_log, _max_rates(settings), _has_observer(settings), [], tol)
    out = {"cl_rate_effort_rad_s": m["mission_rate_effort_rms_rad_s"],
           "cl_rate_limit_pct": 100.0 * m["mission_rate_saturation_fraction"]}
    segments = m["segments"]
    if any(isinstance(s, Figure8) for s in mission.segments):
        track = next(s for s in segments if s.get("kind") == "figure8" and s.get("flown"))
        out["cl_track_rms_mm"] = 1e3 * track["rms_tracking_error_steady_m"]
    else:
        hover = next(s for s, seg in zip(segments, mission.segments) if isinstance(seg, Hover) and s.get("flown"))
        out["cl_hover_rms_mm"] = 1e3 * hover["rms_position_error_m"]
        out["cl_hover_offset_mm"] = 1e3 * hover["mean_offset_m"]
    if disturbed is not None:
        series = {k: np.asarray(v, dtype=float) for k, v in result.record.rows.items()}
        r = inject_response(m, series, disturbed[0], disturbed[1], _max_rates(settings))
        for name, (key, scale) in INJECT_OBSERVABLES.items():
            out[name] = None if r[key] is None else scale * r[key]
    return {k: float(v) if v is not None else math.nan for k, v in out.items()}


def disturbed_scenario(flight: RecordedFlight, mission: Mission, path: Path) -> tuple[HilScenario, list] | None:
    """For a recording of a disturbed flight: the scenario to fly its disturbance with (the recorded moment
    and windows, the settle band of kind ``sitl``) and its recorded parameter sets; None otherwise."""
    found = recorded_injection(flight.result.events)
    if found is None:
        return None
    spec, sets = found
    tol, why = target_defaults()["sitl"][flight.result.autopilot]
    return HilScenario(name=f"fidelity {path.stem}", path=str(path), mission=mission, mission_ref="recorded",
                       inject=spec, target_kind="sitl", autopilot=flight.result.autopilot, settle_tol_m=tol,
                       settle_why=why), sets


async def fly_disturbed(flight: RecordedFlight, sc: HilScenario, sets: list, seed: int) -> dict[str, float]:
    """Fly *flight*'s law, mission and recorded disturbance (*sets*) against the personality's default mock."""
    import tempfile

    from offboard.hil.runner import Job, fly_mock_scenario

    with tempfile.TemporaryDirectory(prefix="offboard-fidelity-") as tmp:
        job = Job(sc.path, None, None, tmp, figures=False, target_kind="sitl",
                  mock_overrides={"estimator": {"seed": seed}, "disturbance": [], "wind_ned_m_s": [0, 0, 0]},
                  offboard_overrides=to_plain(flight.settings), overrides_source="the recording's configuration")
        run, injector = await fly_mock_scenario(sc, job, flight.result.autopilot, replay=sets)
    if not run.result.ok:
        return dict.fromkeys(UNITS, math.nan)
    return observables(run.result, sc.mission, run.mission_log, run.settings,
                       (sc, injector.record if injector is not None else None))


async def fly_recorded(flight: RecordedFlight, mission: Mission, seed: int) -> dict[str, float]:
    """Fly *flight*'s law and *mission* against the personality's default mock (estimator seed *seed*)."""
    from offboard.demo import fly_mock

    run = await fly_mock(flight.result.autopilot, mission,
                         mock_overrides=[({"estimator": {"seed": seed}, "disturbance": [], "wind_ned_m_s": [0, 0, 0]},
                                          "offboard fidelity")],
                         offboard_overrides=[(to_plain(flight.settings), "the recording's configuration")],
                         name="fidelity", command="offboard fidelity")
    if not run.result.ok:
        return dict.fromkeys(UNITS, math.nan)
    return observables(run.result, mission, run.mission_log, run.settings)


def closed_loop_rows(recordings: str | Path, table: Table, notes: list[str] | None = None,
                     seeds: Sequence[int] = SEEDS) -> Table:
    """Add the closed-loop rows of every daemon recording in *recordings* to *table* (module docstring)."""
    notes = notes if notes is not None else []
    for path in sorted(Path(recordings).glob("*.mcap")):
        if not path.name.startswith(("px4-", "ardupilot-")):
            continue
        flight = read_flight(path)
        mission = recorded_mission(flight, path)
        disturbed = disturbed_scenario(flight, mission, path)
        if disturbed is None:
            real = observables(flight.result, mission, flight.mission_log, flight.settings)
            flown = [asyncio.run(fly_recorded(flight, mission, s)) for s in seeds]
        else:
            sc, sets = disturbed
            real = observables(flight.result, mission, flight.mission_log, flight.settings,
                               (sc, inject_record_of(flight.result.events, sc)))
            flown = [asyncio.run(fly_disturbed(flight, sc, sets, s)) for s in seeds]
            notes.append(f"{path.stem}: disturbed as recorded ({', '.join(f'{n} {v:g}' for n, v in sets)}), "
                         "on the mock through the same PARAM_SETs")
        autopilot = flight.result.autopilot
        for key, value in real.items():
            values = np.array([f.get(key, math.nan) for f in flown])
            mock = float(np.mean(values))
            tol = TOLERANCES[(autopilot, key)]
            spread = f" ({', '.join(f'{v:.3g}' for v in values)})" if len(values) > 1 else ""
            table.add(path.stem, key, value, f"{mock:.4g}{spread}", tol.text(UNITS[key]), tol.within(value, mock),
                      known_deviations=KNOWN_DEVIATIONS)
        notes.append(f"{path.stem}: closed loop, mission {mission.name}, law {flight.settings.controller.variant}, "
                     f"mock seeds {list(seeds)}")
    return table
