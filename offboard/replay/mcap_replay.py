"""Exact replay of this project's own recordings: recorded telemetry → the law → setpoints.

**Contract with the daemon** (what a recording must hold for the replay to be exact):

* ``config.json`` attachment: ``offboard.conf.to_plain(DaemonSettings)`` of the flight; MCAP
  metadata ``offboard`` may carry ``autopilot`` (px4 / ardupilot) and ``target_system``.
* ``/mavlink/in``: every received chunk, in arrival order, with its receive time (``t_rx_s``) and
  ``datagram`` flag; one marked ``ignored`` was not decoded by the daemon and is skipped. Replayed
  through one :class:`~offboard.mavlink.codec.MavCodec` (the parser keeps partial frames across
  stream chunks exactly as the daemon's did).
* Each decoded message goes to :meth:`StateAssembler.update(msg, t_rx_s)` if it comes from the
  target's autopilot (its system, component 1) — as the daemon's source filter
  (``MavCodec.accept_sources``) and ``VehicleLink.from_target``: before the target is known every
  message is used; the target is ``target_system`` from the metadata or from a tick if recorded,
  else the first autopilot HEARTBEAT (component 1, autopilot ≠ INVALID, type ≠ GCS).
* ``/daemon/tick`` per control tick ``{t_s, state_time_s, phase, reset?, step?, target_system?}``,
  then, **if the law was stepped on that tick**, its ``/control/signals`` (which holds the
  ``reference`` passed to ``step``), then the ``/setpoint`` sent. No ``/mavlink/in`` is recorded
  between a tick and its control signals (the daemon's tick is synchronous). At each tick the
  assembler's ``tick()`` comes first, as in the daemon (a new time base must last so many ticks,
  ``loop_rate_hz`` = ``daemon.rate_hz``). A tick is stepped when
  its ``/control/signals`` follows it (or, if the tick says ``step``, as it says); the step is
  ``controller.step`` with :func:`offboard.daemon.lawstep.law_inputs` of the assembler as it was
  at the tick (the same function the daemon uses). The controller is
  ``make_controller(settings.controller, output="rates")``, reset at the first ``flying`` tick and
  at every tick with ``reset: true``.

The replayed step goes through :func:`~offboard.daemon.setpoint.rate_setpoint` and is compared with
the next recorded ``/setpoint``: with the recorded configuration every difference is exactly 0.0
(the inputs are the same bytes and the same floats — JSON round-trips Python floats exactly).
``--config`` / ``--set`` are layered **on top of the recorded resolved configuration** (so
``--set controller.variant=...`` switches the law but not the preset values of the new variant).

OUT gets the replayed ``/vehicle/state``, ``/control/signals``, ``/setpoint``, the recorded ones
beside them as ``/recorded/control/signals`` and ``/recorded/setpoint``, ``/replay/diff`` (new −
recorded per component, written only where it is not zero) and the recorded ``/events``; log
times are the recorded ones. The pose channels are not repeated (the replayed state is the
recorded one, and the original has them).
"""

from __future__ import annotations

import base64
import collections
import math
from pathlib import Path
from typing import Any

from offboard.conf import Layers, build, read_yaml, to_plain
from offboard.control import make_controller, make_velocity_filter
from offboard.control.config import AUTOPILOT_VARIANT
from offboard.control.types import NonFiniteInputError, VehicleState
from offboard.daemon.config import DaemonSettings, tuning_profile_file
from offboard.daemon.lawstep import LawInputs, law_inputs
from offboard.daemon.setpoint import RateSetpoint, UnsafeSetpoint, rate_setpoint
from offboard.daemon.state import StateAssembler
from offboard.mavlink.codec import MavCodec
from offboard.recording import schemas as S
from offboard.recording.reader import LogError, McapRecording
from offboard.recording.writer import Recorder, reference_from_dict
from offboard.scenario import CONFIG_DIR

TOPICS = ("/mavlink/in", "/daemon/tick", "/control/signals", "/setpoint", "/vehicle/state", "/events")
MAV_COMP_ID_AUTOPILOT1 = 1
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: d}


