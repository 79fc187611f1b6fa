"""``offboard hil judge FLIGHT.mcap SCENARIO``: judge a flight recorded elsewhere by a scenario's criteria.

The daemon's recording (``offboard run``, ``offboard hil run``, ``offboard demo``) holds what it knew in
flight: the vehicle's state as assembled (``/vehicle/state``), the law's outputs and the mission's
reference at every step (``/control/signals``), every frame in (``/mavlink/in``), the events (mode
changes, the mission runner's segment log, the law's stop reason, the hand-over) and the configuration.
:func:`read_flight` rebuilds from it the :class:`~offboard.daemon.outcome.DaemonResult` a live flight would
have returned, and :func:`judge_recording` measures it with the same code as a live URL flight
(:func:`offboard.hil.runner.flight_metrics_of`) and checks the scenario's criteria for the target kind
and the autopilot recorded. Not in a recording: the daemon's wall-clock times (latency, loop jitter) —
those metrics are listed as unavailable. A recording of the bundled mock (its ``mock_config`` metadata)
also gives the true disturbance and the payload times, as a live mock flight has them.

The mission is the one the recording flew: its ``mission_json`` metadata, else ``--mission``, else the
scenario's when the recorded mission name is the scenario's; anything else is an error (the segment
windows and targets come from the mission).
"""

from __future__ import annotations

import base64
import dataclasses
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from offboard.conf import ConfigError, build
from offboard.daemon.config import DaemonSettings
from offboard.daemon.mission import Mission, load_mission, mission_from_json
from offboard.daemon.outcome import DaemonResult, FlightRecord, HandOver, LoopSummary, Stop, StopCause, parse_stop
from offboard.daemon.state import StateAssembler
from offboard.hil.scenario import find_scenarios, for_target, load_scenario, not_applicable
from offboard.mavlink.codec import MavCodec
from offboard.recording.reader import LogError, McapRecording
from offboard.recording.series import recording_series

_CONNECTED = re.compile(r"connected to system (\d+) \((\w+)\), mode (\S+)")
_MODE = re.compile(r"mode (\S+)( \(armed\))?$")
_HANDOVER = re.compile(r"hand-over to (\S+) (confirmed|NOT confirmed)")
_FALLBACK = re.compile(r"\S+ not confirmed; asking for \S+")
#: Wall-clock metrics: the recording keeps the vehicle's clock only.
WALL_CLOCK_METRICS: dict[str, str] = {
    k: "needs the daemon's wall-clock times, which a recording does not keep"
    for k in ("latency_p50_ms", "latency_p99_ms", "loop_jitter_ms")}


@dataclass
class RecordedFlight:
    """What :func:`read_flight` rebuilt from a recording."""

    result: DaemonResult
    mission_log: list[tuple[float, str]]
    settings: DaemonSettings
    metadata: dict[str, str]
    #: The bundled mock's configuration (JSON metadata of a mock flight), else None.
    mock_config: dict[str, Any] | None
    #: What the reader found damaged (a truncated file, a bad chunk): judged on what could be read.
    problems: list[str]


