"""Run HIL scenarios: each scenario × controller is one flight, judged by the scenario's criteria.

Against the mock (``--target mock``, the default) every flight is :func:`offboard.demo.fly_mock` —
the daemon and the in-process mock in lockstep over loopback UDP on free ports, the code path of
``offboard demo``. Against a URL the daemon flies in real time (wall clock), and the first flight that
finds no autopilot within ``connect_timeout_s`` ends the whole run with :class:`TargetUnreachable`.

The criteria are those of the flight's target kind (``Job.target_kind``: mock, sitl, vehicle) and of the
autopilot it flew (the mock's personality, or the one detected behind the URL), resolved by
:func:`offboard.hil.scenario.for_target`. A scenario that is not applicable on the kind (it needs the
mock's injection) is not flown: its result has status ``not_applicable`` and the reason. A flight's
folder and result carry the autopilot actually flown (:func:`run_job` renames a URL flight's folder
once the autopilot is known).

Metrics come from what the daemon knows — its own commands (the law's outputs, sent as setpoints) and
the vehicle's reported state — by one code path for the mock, a URL and a recording
(:func:`flight_metrics_of`, also used by ``offboard hil judge``); those that need the mock's truth are
None on a URL target, with the reason under ``unavailable``.

``--jobs N`` runs flights in a process pool (spawned processes; each flight takes its own free ports).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import math
import re
import signal
import sys
import time
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from offboard.conf import ConfigError
from offboard.control.config import AUTOPILOT_VARIANT
from offboard.daemon.mission import Figure8, Hover, Mission, mission_to_json
from offboard.daemon.outcome import DaemonResult, StopCause
from offboard.hil.inject import STARTED, InjectError, InjectRecord, NotApplicable
from offboard.hil.scenario import (
    MOCK_ONLY_METRICS,
    MOCK_SETUP_KEYS,
    HilScenario,
    check_configuration,
    for_target,
    load_scenario,
    not_applicable,
    offboard_layers,
    with_criteria,
)
from offboard.metrics import (
    DISTURBANCE_RESPONSE_KEYS,
    EVENT_RESPONSE_KEYS,
    SETTLE_TOL_M,
    disturbance_estimate_metrics,
    disturbance_response_metrics,
    effort_metrics,
    event_response_metrics,
    hover_segment_metrics,
    mode_metrics,
    tracking_segment_metrics,
)


class TargetUnreachable(RuntimeError):
    """The target URL did not answer (no autopilot HEARTBEAT, or the link could not be opened)."""


@dataclass(frozen=True)
class Job:
    scenario_path: str
    controller: str | None  #: variant name, None: the scenario's own
    personality: str | None  #: None: the scenario's own
    out_dir: str  #: this flight's folder
    figures: bool = True
    target: str = "mock"
    #: The target kind whose criteria judge the flight (offboard.hil.scenario.TARGET_KINDS).
    target_kind: str = "mock"
    connect_timeout_s: float = 10.0
    #: Wall-clock limit of one flight (a flight that never ends is an error, not a hang).
    timeout_s: float = 300.0
    #: Mock: at this simulated time the daemon is asked to stop (as on SIGINT: hand-over to hold), so a
    #: flight that cannot finish its mission (e.g. never completes its take-off) ends as a failure.
    max_sim_time_s: float = 300.0
    #: Record the flight to ``flight.mcap`` in the flight's folder (``offboard/recording``).
    record: bool = False
    #: Write ``series.npz`` (the daemon's per-step series) in the flight's folder.
    save_series: bool = True
    #: Extra layers on top of the scenario's ``mock`` / ``offboard`` sections (a campaign run's sampled
    #: parameters), applied after ``--controller``; *overrides_source* names them in errors.
    mock_overrides: dict[str, Any] | None = None
    offboard_overrides: dict[str, Any] | None = None
    overrides_source: str = "overrides"
    #: Criteria replacing / adding to the scenario's (``METRIC: {max: …, why: …}``), and metrics whose
    #: criterion is dropped; errors name *criteria_source* (the campaign spec).
    criteria_overrides: dict[str, Any] | None = None
    drop_criteria: tuple[str, ...] = ()
    criteria_source: str = "overrides"
    #: Where a URL target's injection journal lives (None: offboard.hil.inject.default_journal_dir()).
    inject_journal_dir: str | None = None


_SEG = re.compile(r"segment (\d+) (?:\((\w+)\) )?(started|reached|done)")


def segment_times(log: list[tuple[float, str]],
                  t_last_s: float) -> list[tuple[int, float, float, float | None, bool]]:
    """(index, start, end, reached, completed) of every segment the mission runner started."""
    seen: dict[str, dict[int, float]] = {"started": {}, "reached": {}, "done": {}}
    for t, text in log:
        m = _SEG.match(text)
        if m:
            seen[m.group(3)].setdefault(int(m.group(1)), t)
    ends = seen["done"]
    return [(i, t0, ends.get(i, t_last_s), seen["reached"].get(i), i in ends)
            for i, t0 in sorted(seen["started"].items())]


def _worst(values: list[Any], none_wins: bool = True) -> Any:
    if not values:
        return None
    if none_wins and any(v is None for v in values):
        return None
    vals = [v for v in values if v is not None]
    return max(vals) if vals else None


#: Segment kinds judged by the tracking metrics (the figure-eight and every planned trajectory).
TRACKED_KINDS = ("figure8", "goto", "circle", "waypoints", "trajectory")


def hil_metrics(base: dict[str, Any], result: DaemonResult, mission: Mission, mission_log: list[tuple[float, str]],
                max_rates: tuple[float, float, float], has_observer: bool, failsafes: list[str],
                settle_tol_m: float = SETTLE_TOL_M) -> dict[str, Any]:
    """The demo's metrics (*base*) plus per-segment, effort, estimate, loop and mode metrics; hover points count
    as settled within *settle_tol_m*."""
    m = dict(base)
    series = {k: np.asarray(v, dtype=float) for k, v in result.record.rows.items()}
    m.update(mode_metrics(result.modes, result.events, failsafes))
    m["loop_jitter_ms"] = result.loop.jitter_ms
    m["mission_complete"] = result.stop.cause is StopCause.MISSION_COMPLETE and result.handover.confirmed
    segments: list[dict[str, Any]] = []
    mission_window: tuple[float, float] | None = None
    if series and "flying" in series and (series["flying"] > 0.5).any():
        t_last = float(series["t_s"][series["flying"] > 0.5][-1])
        times = {i: (t0, t1, reached, done) for i, t0, t1, reached, done in segment_times(mission_log, t_last)}
        for i, seg in enumerate(mission.segments):
            if i not in times:
                segments.append({"kind": seg.kind, "flown": False, "completed": False})
                continue
            t0, t1, reached, done = times[i]
            if isinstance(seg, Hover):
                sm = hover_segment_metrics(series, seg.target_enu_m, seg.yaw_rad, t0, t1, reached, settle_tol_m)
            elif isinstance(seg, Figure8):
                sm = tracking_segment_metrics(series, t0, t1, steady_after_s=seg.period_s / 2)  # half a lap
                sm["kind"] = seg.kind
            else:  # a planned trajectory starts at rest where the last one ended: no entry transient
                sm = tracking_segment_metrics(series, t0, t1)
                sm["kind"] = seg.kind
            sm["completed"] = done
            e = effort_metrics(series, max_rates, (t0, t1))
            sm["rate_effort_rms_rad_s"] = e.get("rate_effort_rms_rad_s")
            sm["rate_saturation_fraction"] = e.get("rate_saturation_fraction")
            segments.append(sm)
        if times:
            mission_window = (min(v[0] for v in times.values()), max(v[1] for v in times.values()))
        m.update(effort_metrics(series, max_rates))
        t_law = result.law_start_s
        if has_observer and all(f"d_{c}" in series for c in "xyz") and t_law is not None:
            m.update(disturbance_estimate_metrics(series, {c: series[f"d_{c}"] for c in "xyz"}, t_law))
        else:
            m.update({"disturbance_estimate_rms_error": None, "disturbance_estimate_max_error": None})
    # Over the mission (take-off done → last segment done): the SITL README's "rate effort".
    me = effort_metrics(series, max_rates, mission_window) if mission_window is not None else {}
    m["mission_rate_effort_rms_rad_s"] = me.get("rate_effort_rms_rad_s")
    m["mission_rate_saturation_fraction"] = me.get("rate_saturation_fraction")
    m["segments"] = segments
    m["segments_completed"] = sum(1 for s in segments if s.get("completed"))
    hovers = [s for s in segments if s.get("kind") == "hover" and s.get("flown")]
    tracks = [s for s in segments if s.get("kind") in TRACKED_KINDS and s.get("flown")]
    m["settle_tol_m"] = settle_tol_m
    m["hover_rms_error_worst_m"] = _worst([s["rms_position_error_m"] for s in hovers])
    m["hover_settle_worst_s"] = _worst([s["settle_time_s"] for s in hovers])
    m["hover_offset_worst_m"] = _worst([s["mean_offset_m"] for s in hovers])
    m["hover_rms_about_mean_worst_m"] = _worst([s["rms_about_mean_m"] for s in hovers])
    m["overshoot_worst_m"] = _worst([s["overshoot_m"] for s in hovers], none_wins=False)
    m["overshoot_worst_pct"] = _worst([s["overshoot_pct"] for s in hovers], none_wins=False)
    m["tracking_rms_error_m"] = _worst([s["rms_tracking_error_m"] for s in tracks])
    m["tracking_max_error_m"] = _worst([s["max_tracking_error_m"] for s in tracks])
    m["tracking_max_speed_m_s"] = _worst([s["max_speed_m_s"] for s in tracks])
    m["tracking_rms_error_steady_m"] = _worst([s["rms_tracking_error_steady_m"] for s in tracks])
    m["tracking_max_error_steady_m"] = _worst([s["max_tracking_error_steady_m"] for s in tracks])
    return m


def _has_observer(settings: Any) -> bool:
    c = settings.controller
    return c.variant not in ("pid", AUTOPILOT_VARIANT) and bool(c.ndo_enabled)


def _max_rates(settings: Any) -> tuple[float, float, float]:
    lim = settings.controller.limits
    return (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)


def _sent_rates(settings: Any) -> tuple[float, float, float] | None:
    """The body-rate limits of the setpoints the flight sent (their effort and saturation), None when it sent
    none (the autopilot's own position control)."""
    return None if settings.controller.variant == AUTOPILOT_VARIANT else _max_rates(settings)


_NO_LAW = ("the autopilot's own position control flew: the daemon sent position targets, no thrust, body rates or "
           "observer of a law of this project")
#: What only a law of this project has (its thrust and body-rate commands, commanded tilt, observer), for a flight
#: of the autopilot's own position control (controller variant ``autopilot``): None, with this reason, and a
#: criterion on it is not judged (:func:`not_judged`). The position metrics (hover, tracking, peak deviation …) are
#: the same for every controller.
LAW_ONLY_METRICS: dict[str, str] = dict.fromkeys(
    ("u1_mean_last_period_n", "u1_min_n", "u1_max_n", "thrust_norm_min", "thrust_norm_max", "max_commanded_tilt_rad",
     "ndo_max_abs_error_after_5s", "delta_hat_final", "thrust_saturation_time_s", "tilt_saturation_time_s",
     "rate_saturation_time_s", "rate_saturation_fraction", "thrust_effort_rms", "rate_effort_rms_rad_s",
     "mission_rate_effort_rms_rad_s", "mission_rate_saturation_fraction", "disturbance_estimate_rms_error",
     "disturbance_estimate_max_error", "inject_rate_effort_rms_rad_s", "inject_rate_saturation_fraction"), _NO_LAW)
#: Of :data:`LAW_ONLY_METRICS`, those a segment has (``segments.N.KEY``).
LAW_ONLY_SEGMENT_METRICS = ("rate_effort_rms_rad_s", "rate_saturation_fraction")


def law_only_unavailable(m: dict[str, Any], variant: str) -> dict[str, str]:
    """For a flight of the autopilot's own position control (*variant* ``autopilot``): the metrics only a law
    has set to None in *m* (its segments' too) — NaN columns would otherwise read as "no saturation" —; returns
    them with their reason (``unavailable``). Nothing for a law."""
    if variant != AUTOPILOT_VARIANT:
        return {}
    for key in LAW_ONLY_METRICS:
        m[key] = None
    for seg in m.get("segments", []):
        for key in LAW_ONLY_SEGMENT_METRICS:
            if key in seg:
                seg[key] = None
    return dict(LAW_ONLY_METRICS)


def _not_judged_reason(metric: str, metrics: dict[str, Any]) -> str | None:
    if metrics.get("variant") != AUTOPILOT_VARIANT:
        return None
    parts = metric.split(".")
    key = parts[2] if parts[0] == "segments" and len(parts) == 3 else metric
    return LAW_ONLY_METRICS.get(key) if parts[0] != "segments" or key in LAW_ONLY_SEGMENT_METRICS else None


def _offboard_layers(sc: HilScenario, job: Job) -> list[tuple[dict[str, Any], str]]:
    layers = offboard_layers(sc, job.controller)
    if job.offboard_overrides:
        layers.append((job.offboard_overrides, job.overrides_source))
    return layers


#: Wall-clock limit of the parameter probe and of the restore after a flight, on the mock, s.
MOCK_LINK_TIMEOUT_S = 10.0


async def _prepare_mock(personality: str, mock_layers: list[tuple[dict[str, Any], str]], spec: Any,
                        journal: Any, replay: list[tuple[str, float]] | None = None) -> Any:
    """:func:`offboard.hil.inject.prepare` against a mock configured as the flight's (its own instance,
    free-running on a free port): the flight's mock is then asked exactly what a SITL would be."""
    from offboard.hil.inject import prepare
    from sitl_mock.config import load_mock_config
    from sitl_mock.testing import free_port
    from sitl_mock.vehicle import MockVehicle

    port = free_port()
    own = {"link": {"udp_listen": f"127.0.0.1:{port}", "udp_send": None, "tcp": None},
           "time": {"lockstep": False, "hold_until_first_grant": False, "speedup": 50.0}}
    cfg = load_mock_config(personality, overrides=[*mock_layers, (own, "offboard hil run: the parameter probe")])
    async with MockVehicle(cfg):
        return await prepare(f"udpout:127.0.0.1:{port}", spec, journal, MOCK_LINK_TIMEOUT_S, replay=replay)


async def fly_mock_scenario(sc: HilScenario, job: Job, personality: str,
                            watch: Callable[[Any, Any, Any], Any] | None = None,
                            replay: list[tuple[str, float]] | None = None) -> tuple[Any, Any]:
    """The daemon flies *sc* against the in-process mock in lockstep (:func:`offboard.demo.fly_mock`), with
    the scenario's disturbance injected over MAVLink beside it and put back after it: (the DemoRun, the
    :class:`~offboard.hil.inject.Injector` or None). :class:`~offboard.hil.inject.NotApplicable` when the
    disturbance cannot be made on this mock. *watch*(daemon, mock, injector), if given, runs beside the
    flight too (tests: interrupt it at the injection); *replay*: set exactly these (name, value) instead of
    the scenario's mapping (another flight's recorded sets: ``offboard fidelity``)."""
    from offboard.demo import fly_mock
    from offboard.hil.inject import Injector, Journal, restore_after

    async def limit_sim_time(daemon: Any, mock: Any, port: int | None) -> None:
        await mock.clock.sleep_until(job.max_sim_time_s)
        daemon.event(f"hil: simulated-time limit {job.max_sim_time_s:g} s reached; stopping")
        daemon.stop_request.set()

    mock = sc.mock
    if job.target_kind != "mock":
        # A rehearsal for a real target: the mock flies the personality's own SITL-like airframe and
        # estimate, not the one the scenario picks for its mock kind (those keys inject nothing).
        mock = {k: v for k, v in mock.items() if k not in MOCK_SETUP_KEYS}
    mock_layers = [(mock, sc.path)]
    if job.mock_overrides:
        mock_layers.append((job.mock_overrides, job.overrides_source))
    injector: Injector | None = None
    journal = Journal(Path(job.out_dir) / "inject-journal.json", "mock")
    if sc.inject is not None:
        injector = Injector(sc.inject, await _prepare_mock(personality, mock_layers, sc.inject, journal, replay),
                            journal)

    async def during(daemon: Any, mock: Any, port: int | None) -> None:
        await asyncio.gather(limit_sim_time(daemon, mock, port), *([injector.run(daemon)] if injector else []),
                             *([watch(daemon, mock, injector)] if watch is not None else []))

    async def after(daemon: Any, mock: Any, port: int | None) -> None:
        await restore_after(injector, journal, f"udpout:127.0.0.1:{port}", MOCK_LINK_TIMEOUT_S)

    run = await fly_mock(personality, sc.mission, mock_overrides=mock_layers,
                         offboard_overrides=_offboard_layers(sc, job), name=sc.name,
                         during=during, command="offboard hil run",
                         record=Path(job.out_dir) / "flight.mcap" if job.record else None,
                         # a disturbed flight's parameters are put back over a fresh connection to the mock,
                         # as to a SITL: that needs the mock's UDP port
                         link="udp" if injector is not None else None,
                         after=after if injector is not None else None)
    return run, injector


async def _fly_mock(sc: HilScenario, job: Job, personality: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One flight against the in-process mock in lockstep (:func:`fly_mock_scenario`) and its metrics; *sc*
    resolved for the job's kind and *personality*."""
    from offboard.demo import first_hover_metrics

    run, injector = await fly_mock_scenario(sc, job, personality)
    failsafes = [f"{e.t_s:.3f} {e.detail}" for e in run.mock.events_of("failsafe")]
    series = {k: np.asarray(v, dtype=float) for k, v in run.result.record.rows.items()}
    base = dict(run.metrics)
    d_true = {c: series[f"d_{c}"] for c in "xyz"} if all(f"d_{c}" in series for c in "xyz") else None
    base.update(first_hover_metrics(series, sc.mission, run.result.offboard_start_s, run.settings, d_true,
                                    sc.settle_tol_m, observer_start_s=run.result.law_start_s))
    m = hil_metrics(base, run.result, sc.mission, run.mission_log, _max_rates(run.settings),
                    _has_observer(run.settings), failsafes, sc.settle_tol_m)
    m.update(payload_response(m, series, [e.t_s for e in run.mock.events_of("payload")]))
    m.update(inject_response(m, series, sc, injector.record if injector else None, _sent_rates(run.settings)))
    if injector is not None:
        m["injection"] = dataclasses.asdict(injector.record)
    m["autopilot"] = personality
    m["unavailable"] = law_only_unavailable(m, run.settings.controller.variant)
    return m, series


def payload_response(m: dict[str, Any], series: dict[str, np.ndarray], event_times_s: list[float]) -> dict[str, Any]:
    """The response to the first payload change in flight (:func:`offboard.metrics.event_response_metrics`
    over the rest of the mission segment it falls in; recovery = back within 2 cm for good); all None
    when there was none (metrics keep one set of keys)."""
    segs = [s for s in m.get("segments", []) if s.get("flown") and "t_start_s" in s]
    for t_e in event_times_s:
        seg = next((s for s in segs if s["t_start_s"] <= t_e <= s["t_end_s"]), None)
        if seg is not None and series:
            r = event_response_metrics(series, t_e, seg["t_end_s"], tol_m=0.02)
            return {"payload_" + k: v for k, v in r.items()}
    return {f"payload_{k}": None for k in EVENT_RESPONSE_KEYS}


def inject_response(m: dict[str, Any], series: dict[str, np.ndarray], sc: HilScenario, record: InjectRecord | None,
                    max_rates: tuple[float, float, float] | None) -> dict[str, Any]:
    """The ``inject_*`` metrics: whether the disturbance was confirmed and put back, whether the target was
    clean before it, and the response (:func:`offboard.metrics.disturbance_response_metrics` from the
    injection time to the end of its hold segment, recovery into the target kind's settle band); all None
    without an ``inject`` section (metrics keep one set of keys)."""
    out: dict[str, Any] = {"inject_t_s": None, "inject_confirmed": None, "inject_restored": None,
                           "inject_clean_start": None, **{f"inject_{k}": None for k in DISTURBANCE_RESPONSE_KEYS}}
    spec = sc.inject
    if spec is None or record is None:
        return out
    out.update(inject_t_s=record.t_inject_s, inject_confirmed=record.confirmed, inject_restored=record.restored,
               inject_clean_start=not record.preexisting)
    segs = m.get("segments", [])
    seg = segs[spec.at.segment] if spec.at.segment < len(segs) else {}
    if record.t_inject_s is not None and seg.get("flown") and series:
        r = disturbance_response_metrics(series, record.t_inject_s, seg["t_end_s"], sc.settle_tol_m,
                                         spec.peak_window_s, spec.steady_window_s, max_rates)
        out.update({f"inject_{k}": v for k, v in r.items()})
    return out


def inject_record_of(events: list[tuple[float, str]], sc: HilScenario) -> InjectRecord | None:
    """The injection of a recorded flight, from its ``inject`` events (``offboard hil judge``): the injection
    time, whether it was confirmed, put back in flight, and clean before; None without any."""
    texts = [(t, e) for t, e in events if e.startswith("inject: ")]
    if sc.inject is None or not texts:
        return None
    started = next((t for t, e in texts if e.startswith(STARTED)), None)
    back = next((t for t, e in texts if e.startswith("inject: every parameter back")), None)
    what = next((e[len(STARTED) + 2:] for _, e in texts if e.startswith(STARTED)), sc.inject.disturbance.kind)
    return InjectRecord(description=what, plan=[], notes=[],
                        preexisting=[e for _, e in texts if e.startswith("inject: before the flight")],
                        t_inject_s=started, confirmed=started is not None, restored=back is not None,
                        restored_how="in flight" if back is not None else None, t_restore_s=back,
                        log=[e for _, e in texts])


#: What a STATUSTEXT says when the autopilot takes a failsafe action (PX4: "Failsafe activated …",
#: ArduPilot: "Radio Failsafe", "GCS Failsafe", "EKF Failsafe" …); their "… cleared" / "… resolved"
#: counterparts are not failsafes.
_FAILSAFE_TEXT = re.compile(r"failsafe", re.IGNORECASE)
_FAILSAFE_CLEARED = re.compile(r"clear|resolved|\boff\b", re.IGNORECASE)


def statustext_failsafes(events: list[tuple[float, str]]) -> list[str]:
    """The failsafes a URL target announced (its STATUSTEXTs naming one), as "t text": what the daemon can
    know of them (the mock's own failsafe log is its truth)."""
    out = []
    for t, text in events:
        if text.startswith("STATUSTEXT "):
            body = text[len("STATUSTEXT "):]
            if _FAILSAFE_TEXT.search(body) and not _FAILSAFE_CLEARED.search(body):
                out.append(f"{t:.3f} {body}")
    return out


def flight_metrics_of(sc: HilScenario, settings: Any, result: DaemonResult, mission_log: list[tuple[float, str]],
                      wall_time_s: float | None, d_true: dict[str, np.ndarray] | None = None,
                      payload_times_s: list[float] | None = None,
                      injection: InjectRecord | None = None) -> dict[str, Any]:
    """The metrics of a flight the daemon flew against a URL target (or recorded: ``offboard hil judge``), from
    what it knows: its commands and the vehicle's reported state (*result*). *sc* is resolved for the flight's
    kind and autopilot (its settle band). The metrics that need the mock's truth (*d_true*, the disturbance
    injected; *payload_times_s*, the payload changes: known for a recording of the mock) are otherwise None
    and listed under ``unavailable`` with the reason. Failsafes are those the autopilot announced."""
    from offboard.demo import first_hover_metrics

    series = {k: np.asarray(v, dtype=float) for k, v in result.record.rows.items()}
    if d_true is not None:
        series.update({f"d_{c}": v for c, v in d_true.items()})
        result.record.rows.update({f"d_{c}": list(v) for c, v in d_true.items()})
    base: dict[str, Any] = {
        "scenario": sc.name, "personality": result.autopilot, "autopilot": result.autopilot,
        "variant": settings.controller.variant, "ok": result.ok, "reason": result.reason,
        # on a real link the wall clock paces the loop: its rate is the wall rate
        "loop_rate_hz": result.loop.loop_rate_hz, "loop_rate_wall_hz": result.loop.loop_rate_hz,
        "latency_p50_ms": result.loop.latency_p50_ms, "latency_p99_ms": result.loop.latency_p99_ms,
        "mode_changes": result.modes, "landed": result.landed, "disarmed": result.disarmed,
        "sim_time_s": None, "wall_time_s": wall_time_s,
        "events": [f"{t:.3f} {e}" for t, e in result.events]}
    base.update(first_hover_metrics(series, sc.mission, result.offboard_start_s, settings, d_true, sc.settle_tol_m,
                                    observer_start_s=result.law_start_s))
    m = hil_metrics(base, result, sc.mission, mission_log, _max_rates(settings), _has_observer(settings),
                    statustext_failsafes(result.events), sc.settle_tol_m)
    # A URL target's clock counts from its own boot, before this flight (flying_time_s is the flight's).
    unavailable: dict[str, str] = {"sim_time_s": "the target's clock runs from its own boot, not from this flight's "
                                                 "start (see flying_time_s)"}
    if payload_times_s is not None:
        m.update(payload_response(m, series, payload_times_s))
    m.update(inject_response(m, series, sc, injection, _sent_rates(settings)))
    if injection is not None:
        m["injection"] = dataclasses.asdict(injection)
    unavailable.update(law_only_unavailable(m, settings.controller.variant))
    for key, why in MOCK_ONLY_METRICS.items():
        if (key.startswith("payload_") and payload_times_s is None) or (not key.startswith("payload_")
                                                                         and d_true is None):
            m[key] = None
            unavailable[key] = why
    m["unavailable"] = unavailable
    return m


async def _fly_url(job: Job, sc: HilScenario) -> tuple[Any, DaemonResult, list[tuple[float, str]], float,
                                                      InjectRecord | None]:
    """One flight against the URL target in real time: (settings, result, mission log, wall time, the
    injection's record). A scenario with ``inject`` first asks the target for its parameters
    (:class:`~offboard.hil.inject.NotApplicable` when it has not got them) and puts back, before flying, what a
    previous run left changed; after the flight, however it ended, whatever is still changed."""
    from offboard.daemon.config import load_daemon_settings
    from offboard.daemon.daemon import OffboardDaemon
    from offboard.daemon.link import NoVehicle
    from offboard.hil.inject import Injector, Journal, journal_path_for, prepare, restore_after
    from offboard.mavlink.url import parse_url

    parse_url(job.target)
    injector: Injector | None = None
    journal: Journal | None = None
    if sc.inject is not None:
        jdir = Path(job.inject_journal_dir) if job.inject_journal_dir else None
        journal = Journal(journal_path_for(job.target, jdir), job.target)
        try:
            prepared = await prepare(job.target, sc.inject, journal, job.connect_timeout_s,
                                     note=lambda text: print(f"hil: {sc.name}: {text}", file=sys.stderr, flush=True))
        except (NoVehicle, ConnectionError, OSError) as exc:
            raise TargetUnreachable(f"{job.target}: {exc}") from None
        injector = Injector(sc.inject, prepared, journal)
    layers = [*_offboard_layers(sc, job),
              ({"daemon": {"connect_timeout_s": job.connect_timeout_s}}, "--connect-timeout")]
    settings = load_daemon_settings(overrides=layers)
    with contextlib.ExitStack() as stack:
        recorder = None
        if job.record:
            from offboard.conf import to_plain
            from offboard.recording.writer import Recorder

            recorder = stack.enter_context(Recorder(Path(job.out_dir) / "flight.mcap", config=to_plain(settings),
                                                    metadata={"command": "offboard hil run", "target": job.target,
                                                              "target_kind": job.target_kind,
                                                              "mission": sc.mission.name,
                                                              "mission_json": mission_to_json(sc.mission)}))
        daemon = OffboardDaemon(settings, sc.mission, job.target, lockstep=False, recorder=recorder)
        try:
            result, wall = await _fly_url_daemon(job, daemon, injector.run if injector is not None else None)
        finally:
            if injector is not None and journal is not None:
                await restore_after(injector, journal, job.target, job.connect_timeout_s)
        return settings, result, list(daemon.runner.log), wall, injector.record if injector else None


async def _fly_url_daemon(job: Job, daemon: Any,
                          beside: Callable[[Any], Any] | None = None) -> tuple[DaemonResult, float]:
    """Run *daemon*'s flight (and *beside*(daemon) next to it, cancelled when the flight ends); the daemon's
    task has ended, and its link closed, whenever this returns or raises."""
    from offboard.daemon.link import NoVehicle
    from offboard.daemon.runner import install_signal_handlers

    wall0 = time.monotonic()
    # Ctrl-C / SIGTERM during a real flight is offboard run's: the first hands the vehicle over (and the
    # injection is put back) and the run stops after this flight (run_jobs); a second one exits at once.
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    install_signal_handlers(daemon.stop_request)
    task = asyncio.get_running_loop().create_task(daemon.run())
    side = asyncio.get_running_loop().create_task(beside(daemon)) if beside is not None else None
    try:
        try:
            async with asyncio.timeout(job.connect_timeout_s + 5.0):  # opening the link must not hang either
                while daemon.phase == "connect" and not task.done():  # noqa: ASYNC110 - no event for the first heartbeat
                    await asyncio.sleep(0.05)
        except TimeoutError:
            raise TargetUnreachable(f"{job.target}: no answer within {job.connect_timeout_s:g} s") from None
        try:
            result = await task
        except (NoVehicle, ConnectionError, OSError) as exc:
            raise TargetUnreachable(f"{job.target}: {exc}") from None
    finally:
        for t in (side, task):
            if t is not None and not t.done():
                t.cancel()
            if t is not None:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await t
        loop = asyncio.get_running_loop()
        for sig, handler in previous.items():
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.remove_signal_handler(sig)
                signal.signal(sig, handler)
    return result, time.monotonic() - wall0


class FlightTimeout(RuntimeError):
    """A flight exceeded its wall-clock limit (``--timeout``)."""


async def _limited(coro: Any, timeout_s: float) -> Any:
    try:
        async with asyncio.timeout(timeout_s):
            return await coro
    except TimeoutError:
        raise FlightTimeout(f"the flight did not end within {timeout_s:g} s of wall time (--timeout)") from None


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def safe_name(text: str) -> str:
    """*text* as a file name: runs of anything but letters, digits, ``_.-`` become one ``-``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


def flight_folder_name(stem: str, controller: str | None, autopilot: str) -> str:
    """A flight's folder: ``SCENARIO--CONTROLLER--AUTOPILOT`` (the autopilot flown: the mock's personality, the
    one detected behind a URL, or the target kind until it is known)."""
    return safe_name(f"{stem}--{controller or 'default'}--{autopilot}")


def _relabel(out: Path, autopilot: str, res: dict[str, Any]) -> Path:
    """Move a URL flight's folder to the name of the autopilot detected (``…--TARGET_KIND`` → ``…--px4``)."""
    stem = Path(res["file"]).stem
    want = out.with_name(flight_folder_name(stem, res.get("controller"), autopilot))
    if want == out:
        return out
    want.mkdir(parents=True, exist_ok=True)
    for f in out.iterdir():
        f.replace(want / f.name)
    out.rmdir()
    res["flight_dir"] = str(want)
    return want


def run_job(job: Job) -> dict[str, Any]:
    """One flight (runs in a worker process with --jobs): fly, measure, judge, write its folder."""
    wall0 = time.monotonic()
    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res: dict[str, Any] = {"scenario": None, "file": job.scenario_path, "controller": job.controller,
                           "personality": job.personality, "autopilot": None, "target": job.target,
                           "target_kind": job.target_kind, "flight_dir": str(out)}

    def write(r: dict[str, Any]) -> dict[str, Any]:
        (Path(r["flight_dir"]) / "result.json").write_text(json.dumps(_plain(r), indent=2, default=str) + "\n")
        return r

    try:
        sc0 = load_scenario(job.scenario_path, validate=False)
        res["scenario"] = sc0.name
        reason = not_applicable(sc0, job.target_kind)
        if reason is not None:
            res.update(status="not_applicable", reason=reason, checks=[], failures=[], metrics={},
                       wall_time_s=time.monotonic() - wall0)
            if job.target == "mock":
                res.update(personality=job.personality or sc0.personality,
                           autopilot=job.personality or sc0.personality)
            return write(res)
        if job.target == "mock":
            personality = job.personality or sc0.personality
            sc = _judged(for_target(sc0, job.target_kind, personality), job)
            res.update(personality=personality, autopilot=personality)
            check_configuration(sc, personality, job.controller)
            metrics, series = asyncio.run(_limited(_fly_mock(sc, job, personality), job.timeout_s))
        else:
            settings, result, log, wall, injection = asyncio.run(_limited(_fly_url(job, sc0), job.timeout_s))
            res.update(personality=result.autopilot, autopilot=result.autopilot,
                       interrupted=result.stop.cause is StopCause.SIGNAL,
                       handover={"mode": result.handover.mode, "confirmed": result.handover.confirmed})
            out = _relabel(out, result.autopilot, res)
            sc = _judged(for_target(sc0, job.target_kind, result.autopilot), job)
            metrics = flight_metrics_of(sc, settings, result, log, wall, injection=injection)
            series = {k: np.asarray(v, dtype=float) for k, v in result.record.rows.items()}
    except NotApplicable as exc:  # the target has not got the parameters its disturbance needs
        res.update(status="not_applicable", reason=str(exc), checks=[], failures=[], metrics={},
                   wall_time_s=time.monotonic() - wall0)
        if exc.autopilot is not None:
            res.update(personality=exc.autopilot, autopilot=exc.autopilot)
            if job.target != "mock":
                _relabel(out, exc.autopilot, res)
        return write(res)
    except TargetUnreachable:
        raise
    except (ConfigError, ValueError, RuntimeError, OSError, InjectError) as exc:
        res.update(status="error", error=f"{type(exc).__name__}: {exc}", failures=[], checks=[], metrics={},
                   wall_time_s=time.monotonic() - wall0, traceback=traceback.format_exc(limit=6))
        return write(res)
    res["controller"] = job.controller or metrics.get("variant")
    res["judged_as"] = {"target_kind": sc.target_kind, "autopilot": sc.autopilot, "settle_tol_m": sc.settle_tol_m,
                        "settle_why": sc.settle_why}
    checks = judge(sc, metrics)
    failures = [c for c in checks if not c["passed"]]
    res.update(status="passed" if not failures else "failed", checks=checks, failures=failures,
               not_judged=not_judged(sc, metrics),
               metrics=_plain({k: v for k, v in metrics.items() if k != "events"}),
               events=metrics.get("events", []), wall_time_s=time.monotonic() - wall0)
    if job.record and (out / "flight.mcap").exists():
        res["recording"] = recording_check(out / "flight.mcap", sc.mission, res["metrics"].get("segments", []),
                                           sc.settle_tol_m)
    if series and job.save_series:
        np.savez_compressed(out / "series.npz", **series)
    if job.figures and series:
        from offboard.plots import plots_available, write_figures

        if plots_available():
            figs = write_figures(series, out, title=f"({sc.name}, {res['controller']})")
            res["figures"] = [str(p.relative_to(out)) for p in figs]
    return write(res)


def _judged(sc: HilScenario, job: Job) -> HilScenario:
    """*sc* (resolved for the flight's target) with a campaign's criteria changes on top."""
    if job.criteria_overrides or job.drop_criteria:
        return with_criteria(sc, job.criteria_overrides or {}, job.drop_criteria, job.criteria_source)
    return sc


def judge(sc: HilScenario, metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """Each criterion of *sc* checked against *metrics*: metric, criterion, why, passed, value, message — but those
    on a metric the flight's controller cannot have (:func:`not_judged`)."""
    checks = []
    for c in sc.criteria:
        if _not_judged_reason(c.metric, metrics) is not None:
            continue
        ok, value, msg = c.check(metrics)
        checks.append({"metric": c.metric, "criterion": c.describe(), "why": c.why, "passed": ok,
                       "value": _plain(value), "message": msg})
    return checks


def not_judged(sc: HilScenario, metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """The criteria of *sc* not judged for this flight: on a metric only a law of this project has, when the
    autopilot's own position control flew (:data:`LAW_ONLY_METRICS`): metric, criterion, why, reason."""
    out = []
    for c in sc.criteria:
        reason = _not_judged_reason(c.metric, metrics)
        if reason is not None:
            out.append({"metric": c.metric, "criterion": c.describe(), "why": c.why, "reason": reason})
    return out


def recording_check(path: Path, mission: Mission, segments: list[dict[str, Any]],
                    settle_tol_m: float = SETTLE_TOL_M) -> dict[str, Any]:
    """The hover metrics recomputed from the flight's MCAP (:func:`offboard.recording.series.recording_series`)
    over the same segment windows as the live ones — a recording that does not hold the flight shows here."""
    from offboard.recording.series import recording_series

    try:
        series, _rec = recording_series(path)
    except (ValueError, OSError) as exc:
        return {"file": path.name, "error": f"{type(exc).__name__}: {exc}"}
    from offboard.hil.judge import fill_law_columns

    fill_law_columns(series)  # a flight of the autopilot's own position control: its law columns are NaN
    out: list[dict[str, Any] | None] = []
    for seg, live in zip(mission.segments, segments):
        if not series or not isinstance(seg, Hover) or not live.get("flown"):
            out.append(None)
            continue
        sm = hover_segment_metrics(series, seg.target_enu_m, seg.yaw_rad, live["t_start_s"], live["t_end_s"],
                                   live["hold_window_s"][0], settle_tol_m)
        out.append(_plain({k: sm.get(k) for k in ("settle_time_s", "rms_position_error_m",
                                                  "max_position_error_last_10s_m", "final_position_error_m")}))
    return {"file": path.name, "rows": len(series.get("t_s", ())), "segments": out}


def run_jobs(jobs: list[Job], n_jobs: int = 1,
             progress: Callable[[int, int, dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run *jobs* (in a process pool if *n_jobs* > 1); results in the order of *jobs*."""
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    done = 0
    if n_jobs <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            results[i] = run_job(job)
            done += 1
            if progress:
                progress(done, len(jobs), results[i])  # type: ignore[arg-type]
            if results[i].get("interrupted"):  # type: ignore[union-attr]
                break  # Ctrl-C during a real flight: handed over; the rest is not flown
    else:
        with ProcessPoolExecutor(max_workers=n_jobs, mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
            try:
                for fut in as_completed(futures):
                    i = futures[fut]
                    results[i] = fut.result()
                    done += 1
                    if progress:
                        progress(done, len(jobs), results[i])  # type: ignore[arg-type]
            except BaseException:
                for f in futures:
                    f.cancel()
                _stop_workers(pool)
                raise
    return [r for r in results if r is not None]


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (Ctrl-C reaches them too, through the process group, but a
    SIGTERM to this process alone does not): no flight keeps running after the run was stopped.
    ``ProcessPoolExecutor`` has no public call for this before Python 3.14 (``terminate_workers``)."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