CONTROLLER_DEFAULTS = CONFIG_DIR / "controllers" / "defaults.yaml"


def settings_from_recording(rec: McapRecording, config: str | Path | None = None,
                            sets: list[str] | tuple[str, ...] = ()) -> tuple[DaemonSettings, dict[str, Any]]:
    """The recorded settings with *config* and *sets* on top; also the changed keys (old, new)."""
    data = rec.config()
    if data is None:
        raise LogError(f"{rec.path}: no config.json attachment: not a recording of the offboard daemon "
                       "(open-loop replay needs a .tlog or .ulg)")
    source = f"{rec.path.name}:config.json"
    # Keys newer than the recording take the controller defaults' values, which are off for every
    # feature added since (velocity_filter, drag): the recorded flight replays as it flew, and a
    # --config / --set may name part of a newer section.
    base = Layers().add_file(CONTROLLER_DEFAULTS, ("controller",)).add(data, source)
    try:
        recorded = build(DaemonSettings, base.data, base)
    except ValueError as exc:
        raise LogError(f"the recorded configuration does not load in this version: {exc}") from None
    layers = Layers().add_file(CONTROLLER_DEFAULTS, ("controller",)).add(data, source)
    own = read_yaml(config) if config is not None else None
    probe = Layers().add(data, source)
    if own is not None:
        probe.add(own, str(config))
    probe.add_sets(sets)
    tuning = probe.get("tuning")
    if tuning is not None and tuning != data.get("tuning"):
        # A new tuning profile goes over the recorded settings, under --config / --set (as in the daemon).
        layers.add_file(tuning_profile_file(tuning, probe.source_of("tuning")))
    if own is not None:
        layers.add(own, str(config))
    layers.add_sets(sets)
    settings = build(DaemonSettings, layers.data, layers)
    old, new = flatten(to_plain(recorded)), flatten(to_plain(settings))
    changed = {k: [old.get(k), new.get(k)] for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)}
    return settings, changed


def _state_equal(st: VehicleState, d: dict[str, Any]) -> bool:
    def v3(o: dict[str, Any], keys: tuple[str, ...]) -> tuple[float, ...]:
        a, b, c = keys
        return (o.get(a, math.nan), o.get(b, math.nan), o.get(c, math.nan))

    return (st.pos_enu_m == v3(d["pos_enu_m"], S.XYZ) and st.vel_enu_m_s == v3(d["vel_enu_m_s"], S.XYZ)
            and st.euler_rad == v3(d["euler_rad"], S.EULER)
            and st.euler_rate_rad_s == v3(d["euler_rate_rad_s"], S.EULER))


def _recorded_setpoint(d: dict[str, Any]) -> RateSetpoint:
    r = d["body_rates_frd_rad_s"]
    nan = math.nan
    return RateSetpoint(d.get("thrust_norm", nan), (r.get("p", nan), r.get("q", nan), r.get("r", nan)))