def fill_law_columns(series: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """*series* of a flight the autopilot's own position control flew (no ``/control/signals``) with the law's
    columns as NaN, as in its live record (in place; returned)."""
    if series and "u1_n" not in series:
        from offboard.daemon.output import LAW_COLUMNS

        n = len(series["t_s"])
        series.update({k: np.full(n, np.nan) for k in LAW_COLUMNS if k not in series})
    return series


def _series(path: Path) -> tuple[dict[str, np.ndarray], McapRecording]:
    """The recording's per-step series (:func:`offboard.recording.series.recording_series`) with the columns of
    the daemon's live record that the recording holds elsewhere: the mission's reference (``target_*``), and
    ``flying`` (the phase of the tick each step belongs to: the law also holds the point while a hand-over is
    negotiated, and those steps are not the flight's). A flight of the autopilot's own position control has
    its steps' references (``/control/reference``) and no law columns: those are NaN, as in its live record."""
    series, rec = recording_series(path)
    law = "u1_n" in series
    if not series or (not law and next(iter(rec.messages(("/control/reference",))), None) is None):
        raise LogError(f"{path}: no /control/signals nor /control/reference: nothing flew in this recording")
    if not law:
        fill_law_columns(series)
    cols: dict[str, list[float]] = {"target_x": [], "target_y": [], "target_z": [], "target_yaw": [], "flying": []}
    phase = ""
    for m in rec.messages(("/daemon/tick", "/control/signals" if law else "/control/reference")):
        if m.topic == "/daemon/tick":
            phase = str(m.data.get("phase", ""))
            continue
        r = (m.data.get("reference") or {})
        p = r.get("pos_enu_m") or {}
        for k, v in (("target_x", p.get("x")), ("target_y", p.get("y")), ("target_z", p.get("z")),
                     ("target_yaw", r.get("yaw_rad"))):
            cols[k].append(np.nan if v is None else float(v))
        cols["flying"].append(1.0 if phase == "flying" else 0.0)
    series.update({k: np.asarray(v, dtype=float) for k, v in cols.items()})
    return series, rec


def _final_vehicle_state(rec: McapRecording, kind: str, target: int | None) -> tuple[bool, bool]:
    """(landed, disarmed) as the daemon last heard them: the target autopilot's last EXTENDED_SYS_STATE and
    HEARTBEAT in ``/mavlink/in`` (the daemon's ``DaemonResult.landed`` / ``disarmed``)."""
    codec = MavCodec(255, 190)
    asm = StateAssembler(kind="ardupilot" if kind == "ardupilot" else "px4")
    asm.expected = (None, False)  # the end of a flight: the disarm the daemon was waiting for
    for m in rec.messages(("/mavlink/in",)):
        try:
            raw = base64.b64decode(m.data["data"], validate=True)
        except (ValueError, KeyError, TypeError):
            continue
        for msg in codec.decode(raw, bool(m.data.get("datagram", False))):
            if msg.get_type() not in ("HEARTBEAT", "EXTENDED_SYS_STATE") or msg.get_srcComponent() != 1:
                continue
            if target is not None and msg.get_srcSystem() != target:
                continue
            if msg.get_type() == "HEARTBEAT" and msg.autopilot == 8:  # MAV_AUTOPILOT_INVALID: not an autopilot
                continue
            asm.update(msg, m.log_time_ns * 1e-9)
    return asm.landed, not asm.armed


def read_flight(path: str | Path) -> RecordedFlight:
    """Rebuild the daemon's result of the flight recorded in *path* (module docstring)."""
    from offboard.replay.mcap_replay import settings_from_recording

    p = Path(path)
    series, rec = _series(p)
    settings, _ = settings_from_recording(rec)
    meta = dict(rec.metadata.get("offboard", {}))
    events: list[tuple[float, str]] = []
    mission_log: list[tuple[float, str]] = []
    for m in rec.messages(("/events",)):
        t, text = float(m.data.get("t_s", 0.0)), str(m.data.get("text", ""))
        events.append((t, text))
        if m.data.get("kind") == "mission":
            mission_log.append((t, text))
    autopilot, target, modes = None, None, []
    reason, error, offboard_start = None, None, None
    stopped_at: float | None = None
    handover, fell_back = HandOver(), False
    for t, text in events:
        if (c := _CONNECTED.match(text)) and autopilot is None:
            target, autopilot, modes = int(c.group(1)), c.group(2), [c.group(3)]
        elif (md := _MODE.match(text)) and (not modes or modes[-1] != md.group(1)):
            modes.append(md.group(1))
        elif text.startswith("law stopped: ") and reason is None:
            reason, stopped_at = text[len("law stopped: "):], t
        elif h := _HANDOVER.fullmatch(text):
            handover = HandOver(h.group(1), h.group(2) == "confirmed", fell_back)
        elif _FALLBACK.fullmatch(text):
            fell_back = True
        elif text in ("landed and disarmed", "landing timed out"):
            handover = dataclasses.replace(handover, disarmed=text == "landed and disarmed")
        elif text.startswith("error: ") and error is None:
            error = text[len("error: "):]
        elif text == "offboard control started":
            offboard_start = t
    if autopilot is None:
        raise LogError(f"{p}: no 'connected to system' event: not a recording of a daemon flight")
    landed, disarmed = _final_vehicle_state(rec, autopilot, target)
    ticks = [m.data["t_s"] for m in rec.messages(("/daemon/tick",))
             if m.data.get("phase") == "flying" and isinstance(m.data.get("t_s"), int | float)]
    span = (ticks[-1] - ticks[0]) if len(ticks) > 1 else 0.0
    loop = LoopSummary(ticks=len(ticks), loop_rate_hz=(len(ticks) - 1) / span if span > 0 else None)
    # The law's stop; an error without one (it ended the flight before the law flew); else it never ended.
    stop_text = reason if reason is not None else error
    stop = parse_stop(stop_text) if stop_text is not None else Stop(StopCause.RECORDING_ENDED)
    result = DaemonResult(
        autopilot=autopilot, stop=stop, handover=handover, modes=modes, events=events,
        offboard_start_s=offboard_start, landed=landed, disarmed=disarmed, loop=loop,
        record=FlightRecord({k: list(v) for k, v in series.items()}), stopped_at_s=stopped_at, target_system=target)
    mock_cfg = None
    if "mock_config" in meta:
        try:
            mock_cfg = json.loads(meta["mock_config"])
        except ValueError:
            mock_cfg = None
    return RecordedFlight(result, mission_log, settings, meta, mock_cfg, list(rec.problems))


def _mission(flight: RecordedFlight, scenario_mission: Mission, given: str | None,
             path: Path) -> tuple[Mission, list[str]]:
    """The mission the recording flew (module docstring) and notes on how it was found."""
    recorded = flight.metadata.get("mission")
    if given is not None:
        m = load_mission(given)
        return m, ([] if m.name == recorded else [f"mission {m.name!r} as given (--mission); the recording names "
                                                   f"{recorded!r}"])
    if "mission_json" in flight.metadata:
        try:
            return mission_from_json(flight.metadata["mission_json"], f"{path}: mission_json"), []
        except (ValueError, ConfigError) as exc:
            raise ConfigError(f"{path}: the recorded mission does not load: {exc}") from None
    if recorded == scenario_mission.name:
        return scenario_mission, []
    raise ConfigError(f"{path}: the recording flew mission {recorded!r}, the scenario flies "
                      f"{scenario_mission.name!r}, and the recording does not hold its mission: give the mission it "
                      "flew with --mission NAME|FILE")


def judge_recording(path: str | Path, scenario: str, kind: str | None = None,
                    mission: str | None = None) -> dict[str, Any]:
    """The result (as ``offboard hil run`` writes it per flight) of judging the recording *path* by *scenario*
    for target *kind* (default: ``mock`` for a recording of the bundled mock, the recording's ``target_kind``,
    else ``sitl``)."""
    from offboard.demo import true_disturbance
    from offboard.hil.runner import _plain, flight_metrics_of, inject_record_of, judge, not_judged

    p = Path(path)
    (sc_path,) = find_scenarios([scenario])
    sc0 = load_scenario(sc_path)
    flight = read_flight(p)
    is_mock = flight.mock_config is not None
    kind = kind or ("mock" if is_mock else flight.metadata.get("target_kind") or "sitl")
    autopilot = flight.result.autopilot
    target = flight.metadata.get("target") or flight.metadata.get("url") or ("mock" if is_mock else None)
    res: dict[str, Any] = {"scenario": sc0.name, "file": str(sc_path), "recording": str(p),
                           "recording_problems": flight.problems,
                           "controller": flight.settings.controller.variant, "personality": autopilot,
                           "autopilot": autopilot, "target": target, "target_kind": kind, "flight_dir": str(p.parent)}
    reason = not_applicable(sc0, kind)
    if reason is not None:
        return {**res, "status": "not_applicable", "reason": reason, "checks": [], "failures": [], "metrics": {}}
    flown, notes = _mission(flight, sc0.mission, mission, p)
    if flown != sc0.mission:
        notes.append(f"judged over the mission the recording flew ({flown.name!r}), not the scenario's "
                     f"({sc0.mission.name!r})")
    sc = for_target(dataclasses.replace(sc0, mission=flown), kind, autopilot)
    d_true, payload_times = None, None
    if is_mock:  # the mock's truth is in its recorded configuration
        from sitl_mock.disturbances import DisturbanceSpec

        cfg = flight.mock_config or {}
        try:
            models = build(list[DisturbanceSpec], cfg.get("disturbance") or [])
        except ConfigError as exc:
            raise ConfigError(f"{p}: the recorded mock configuration's disturbance does not load: {exc}") from None
        t = np.asarray(flight.result.record.rows["t_s"], dtype=float)
        d_true = true_disturbance(models, t)
        payload_times = [float(e["t_s"]) for e in cfg.get("payload") or []]
    m = flight_metrics_of(sc, flight.settings, flight.result, flight.mission_log, None, d_true, payload_times,
                          injection=inject_record_of(flight.result.events, sc))
    if is_mock:  # the mock boots with the flight: its clock at the last event is the flight's simulated time
        m["sim_time_s"] = max((t for t, _ in flight.result.events), default=None)
        m["unavailable"].pop("sim_time_s", None)
    m["unavailable"].update(WALL_CLOCK_METRICS)
    for key in WALL_CLOCK_METRICS:
        m[key] = None
    checks = judge(sc, m)
    failures = [c for c in checks if not c["passed"]]
    res.update(status="passed" if not failures else "failed", checks=checks, failures=failures, notes=notes,
               not_judged=not_judged(sc, m),
               judged_as={"target_kind": kind, "autopilot": autopilot, "settle_tol_m": sc.settle_tol_m,
                          "settle_why": sc.settle_why},
               metrics=_plain({k: v for k, v in m.items() if k != "events"}), events=m.get("events", []))
    return res
