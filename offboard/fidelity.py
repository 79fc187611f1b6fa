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
from offboard.hil.judge import RecordedFlight, read_flight
from offboard.hil.runner import _has_observer, _max_rates, hil_metrics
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
         "cl_rate_effort_rad_s": "rad/s", "cl_rate_limit_pct": "%"}


def recorded_mission(flight: RecordedFlight, path: Path) -> Mission:
    """The mission *path* flew: its ``mission_json`` metadata, else :data:`RECORDED_MISSIONS` by name."""
    if "mission_json" in flight.metadata:
        return mission_from_json(flight.metadata["mission_json"], f"{path}: mission_json")
    for pattern, name in RECORDED_MISSIONS:
        if pattern in path.name:
            return load_mission(name)
    raise ValueError(f"{path.name}: the recording does not hold its mission and none is known for it")


def observables(result: Any, mission: Mission, mission_log: list[tuple[float, str]], settings: Any
                ) -> dict[str, float]:
    """The closed-loop observables (module docstring) of one flight, recorded or flown."""
    m = hil_metrics({}, result, mission, mission_log, _max_rates(settings), _has_observer(settings), [])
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
    return {k: float(v) if v is not None else math.nan for k, v in out.items()}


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
        real = observables(flight.result, mission, flight.mission_log, flight.settings)
        flown = [asyncio.run(fly_recorded(flight, mission, s)) for s in seeds]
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
