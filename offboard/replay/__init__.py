"""``offboard replay``: our MCAP recordings exactly; real ``.tlog`` / ``.ulg`` / DataFlash ``.bin``
(and text ``.log``) logs open-loop.

:func:`run_replay` picks the format by content (MCAP, ULog or DataFlash magic; else a tlog), runs
the matching replayer, writes OUT.mcap with the recorder and ``replay.json`` beside it, and returns
the report. The CLI maps ``report["problems"]`` to exit code 2 (the output is still written);
``report["warnings"]`` (a log that ends inside a frame or message) are printed, exit code 0 unless
``--strict``.
Replay outputs are lz4-compressed (faster to write than zstd; Foxglove reads both).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from offboard.recording.reader import MCAP_MAGIC, LogError
from offboard.replay.dfread import BINARY_MAGIC as DATAFLASH_MAGIC
from offboard.replay.dfread import looks_like_text_log
from offboard.replay.ulog import ULOG_MAGIC

__all__ = ["LogError", "detect_format", "format_summary", "run_replay"]


def detect_format(path: str | Path) -> str:
    """'mcap', 'ulog', 'dataflash' (binary or text) or 'tlog' (by magic; a file with none is read as a tlog)."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        raise LogError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if not head:
        raise LogError(f"{p}: empty file")
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_MAGIC) or looks_like_text_log(head):
        return "dataflash"
    suffix = p.suffix.lower()
    if suffix in (".mcap", ".ulg"):
        raise LogError(f"{p}: not a valid {p.suffix} file (bad magic)")
    if suffix in (".bin", ".log"):
        raise LogError(f"{p}: not a DataFlash log (a binary one starts with an FMT message, bytes A3 95 80; a "
                       "text one with an 'FMT,' line)")
    if len(head) < 9 or head[8] not in (0xFE, 0xFD):
        raise LogError(f"{p}: not a recognized log (expected MCAP, ULog, an ArduPilot DataFlash .bin/.log, or a "
                       "tlog: an 8-byte timestamp then a MAVLink frame)")
    return "tlog"


def default_out(path: str | Path) -> Path:
    return Path("runs") / f"replay-{Path(path).stem}-{time.strftime('%Y%m%d-%H%M%S')}" / "replay.mcap"


def run_replay(path: str | Path, *, config: str | Path | None = None, sets: list[str] | tuple[str, ...] = (),
               out: str | Path | None = None, gap_s: float = 0.5, rate_hz: float = 100.0,
               sysid: int | None = None) -> dict[str, Any]:
    """Replay *path*; write OUT (default ``runs/replay-<name>-<time>/replay.mcap``) and replay.json."""
    from offboard.conf import to_plain
    from offboard.daemon.config import load_daemon_settings
    from offboard.recording.writer import Recorder

    fmt = detect_format(path)
    out_path = Path(out) if out is not None else default_out(path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    clock = [0.0]
    t0 = time.perf_counter()
    meta = {"source": str(path), "source_format": fmt}
    if fmt == "mcap":
        from offboard.recording.reader import McapRecording
        from offboard.replay.mcap_replay import replay_recording, settings_from_recording

        resolved = settings_from_recording(McapRecording(path), config, sets)
        meta["kind"] = "exact replay of an offboard recording"
        with Recorder(out_path, metadata=meta, config=to_plain(resolved[0]), clock=lambda: clock[0],
                      compression="lz4") as rec:
            report = replay_recording(path, rec, clock=clock, settings=resolved)
    else:
        settings = load_daemon_settings(config, sets)
        meta["kind"] = f"open-loop replay of a {fmt}"
        meta["thrust_model_vehicle"] = settings.vehicle
        with Recorder(out_path, metadata=meta, config=to_plain(settings), clock=lambda: clock[0],
                      compression="lz4") as rec:
            if fmt == "tlog":
                from offboard.replay.tlog import replay_tlog

                report = replay_tlog(path, settings, rec, gap_s=gap_s, sysid=sysid, clock=clock)
            elif fmt == "dataflash":
                from offboard.replay.dataflash import replay_dataflash

                report = replay_dataflash(path, settings, rec, gap_s=gap_s, clock=clock)
            else:
                from offboard.replay.ulog import replay_ulog

                report = replay_ulog(path, settings, rec, gap_s=gap_s, rate_hz=rate_hz, clock=clock)
            report["thrust_relative_to_model"] = settings.vehicle
    report["out"] = str(out_path)
    report["wall_time_s"] = time.perf_counter() - t0
    report["gap_s"] = gap_s
    (out_path.parent / "replay.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    return report


def _fmt(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def format_summary(r: dict[str, Any]) -> str:
    lines = [f"replay of {r['log']} ({r['format']})",
             f"  frames read {r['frames_read']}, skipped {r['frames_skipped']}; states {r['states']}, "
             f"setpoints {r['setpoints']}; duration {r['duration_s']:.2f} s"]
    if r.get("skipped"):
        lines.append("  skipped: " + ", ".join(f"{k} {v}" for k, v in list(r["skipped"].items())[:8]))
    if r.get("skipped_steps"):
        lines.append("  steps skipped: " + ", ".join(f"{k} {v}" for k, v in r["skipped_steps"].items()))
    if r["format"] == "mcap":
        lines.append(f"  ticks {r['ticks']}, compared {r['compared_setpoints']} of {r['recorded_setpoints']} "
                     f"recorded setpoints; max |Δsetpoint| = {_fmt(r['max_abs_setpoint_diff'])}")
        if r.get("max_abs_diff_by_component"):
            lines.append("  max |Δ| by component: " + ", ".join(
                f"{k} {_fmt(v)}" for k, v in r["max_abs_diff_by_component"].items()))
        if r.get("config_changes"):
            lines.append("  config changes: " + ", ".join(f"{k}: {a} → {b}" for k, (a, b) in
                                                          list(r["config_changes"].items())[:10]))
        if r.get("state_mismatches"):
            lines.append(f"  WARNING: {r['state_mismatches']} replayed states differ from the recorded ones")
    else:
        lines.append(f"  segments {r['segment_count']} (resets {r['resets']}, gaps > {r.get('gap_s', 0.5):g} s: "
                     f"{r['gaps']}, time went back: {r['time_went_back']}); vehicle setpoints logged "
                     f"{r.get('vehicle_setpoints', 0)}; max |Δsetpoint| vs ours = {_fmt(r['max_abs_setpoint_diff'])}")
        if r["format"] == "dataflash":
            lines.append(f"  estimate: {r['estimate_from']}; reference: "
                         + ", ".join(f"{k} {v}" for k, v in r["reference_from"].items()))
            truth = r.get("sim_truth")
            if truth:
                pe, ae = truth["pos_err_m"], truth["att_err_deg"]
                lines.append("  SITL truth: estimate − truth position RMS (x, y, z) = "
                             + ", ".join(f"{v * 1e3:.1f}" for v in pe["rms"]) + " mm"
                             + ("; attitude RMS (roll, pitch, yaw) = " + ", ".join(f"{v:.2f}" for v in ae["rms"])
                                + "°" if ae else "") + f" over {truth['steps']} steps")
        lines.append(f"  thrust is relative to the controller's model vehicle ({r.get('thrust_relative_to_model')})")
    lines.append(f"  wrote {r['out']} and replay.json ({r['wall_time_s']:.2f} s wall)")
    return "\n".join(lines)
