"""``offboard info LOG``: what is in a recording (MCAP), a telemetry log (tlog), a ULog or a DataFlash log."""

from __future__ import annotations

import collections
import datetime
import json
from pathlib import Path
from typing import Any

from offboard.recording.reader import McapRecording
from offboard.replay import detect_format

MAX_EVENTS = 50


def mcap_info(path: str | Path) -> dict[str, Any]:
    rec = McapRecording(path)
    counts: collections.Counter[str] = collections.Counter()
    lo, hi = None, None
    events: list[str] = []
    n_events = 0
    for m in rec.messages(decode=("/events",)):
        counts[m.topic] += 1
        lo = m.log_time_ns if lo is None else min(lo, m.log_time_ns)
        hi = m.log_time_ns if hi is None else max(hi, m.log_time_ns)
        if m.topic == "/events" and isinstance(m.data, dict):
            n_events += 1
            if len(events) < MAX_EVENTS:
                t = m.data.get("t_s")
                events.append(f"{t:10.3f} s  {m.data.get('kind', '')}: {m.data.get('text', '')}"
                              if isinstance(t, float | int) else f"{m.data.get('kind', '')}: {m.data.get('text', '')}")
    channels = {}
    for ch in rec.channels.values():
        channels[ch.topic] = {"schema": ch.schema_name, "encoding": ch.message_encoding, "messages": counts[ch.topic]}
    cfg = rec.config()
    summary: dict[str, Any] = {}
    if cfg:
        ctl = cfg.get("controller", {})
        dm = cfg.get("daemon", {})
        summary = {"vehicle": cfg.get("vehicle"), "controller.variant": ctl.get("variant"),
                   "daemon.rate_hz": dm.get("rate_hz"), "daemon.autopilot": dm.get("autopilot"),
                   "controller.model.mass_kg": ctl.get("model", {}).get("mass_kg")}
        summary = {k: v for k, v in summary.items() if v is not None}
    return {"format": "mcap", "path": str(path), "size_bytes": rec.size,
            "library": rec.header.library if rec.header else None,
            "duration_s": (hi - lo) * 1e-9 if lo is not None and hi is not None else 0.0,
            "messages": sum(counts.values()), "channels": dict(sorted(channels.items())),
            "metadata": rec.metadata.get("offboard", {}), "attachments": sorted(rec.attachments),
            "config": summary, "config_keys": len(_leaves(cfg)) if cfg else 0,
            "events": events, "event_count": n_events, "problems": rec.problems, "damaged": bool(rec.problems),
            "truncated": rec.truncated}


def _leaves(d: Any) -> list[Any]:
    if isinstance(d, dict):
        return [x for v in d.values() for x in _leaves(v)]
    return [d]


def log_info(path: str | Path) -> dict[str, Any]:
    fmt = detect_format(path)
    if fmt == "mcap":
        return mcap_info(path)
    if fmt == "ulog":
        from offboard.replay.ulog import scan_ulog

        return scan_ulog(path)
    if fmt == "dataflash":
        from offboard.replay.dataflash import scan_dataflash

        return scan_dataflash(path)
    from offboard.replay.tlog import scan_tlog

    return scan_tlog(path)


def _three_columns(counts: dict[str, int], name_width: int, count_width: int) -> list[str]:
    """``name count`` pairs, three to a line (indented four spaces)."""
    items = list(counts.items())
    return ["    " + "  ".join(f"{k:{name_width}s}{v:{count_width}d}" for k, v in items[i:i + 3])
            for i in range(0, len(items), 3)]


