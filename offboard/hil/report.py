"""Outputs of ``offboard hil run``: ``results.json``, ``junit.xml`` and ``report.md``.

A flight's status is ``passed``, ``failed``, ``error`` or ``not_applicable`` (the scenario needs what the
target kind cannot do: not flown; its ``reason`` says why): counted apart in ``results.json``, a skipped
test case with the reason in ``junit.xml``, "N/A" with the reason in ``report.md``. Flights are labelled
with the autopilot flown (``autopilot``: the mock's personality or the one detected behind the URL) and,
off the mock, the target kind.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from offboard.control.config import AUTOPILOT_VARIANT

DEG = 180.0 / math.pi


def _num(v: Any, scale: float = 1.0, digits: int = 1) -> str:
    if isinstance(v, list):
        v = max((x for x in v if x is not None), default=None)
    if v is None or isinstance(v, bool) or not isinstance(v, int | float):
        return "—"
    return f"{v * scale:.{digits}f}"


STATUS_TEXT = {"passed": "PASS", "failed": "FAIL", "error": "ERROR", "not_applicable": "N/A"}


def _status(r: dict[str, Any]) -> str:
    return STATUS_TEXT.get(r.get("status", ""), "?")


def flight_label(r: dict[str, Any]) -> str:
    """``CONTROLLER-AUTOPILOT`` (the mock) or ``CONTROLLER-AUTOPILOT-KIND`` (a URL target): the autopilot flown,
    or, on a URL target before one answered, ``unknown``."""
    kind = r.get("target_kind") or "mock"
    autopilot = r.get("autopilot") or (r.get("personality") if kind == "mock" else None) or "unknown"
    parts = [str(r.get("controller") or "default"), str(autopilot)]
    return "-".join([*parts, kind] if kind != "mock" else parts)


def counts(results: list[dict[str, Any]]) -> dict[str, int]:
    """Flights per status; ``flown`` excludes the not-applicable ones."""
    n = {k: sum(r["status"] == k for r in results) for k in ("passed", "failed", "error", "not_applicable")}
    return {"flights": len(results), "flown": len(results) - n["not_applicable"], "passed": n["passed"],
            "failed": n["failed"], "errors": n["error"], "not_applicable": n["not_applicable"]}


def write_results(results: list[dict[str, Any]], out: Path, meta: dict[str, Any]) -> Path:
    summary = {**meta, **counts(results), "results": results}
    path = out / "results.json"
    path.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return path


def write_junit(results: list[dict[str, Any]], out: Path, suite: str = "offboard-hil") -> Path:
    """One testcase per scenario × controller; a failure lists the failed criteria with their why."""
    root = ET.Element("testsuites")
    n = counts(results)
    ts = ET.SubElement(root, "testsuite", name=suite, tests=str(len(results)), failures=str(n["failed"]),
                       errors=str(n["errors"]), skipped=str(n["not_applicable"]),
                       time=f"{sum(r.get('wall_time_s') or 0.0 for r in results):.3f}")
    for r in results:
        tc = ET.SubElement(ts, "testcase", classname=f"hil.{r.get('scenario') or Path(r['file']).stem}",
                           name=f"{r.get('scenario') or Path(r['file']).stem}[{flight_label(r)}]",
                           time=f"{r.get('wall_time_s') or 0.0:.3f}", file=str(r["file"]))
        if r["status"] == "not_applicable":
            ET.SubElement(tc, "skipped", message=f"not applicable: {r.get('reason', '')}")
        elif r["status"] == "failed":
            fails = r["failures"]
            f = ET.SubElement(tc, "failure", type="criteria",
                              message="; ".join(c["message"] for c in fails))
            f.text = "\n".join(f"{c['message']}  (why: {c['why']})" for c in fails)
        elif r["status"] == "error":
            e = ET.SubElement(tc, "error", type="error", message=r.get("error", ""))
            e.text = r.get("traceback", "")
        out_lines = [c["message"] for c in r.get("checks", [])]
        out_lines += [f"not judged: {c['criterion']} ({c['reason']})" for c in r.get("not_judged", [])]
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
    n = counts(results)
    na = f", {n['not_applicable']} not applicable (not flown)" if n["not_applicable"] else ""
    autopilots = sorted({str(r.get("autopilot")) for r in results if r.get("autopilot")})
    lines.append(f"{n['passed']} of {n['flown']} flights passed{na} — target `{meta.get('target')}` "
                 f"(kind {meta.get('target_kind', 'mock')}; autopilot {', '.join(autopilots) or 'unknown'})"
                 + (f", {meta.get('wall_time_s', 0.0):.1f} s wall, {meta['started']}." if meta.get("started")
                    else ", judged from the recording."))
    lines.append("")
    # Pivot: scenario × controller.
    controllers = list(dict.fromkeys(str(r.get("controller")) for r in results))
    scenarios = list(dict.fromkeys(str(r.get("scenario") or r["file"]) for r in results))
    by = {(str(r.get("scenario") or r["file"]), str(r.get("controller"))): r for r in results}
    lines.append("## Scenario × controller")
    lines.append("")
    lines.append("RMS hover error of the worst hover segment (last 10 s of each hold); "
                 "figure-eight: RMS tracking error against r(t) after half a lap; a planned trajectory (goto, "
                 "circle, waypoints, file): over the whole segment; a disturbance through the simulator's "
                 "parameters: the peak error in the 10 s after it, then the steady RMS.")
    if AUTOPILOT_VARIANT in controllers:
        lines += ["", f"`{AUTOPILOT_VARIANT}`: the autopilot's own position control flew the same mission (the "
                      "reference streamed as SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration, yaw), "
                      "judged on the same position metrics; criteria on what only a law of this project has (its "
                      "thrust and body-rate commands, its observer) are not judged."]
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
            if r["status"] == "not_applicable":
                cells.append("**N/A**")
                continue
            if m.get("inject_peak_error_m") is not None:
                key = (f"peak {_num(m.get('inject_peak_error_m'), 1e3, 1)} mm, then "
                       f"{_num(m.get('inject_steady_rms_m'), 1e3, 1)} mm")
            elif m.get("tracking_rms_error_steady_m") is not None:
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
        if r["status"] == "not_applicable":
            continue
        m = r.get("metrics") or {}
        lines.append(f"| {r.get('scenario')} | {r.get('controller')} | {_status(r)} | "
                     + " | ".join(_cell(m, key, sc, d) for _, key, sc, d in COLUMNS) + " |")
    disturbed = [r for r in results if (r.get("metrics") or {}).get("inject_t_s") is not None]
    if disturbed:
        lines += ["", "## Disturbances (through the simulator's parameters)", "",
                  "From the injection time t: the peak error in the 10 s after it, when; back into the settle band "
                  "(s after t); RMS and mean offset over t + 10..20 s; body-rate effort over t..t + 20 s.", "",
                  "| scenario | controller | autopilot | disturbance | peak [mm] | at [s] | recovery [s] | "
                  "steady RMS [mm] | offset [mm] | rate effort [rad/s] | restored |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in disturbed:
            m = r["metrics"]
            inj = m.get("injection") or {}
            lines.append(f"| {r.get('scenario')} | {r.get('controller')} | {r.get('autopilot')} | "
                         f"{inj.get('description', '')} | {_num(m.get('inject_peak_error_m'), 1e3, 1)} | "
                         f"{_num(m.get('inject_peak_time_s'), 1, 2)} | {_num(m.get('inject_recovery_time_s'), 1, 2)} | "
                         f"{_num(m.get('inject_steady_rms_m'), 1e3, 1)} | "
                         f"{_num(m.get('inject_steady_offset_m'), 1e3, 1)} | "
                         f"{_num(m.get('inject_rate_effort_rms_rad_s'), 1, 3)} | "
                         f"{'yes' if m.get('inject_restored') else '**NO**'} |")
    lines += ["", "## Flights", ""]
    for r in results:
        rel = Path(r["flight_dir"]).relative_to(out) if Path(r["flight_dir"]).is_relative_to(out) else r["flight_dir"]
        kind = r.get("target_kind") or "mock"
        where = f"{r.get('autopilot') or 'unknown'}{'' if kind == 'mock' else ', ' + kind}"
        lines.append(f"### {r.get('scenario')} × {r.get('controller')} ({where}): {_status(r)}")
        lines.append("")
        if r["status"] == "not_applicable":
            lines += [f"Not applicable: {r.get('reason')}.", ""]
            continue
        if r["status"] == "error":
            lines += [f"Error: `{r.get('error')}`", ""]
            continue
        m = r.get("metrics") or {}
        lines.append(f"Stop: {m.get('law_stop_reason')}; hand-over: {m.get('handover_mode')} "
                     f"({'confirmed' if m.get('handover_confirmed') else 'not confirmed'}); "
                     f"failsafes: {m.get('failsafe_count')}; "
                     + (f"simulated {_num(m.get('sim_time_s'), 1, 1)} s" if m.get("sim_time_s") is not None else
                        f"flying {_num(m.get('flying_time_s'), 1, 1)} s")
                     + (f" in {_num(r.get('wall_time_s'), 1, 1)} s. Folder `{rel}/`." if not r.get("recording")
                        or not isinstance(r["recording"], str) else f". Recording `{r['recording']}`."))
        lines.append("")
        judged = r.get("judged_as") or {}
        if judged:
            lines.append(f"Judged as {judged.get('target_kind')} / {judged.get('autopilot')}; settle band "
                         f"{_num(judged.get('settle_tol_m'), 1e3, 0)} mm: {judged.get('settle_why')}.")
            lines.append("")
        for c in r.get("checks", []):
            lines.append(f"- {'✔' if c['passed'] else '✘'} `{c['message']}` — {c['why']}")
        for c in r.get("not_judged", []):
            lines.append(f"- not judged: `{c['criterion']}` — {c['reason']}")
        for text in (m.get("injection") or {}).get("log", []):
            lines.append(f"- {text}")
        by_why: dict[str, list[str]] = {}
        for key, why in (m.get("unavailable") or {}).items():
            by_why.setdefault(why, []).append(f"`{key}`")
        for why, keys in by_why.items():
            lines.append(f"- unavailable here: {', '.join(keys)} — {why}")
        lines.append("")
        if figures:
            for fig in r.get("figures", [])[:1]:
                lines += [f"![{r.get('scenario')} {r.get('controller')}]({rel}/{fig})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
