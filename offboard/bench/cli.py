"""``offboard bench``: run every section of :mod:`offboard.bench`, print one table, write ``bench.json``.

Each section is the function its own module runs alone (``python -m offboard.bench.<module>``), so a
figure has one code path; this module only turns their results into ``section.key`` entries.
"""

from __future__ import annotations

import asyncio
import datetime
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from offboard.bench.law import controller_steps, ndo_steps, paper_sim

SCHEMA_VERSION = 1
DEFAULT_OUT = Path("runs") / "bench"


# -- the sections ------------------------------------------------------------------------------
def _physics(quick: bool) -> dict[str, float]:
    from offboard.bench.physics import run

    return {f"{case}_step_us": r["step_us"] for case, r in run(20_000 if quick else 200_000).items()}


def _mock_lockstep(quick: bool) -> dict[str, float]:
    from offboard.bench.mock import run

    r = run(2.0 if quick else 20.0)
    return {k: v for k, v in r.items() if k not in ("frame_ms",)}


def _daemon_lockstep(rate_hz: float, quick: bool) -> dict[str, Any]:
    from offboard.bench.daemon import bench_mission
    from offboard.demo import fly_mock

    run = asyncio.run(fly_mock("px4", bench_mission(1.0 if quick else None),
                               offboard_overrides=[({"daemon": {"rate_hz": rate_hz}}, "offboard bench")],
                               name="bench", command="offboard bench"))
    m = run.metrics
    return {"sim_s": m["sim_time_s"], "wall_s": m["wall_time_s"], "x_realtime": m["sim_time_s"] / m["wall_time_s"],
            "latency_p50_ms": m["latency_p50_ms"], "latency_p99_ms": m["latency_p99_ms"],
            "reason": m["reason"], "ok": m["ok"]}


def _daemon_realtime(rate_hz: float, flood_fps: float, quick: bool) -> dict[str, Any]:
    from offboard.bench.daemon import measure

    return asyncio.run(measure(rate_hz, flood_fps, hold_s=2.0 if quick else None))


def _mock_clients(rate_hz: float, quick: bool) -> dict[str, float]:
    from offboard.bench.clients import run

    return run(4, 2.0 if quick else 10.0, rate_hz)


def _timer_baseline(rate_hz: float, quick: bool) -> dict[str, float]:
    from offboard.bench.daemon import timer_baseline

    return asyncio.run(timer_baseline(rate_hz, 2.0 if quick else 10.0))


def _replay(quick: bool) -> dict[str, float]:
    from offboard.bench.replay import run

    r = run(2.0, 1) if quick else run(20.0, 5)
    return {k: v for k, v in r.items() if k != "rate_hz"}


def _dataflash_replay(quick: bool) -> dict[str, Any]:
    from offboard.bench.dataflash import run

    return run(1 if quick else 3)


# -- machine, memory ---------------------------------------------------------------------------
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "hardware", "processor\t: ")) and ":" in line:
                value = line.split(":", 1)[1].strip()
                if value and not value.isdigit():
                    return value
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0
    return {"cpu_model": _cpu_model(), "cores": os.cpu_count(), "cores_usable": usable,
            "arch": platform.machine(), "python": f"{platform.python_implementation()} {platform.python_version()}",
            "os": platform.platform(), "load_avg_1min_at_start": os.getloadavg()[0]}


def git_commit() -> dict[str, Any] | None:
    """The commit of the checkout this code runs from; None for an installed wheel (whose site-packages may
    well sit inside some other repository) or without git."""
    root = Path(__file__).resolve().parents[2]
    if not (root / "pyproject.toml").is_file():
        return None
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "modified_files": bool(dirty)}


def _rss_mib(who: int) -> float:
    kib = resource.getrusage(who).ru_maxrss  # KiB on Linux (bytes on macOS)
    return kib / (1024 * 1024) if sys.platform == "darwin" else kib / 1024


