"""Outputs of ``offboard hil run``: ``results.json``, ``junit.xml`` and ``report.md``."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

DEG = 180.0 / math.pi


def _num(v: Any, scale: float = 1.0, digits: int = 1) -> str:
    if isinstance(v, list):
        v = max((x for x in v if x is not None), default=None)
    if v is None or isinstance(v, bool) or not isinstance(v, int | float):
        return "—"
    return f"{v * scale:.{digits}f}"


def _status(r: dict[str, Any]) -> str:
    return {"passed": "PASS", "failed": "FAIL", "error": "ERROR"}.get(r.get("status", ""), "?")


def write_results(results: list[dict[str, Any]], out: Path, meta: dict[str, Any]) -> Path:
    summary = {
        **meta,
        "flights": len(results),
        "passed": sum(r["status"] == "passed" for r in results),
        "failed": sum(r["status"] == "failed" for r in results),
        "errors": sum(r["status"] == "error" for r in results),
        "results": results,
    }
    path = out / "results.json"
    path.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return path


def write_junit(results: list[dict[str, Any]], out: Path, suite: str = "offboard-hil") -> Path:
    """One testcase per scenario × controller; a failure lists the failed criteria with their why."""
    root = ET.Element("testsuites")
    ts = ET.SubElement(root, "testsuite", name=suite, tests=str(len(results)),
                       failures=str(sum(r["status"] == "failed" for r in results)),
                       errors=str(sum(r["status"] == "error" for r in results)),
                       time=f"{sum(r.get('wall_time_s') or 0.0 for r in results):.3f}")
    for r in results:
        tc = ET.SubElement(ts, "testcase", classname=f"hil.{r.get('scenario') or Path(r['file']).stem}",
                           name=f"{r.get('scenario') or Path(r['file']).stem}[{r.get('controller') or 'default'}"
                                f"-{r.get('personality') or 'px4'}]",
                           time=f"{r.get('wall_time_s') or 0.0:.3f}", file=str(r["file"]))
        if r["status"] == "failed":
            fails = r["failures"]
            f = ET.SubElement(tc, "failure", type="criteria",
                              message="; ".join(c["message"] for c in fails))
            f.text = "\n".join(f"{c['message']}  (why: {c['why']})" for c in fails)
        elif r["status"] == "error":
            e = ET.SubElement(tc, "error", type="error", message=r.get("error", ""))
            e.text = r.get("traceback", "")
        out_lines = [c["message"] for c in r.get("checks", [])]
        if out_lines:
            ET.SubElement(tc, "system-out").text = "\n".join(out_lines)
    path = out / "junit.xml"
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


COLUMNS: list[tuple[str, str, float, int]] = [
    ("settle [s]", "hover_settle_worst_s", 1.0, 2),
    ("RMS hover [mm]", "hover_rms_error_worst_m", 1e3, 1),
    ("overshoot [%]", "overshoot_worst_pct", 1.0, 1),
    ("track RMS / max [mm]", "tracking", 1e3, 0),
    ("max tilt [°]", "max_tilt_rad", DEG, 1),
    ("thrust / rate sat [s]", "sat", 1.0, 2),
    ("thrust effort RMS", "thrust_effort_rms", 1.0, 3),
    ("rate effort RMS [rad/s]", "rate_effort_rms_rad_s", 1.0, 2),
    ("d̂ err RMS max [m/s²]", "disturbance_estimate_rms_error", 1.0, 3),
    ("latency p99 [ms]", "latency_p99_ms", 1.0, 2),
    ("modes", "mode_changes", 1.0, 0),
]


def _cell(m: dict[str, Any], key: str, scale: float, digits: int) -> str:
    if key == "tracking":
        if m.get("tracking_rms_error_m") is None:
            return "—"
        rms_mm = _num(m.get("tracking_rms_error_m"), scale, digits)
        return f"{rms_mm} / {_num(m.get('tracking_max_error_m'), scale, digits)}"
    if key == "sat":
        return f"{_num(m.get('thrust_saturation_time_s'), 1, 2)} / {_num(m.get('rate_saturation_time_s'), 1, 2)}"
    if key == "mode_changes":
        return " → ".join(m.get("mode_changes") or []) or "—"
    return _num(m.get(key), scale, digits)


def write_report(results: list[dict[str, Any]], out: Path, meta: dict[str, Any], figures: bool = True) -> Path:
    lines = ["# HIL report", ""]
    n_pass = sum(r["status"] == "passed" for r in results)
    lines.append(f"{n_pass} of {len(results)} flights passed — target `{meta.get('target')}`, "
                 f"{meta.get('wall_time_s', 0.0):.1f} s wall, {meta.get('started', '')}.")
    lines.append("")
    # Pivot: scenario × controller.
    controllers = list(dict.fromkeys(str(r.get("controller")) for r in results))
    scenarios = list(dict.fromkeys(str(r.get("scenario") or r["file"]) for r in results))
    by = {(str(r.get("scenario") or r["file"]), str(r.get("controller"))): r for r in results}
    lines.append("## Scenario × controller")
    lines.append("")
    lines.append("RMS hover error of the worst hover segment (last 10 s of each hold); "
                 "figure-eight: RMS tracking error against r(t) after half a lap.")
    lines.append("")
    lines.append("| scenario | " + " | ".join(controllers) + " |")
    lines.append("|---|" + "---|" * len(controllers))
    for s in scenarios:
        cells = []
        for c in controllers:
            r = by.get((s, c))
            if r is None:
                cells.append("")
                continue
            m = r.get("metrics") or {}
            if m.get("tracking_rms_error_steady_m") is not None:
                key = f"track {_num(m.get('tracking_rms_error_steady_m'), 1e3, 1)} mm"
            elif m.get("hover_rms_error_worst_m") is not None:
                key = f"{_num(m.get('hover_rms_error_worst_m'), 1e3, 1)} mm"
            else:
                key = str(m.get("final_mode") or "")
            cells.append(f"**{_status(r)}** {key}")
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines += ["", "## Metrics", ""]
    lines.append("| scenario | controller | result | " + " | ".join(c[0] for c in COLUMNS) + " |")
    lines.append("|---|---|---|" + "---|" * len(COLUMNS))
    for r in results:
        m = r.get("metrics") or {}
        lines.append(f"| {r.get('scenario')} | {r.get('controller')} | {_status(r)} | "
                     + " | ".join(_cell(m, key, sc, d) for _, key, sc, d in COLUMNS) + " |")
    lines += ["", "## Flights", ""]
    for r in results:
        rel = Path(r["flight_dir"]).relative_to(out) if Path(r["flight_dir"]).is_relative_to(out) else r["flight_dir"]
        lines.append(f"### {r.get('scenario')} × {r.get('controller')} ({r.get('personality')}): {_status(r)}")
        lines.append("")
        if r["status"] == "error":
            lines += [f"Error: `{r.get('error')}`", ""]
            continue
        m = r.get("metrics") or {}
        lines.append(f"Stop: {m.get('law_stop_reason')}; hand-over: {m.get('handover_mode')} "
                     f"({'confirmed' if m.get('handover_confirmed') else 'not confirmed'}); "
                     f"failsafes: {m.get('failsafe_count')}; simulated {_num(m.get('sim_time_s'), 1, 1)} s "
                     f"in {_num(r.get('wall_time_s'), 1, 1)} s. Folder `{rel}/`.")
        lines.append("")
        for c in r.get("checks", []):
            lines.append(f"- {'✔' if c['passed'] else '✘'} `{c['message']}` — {c['why']}")
        if m.get("ignored"):
            lines.append(f"- note: {m['ignored']}")
        lines.append("")
        if figures:
            for fig in r.get("figures", [])[:1]:
                lines += [f"![{r.get('scenario')} {r.get('controller')}]({rel}/{fig})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