def replay_recording(path: str | Path, recorder: Recorder | None = None, *, config: str | Path | None = None,
                     sets: list[str] | tuple[str, ...] = (), clock: list[float] | None = None,
                     settings: tuple[DaemonSettings, dict[str, Any]] | None = None) -> dict[str, Any]:
    """Replay *path* (module docstring); returns the report (``replay.json``). *settings*: the
    result of :func:`settings_from_recording` if the caller has it already."""
    rec = McapRecording(path)
    settings_, changed = settings if settings is not None else settings_from_recording(rec, config, sets)
    meta = rec.metadata.get("offboard", {})
    if settings_.controller.variant == AUTOPILOT_VARIANT:
        raise LogError(f"{rec.path}: a flight of the autopilot's own position control (controller.variant "
                       f"{AUTOPILOT_VARIANT}): no law flew, there is nothing to replay")
    ctrl = make_controller(settings_.controller, output="rates")
    vfilter = make_velocity_filter(settings_.controller)
    lim = settings_.controller.limits
    max_rates = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
    codec = MavCodec(255, 190)
    asm = StateAssembler(kind="ardupilot" if meta.get("autopilot") == "ardupilot" else "px4",
                         loop_rate_hz=settings_.daemon.rate_hz)
    target: int | None = int(meta["target_system"]) if meta.get("target_system", "").isdigit() else None
    now = clock if clock is not None else [0.0]
    skipped: collections.Counter[str] = collections.Counter()
    steps_skipped: collections.Counter[str] = collections.Counter()
    n_chunks = n_ticks = stepped = recorded_sp = compared = state_mismatch = time_mismatch = 0
    #: The target is ArduPilot (from its first HEARTBEAT, or the daemon setting): its thrust boost is undone.
    ardupilot: bool | None = {"ardupilot": True, "px4": False}.get(settings_.daemon.autopilot)

    def boost_on() -> bool:
        return bool(ardupilot) and settings_.daemon.ardupilot_angle_boost
    setpoints = 0
    max_diff: float | None = None
    comp_max = [0.0, 0.0, 0.0, 0.0]
    sq = [0.0, 0.0, 0.0, 0.0]
    pending: dict[str, Any] | None = None  # a tick waiting for its /control/signals
    awaiting: tuple[float, RateSetpoint | None] | None = None  # a replayed step waiting for the recorded /setpoint
    last_phase: str | None = None
    t_first: float | None = None
    t_last: float | None = None

    def do_step(p: dict[str, Any], ref_dict: dict[str, Any]) -> RateSetpoint | None:
        nonlocal stepped, setpoints, time_mismatch
        tick = p["tick"]
        inputs: LawInputs | None = p["inputs"]
        if inputs is None:
            steps_skipped["no state at the tick"] += 1
            return None
        st = inputs.state
        t = inputs.t_law_s
        if tick.get("state_time_s", inputs.state_time_s) != inputs.state_time_s:
            time_mismatch += 1
        ref = reference_from_dict(ref_dict)
        stepped += 1
        try:
            out = ctrl.step(t, st, ref, state_time_s=inputs.state_time_s)
            sp = rate_setpoint(out, max_rates, st.euler_rad if boost_on() else None)
        except (NonFiniteInputError, UnsafeSetpoint, ValueError) as exc:
            steps_skipped[f"controller: {type(exc).__name__}"] += 1
            return None
        setpoints += 1
        if recorder is not None:
            recorder.state(t, st, pose=False)  # the pose is in the recording replayed; the state is the same
            recorder.control(t, out, ref)
            recorder.setpoint(t, sp.thrust_norm, sp.body_rates_frd_rad_s, round(t * 1e3))
        return sp

    for m in rec.messages(TOPICS):
        now[0] = m.log_time_ns * 1e-9
        topic, d = m.topic, m.data
        if topic == "/mavlink/in":
            n_chunks += 1
            if d.get("ignored"):  # the daemon did not decode it (e.g. another UDP address than the vehicle's)
                skipped[f"chunk ignored ({d['ignored']})"] += 1
                continue
            try:
                raw = base64.b64decode(d["data"], validate=True)
            except (ValueError, KeyError):
                skipped["chunk with unreadable data"] += 1
                continue
            bad0, unknown0 = codec.stats.frames_bad, codec.stats.frames_unknown
            msgs = codec.decode(raw, bool(d.get("datagram", False)))
            if codec.stats.frames_bad != bad0:
                skipped["bad frame"] += codec.stats.frames_bad - bad0
            if codec.stats.frames_unknown != unknown0:
                skipped["unknown message id"] += codec.stats.frames_unknown - unknown0
            rx = d.get("t_rx_s", now[0])
            for msg in msgs:
                src = msg.get_srcSystem()
                if target is None and msg.get_type() == "HEARTBEAT" \
                        and msg.get_srcComponent() == MAV_COMP_ID_AUTOPILOT1 \
                        and msg.autopilot != MAV_AUTOPILOT_INVALID and msg.type != MAV_TYPE_GCS:
                    target = src
                if target is not None and src != target:
                    skipped[f"other system {src}"] += 1
                    continue
                if target is not None and msg.get_srcComponent() != MAV_COMP_ID_AUTOPILOT1:
                    skipped[f"other component of system {src}"] += 1
                    continue
                if ardupilot is None and msg.get_type() == "HEARTBEAT":
                    ardupilot = msg.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA  # what the daemon's kind "auto" finds
                asm.update(msg, rx)
        elif topic == "/daemon/tick":
            n_ticks += 1
            pending = None
            awaiting = None
            asm.tick()  # as the daemon's _tick: a candidate time base lasts so many ticks
            if isinstance(d.get("target_system"), int):
                target = d["target_system"]
            phase = d.get("phase", "")
            if d.get("reset") or (phase == "flying" and last_phase != "flying"):
                ctrl.reset()
                if vfilter is not None:
                    vfilter.reset()
            last_phase = phase
            if d.get("step") is False:
                continue
            t = d.get("t_s")
            if isinstance(t, float | int):
                t_first = t if t_first is None else t_first
                t_last = t
            tick_t = float(t) if isinstance(t, float | int) else asm.state_time_s
            pending = {"tick": d, "inputs": law_inputs(asm, tick_t, settings_.daemon.predict_latency, vfilter)}
        elif topic == "/control/signals":
            if recorder is not None:
                recorder.copy("/recorded/control/signals", S.CONTROL_SIGNALS, d.get("t_s", now[0]), m.raw)
            if pending is None:
                steps_skipped["control signals without a tick"] += 1
                continue
            sp = do_step(pending, d["reference"])
            awaiting = (pending["tick"].get("state_time_s", math.nan), sp)
            pending = None
        elif topic == "/setpoint":
            recorded_sp += 1
            pending = None
            if recorder is not None:
                recorder.copy("/recorded/setpoint", S.SETPOINT, d.get("t_s", now[0]), m.raw)
            if awaiting is None:
                continue
            t, sp = awaiting
            awaiting = None
            if sp is None:
                continue
            old = _recorded_setpoint(d)
            diffs = [sp.thrust_norm - old.thrust_norm,
                     *(a - b for a, b in zip(sp.body_rates_frd_rad_s, old.body_rates_frd_rad_s))]
            compared += 1
            for i, x in enumerate(diffs):
                comp_max[i] = max(comp_max[i], abs(x))
                sq[i] += x * x
            md = max(abs(x) for x in diffs)
            max_diff = md if max_diff is None else max(max_diff, md)
            if recorder is not None and md != 0.0:
                recorder.series(t, "/replay/diff", {"thrust_norm": diffs[0], "p_frd_rad_s": diffs[1],
                                                    "q_frd_rad_s": diffs[2], "r_frd_rad_s": diffs[3]})
        elif topic == "/vehicle/state":
            snap = pending["inputs"].state if pending is not None and pending["inputs"] is not None else None
            if snap is not None and not _state_equal(snap, d):
                state_mismatch += 1
        elif topic == "/events" and recorder is not None:
            recorder.copy("/events", S.EVENT, d.get("t_s", now[0]), m.raw)
    if n_ticks == 0:
        rec.problems.append("no /daemon/tick messages: the recording has no control ticks to replay")
    names = ("thrust_norm", "p_frd_rad_s", "q_frd_rad_s", "r_frd_rad_s")
    frames_read = codec.stats.frames_ok + codec.stats.frames_bad + codec.stats.frames_unknown
    return {
        "format": "mcap", "log": str(path), "frames_read": frames_read,
        "frames_skipped": sum(skipped.values()), "chunks_read": n_chunks,
        "states": stepped, "setpoints": setpoints, "recorded_setpoints": recorded_sp,
        "compared_setpoints": compared, "max_abs_setpoint_diff": max_diff,
        "max_abs_diff_by_component": dict(zip(names, comp_max)) if compared else None,
        "rms_diff_by_component": {k: math.sqrt(v / compared) for k, v in zip(names, sq)} if compared else None,
        "duration_s": (t_last - t_first) if t_first is not None and t_last is not None else 0.0,
        "ticks": n_ticks, "state_mismatches": state_mismatch, "state_time_mismatches": time_mismatch,
        "skipped": dict(skipped.most_common()), "skipped_steps": dict(steps_skipped),
        "target_system": target, "config_changes": changed,
        "problems": list(rec.problems), "damaged": bool(rec.problems), "truncated": rec.truncated,
        "usable": stepped > 0,
    }