# -- the command -------------------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def run_bench(out_dir: Path | None = DEFAULT_OUT, quick: bool = False, realtime: bool = True,
              rate_hz: float = 250.0, flood_fps: float = 10_000.0,
              log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every section; print the table; write ``out_dir/bench.json`` (unless *out_dir* is None)."""
    started = datetime.datetime.now(datetime.UTC)
    doc: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION, "date_utc": started.isoformat(timespec="seconds"),
        "git": git_commit(), "machine": machine(), "quick": quick, "realtime": realtime,
        "settings": {"daemon_rate_hz": rate_hz, "flood_fps": flood_fps if realtime else None},
        "results": {}, "details": {}, "section_wall_s": {},
    }
    r = int(rate_hz)
    sections: list[tuple[str, Callable[[], dict[str, Any]]]] = [
        ("controller", lambda: controller_steps(quick)),
        ("ndo", lambda: ndo_steps(quick)),
        ("paper_sim", lambda: paper_sim(quick)),
        ("physics", lambda: _physics(quick)),
        ("mock_lockstep", lambda: _mock_lockstep(quick)),
        (f"daemon_lockstep_{r}hz", lambda: _daemon_lockstep(rate_hz, quick)),
    ]
    if realtime:
        sections += [(f"timer_baseline_{r}hz", lambda: _timer_baseline(rate_hz, quick)),
                     (f"daemon_realtime_{r}hz", lambda: _daemon_realtime(rate_hz, 0.0, quick)),
                     (f"daemon_flood_{r}hz", lambda: _daemon_realtime(rate_hz, flood_fps, quick)),
                     (f"mock_realtime_clients_{r}hz", lambda: _mock_clients(rate_hz, quick))]
    sections.append(("replay", lambda: _replay(quick)))
    sections.append(("dataflash_replay", lambda: _dataflash_replay(quick)))
    peak_after: dict[str, float] = {}
    for name, fn in sections:
        log(f"[bench] {name} ...")
        t0 = time.perf_counter()
        values = fn()
        doc["section_wall_s"][name] = time.perf_counter() - t0
        details = {}
        for key, v in values.items():
            if _is_number(v) and math.isfinite(v) and key not in ("rate_hz", "flood_fps_target"):
                doc["results"][f"{name}.{key}"] = float(v)
            else:
                details[key] = v
        if details:
            doc["details"][name] = details
        peak_after[name] = _rss_mib(resource.RUSAGE_SELF)
    res = doc["results"]
    res["memory.peak_rss_bench_process_mib"] = _rss_mib(resource.RUSAGE_SELF)
    for child in ("sitl_mock", "flooder"):
        peaks = [v for k, v in res.items() if k.startswith("daemon_") and k.endswith(f".{child}_peak_rss_mib")]
        if peaks:
            res[f"memory.peak_rss_{child}_process_mib"] = max(peaks)
    doc["details"]["memory"] = {
        "peak_rss_bench_process_mib": "ru_maxrss of this process (RUSAGE_SELF): the law, the simulations, "
                                      "the daemon (in real time too), the replays all run in it",
        "peak_rss_sitl_mock_process_mib": "VmHWM of the sitl-mock --speedup 1 subprocess of the real-time runs",
        "peak_rss_flooder_process_mib": "VmHWM of the junk flooder subprocess (python -m offboard.bench.flood)",
        "rusage_children_maxrss_mib": _rss_mib(resource.RUSAGE_CHILDREN),
        "rusage_children_note": "ru_maxrss of RUSAGE_CHILDREN is not used: on Linux a child's maxrss includes "
                                "the copy of this (large) process it was forked as before its exec",
        "peak_rss_bench_process_after_section_mib": peak_after}
    doc["machine"]["load_avg_1min_at_end"] = os.getloadavg()[0]
    doc["total_wall_s"] = (datetime.datetime.now(datetime.UTC) - started).total_seconds()
    log(format_table(doc))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "bench.json").write_text(json.dumps(doc, indent=2, default=str) + "\n")
        log(f"wrote {out_dir / 'bench.json'}")
    return doc


def format_table(doc: dict[str, Any]) -> str:
    m = doc["machine"]
    git = doc.get("git") or {}
    lines = [f"machine: {m['cpu_model']}, {m['cores']} cores, {m['python']}, {m['os']}",
             f"date: {doc['date_utc']}, commit {git.get('commit', 'unknown')[:12]}"
             f"{' (modified)' if git.get('modified_files') else ''}, load average {m['load_avg_1min_at_start']:.2f}"
             f"{' quick' if doc['quick'] else ''}"]
    width = max(len(k) for k in doc["results"])
    section = None
    for key, value in doc["results"].items():
        head = key.split(".", 1)[0]
        if head != section:
            section = head
            extra = doc["details"].get(head, {})
            note = f"  ({extra['reason']})" if "reason" in extra else ""
            lines.append(f"{head}{note}")
        lines.append(f"  {key.split('.', 1)[1].ljust(width)}  {value:12.3f}" if abs(value) < 1e5 else
                     f"  {key.split('.', 1)[1].ljust(width)}  {value:12.0f}")
    return "\n".join(lines)