def format_info(d: dict[str, Any]) -> str:
    lines = [f"{d['path']}: {d['format']}, {d['size_bytes']} bytes, duration {d['duration_s']:.2f} s"]
    if d["format"] == "mcap":
        meta = d["metadata"]
        lines.append(f"  written by {meta.get('software', '?')} {meta.get('version', '?')} "
                     f"({d.get('library')}), {meta.get('created_utc', '')}")
        lines.append(f"  {d['messages']} messages on {len(d['channels'])} channels:")
        for topic, ch in d["channels"].items():
            lines.append(f"    {topic:28s} {ch['messages']:8d}  {ch['schema']}")
        if d["config"]:
            lines.append("  configuration: " + ", ".join(f"{k}={v}" for k, v in d["config"].items())
                         + f" ({d['config_keys']} keys in config.json)")
        if d["attachments"]:
            lines.append("  attachments: " + ", ".join(d["attachments"]))
        if d["events"]:
            lines.append(f"  events ({d['event_count']}):")
            lines += [f"    {e}" for e in d["events"]]
    elif d["format"] == "dataflash":
        lines += _dataflash_lines(d)
    elif d["format"] == "tlog":
        start = _utc(d.get("start_unix_s"))
        lines.append(f"  {d['frames']} frames from {start}, {d['frames_bad']} bad "
                     f"({', '.join(f'{k} {v}' for k, v in d['bad_reasons'].items()) or 'none'}), "
                     f"{d.get('frames_unknown_id', 0)} of unknown message ids "
                     f"({', '.join(f'{k} {v}' for k, v in d.get('unknown_ids', {}).items()) or 'none'})")
        lines.append("  systems:")
        for sysid, s in d["systems"].items():
            lines.append(f"    {sysid:>3s}: {s['messages']:7d} messages, components {s['components']}, "
                         f"{s['heartbeat'] or 'no HEARTBEAT'}")
        lines.append(f"  message types ({len(d['message_types'])}):")
        lines += _three_columns(d["message_types"], 26, 7)
    else:
        lines.append("  system: " + ", ".join(f"{k}={v}" for k, v in d["system"].items()))
        lines.append(f"  data span {d['data_span_s']:.2f} s (vehicle_attitude {d['attitude_span_s']:.2f} s); "
                     f"dropouts {d['dropouts']} ({d['dropout_ms']} ms)")
        lines.append(f"  topics ({len(d['topics'])}):")
        lines += _three_columns(d["topics"], 34, 6)
        if d["logged_messages"]:
            lines.append("  logged messages:")
            lines += [f"    {m}" for m in d["logged_messages"]]
    for p in d.get("problems", []):
        lines.append(f"  PROBLEM: {p}")
    for p in d.get("warnings", []):
        lines.append(f"  WARNING: {p}")
    return "\n".join(lines)


def _utc(t: float | None) -> str:
    return datetime.datetime.fromtimestamp(t, datetime.UTC).isoformat(timespec="seconds") if t else "?"


def _dataflash_lines(d: dict[str, Any]) -> list[str]:
    est = d["estimate"]
    lines = [f"  {d['encoding']} DataFlash log, {d['messages']} messages from {_utc(d.get('start_unix_s'))}; "
             f"{d['firmware'] or 'firmware not logged'}" + (f", frame {d['frame']}" if d["frame"] else ""),
             f"  estimate {est['message']} (core {est['primary_core']}): {est['samples']} samples at "
             f"{est['rate_hz']:.1f} Hz over {est['span_s']:.2f} s; gaps > {d['gap_s']:g} s: {d['gap_count']}"
             + "".join(f" [{g['t_s']:.2f} s, {g['gap_s']:.2f} s]" for g in d["gaps"][:5])
             + (f"; time went back {d['time_went_back']}×" if d["time_went_back"] else "")
             + ("; SITL truth (SIM/SIM2) logged" if d["sim_truth"] else "")]
    lines.append(f"  modes over time ({d['mode_changes']}): " + (", ".join(
        f"{m['mode']} {m['from_s']:.2f}-" + (f"{m['to_s']:.2f} s" if m["to_s"] is not None else "end")
        for m in d["modes"]) or "none logged"))
    armed = {True: "armed", False: "disarmed", None: "unknown"}[d["armed_at_start"]]
    lines.append(f"  arming ({d['arming_from']}; at the start: {armed}): " + (", ".join(
        f"{a['t_s']:.2f} s {'armed' if a['armed'] else 'disarmed'}" for a in d["arming"]) or "no change logged"))
    lines.append(f"  parameters for the law (of {d['parameter_count']} logged):")
    for name, p in d["parameters"].items():
        changes = "".join(f", {v:g} at {t:.2f} s" for t, v in p["changes"][:4])
        more = f" (+{len(p['changes']) - 4} more)" if len(p["changes"]) > 4 else ""
        unit = f"  [{p['unit']}]" if p["unit"] else ""
        lines.append(f"    {name:16s} {p['first']:g}{changes}{more}{unit}")
    lines.append(f"  message types ({len(d['message_types'])}):")
    lines += _three_columns(d["message_types"], 10, 8)
    if d["events"]:
        lines.append(f"  events ({d['event_count']}):")
        lines += [f"    {e}" for e in d["events"]]
    return lines


def info_json(d: dict[str, Any]) -> str:
    return json.dumps(d, indent=2, default=str)
