"""``offboard bench``: every speed measurement of the project in one command, written to ``bench.json``.

Sections (each one the function its own benchmark module runs, so there is one code path):

* ``controller`` / ``ndo``: one step of the control law (robust, paper, PID; torque and rate output)
  and of the disturbance observer, µs (median over repetitions, ``time.perf_counter``);
* ``paper_sim``: the 30 s paper scenario at 1 kHz (:func:`offboard.simulate.simulate`), wall time;
* ``physics``: one 6-DOF step of the mock (:mod:`sitl_mock.bench_physics`), µs;
* ``mock_lockstep``: the mock in lockstep alone / with a trivial controller over UDP / free-running
  (:mod:`sitl_mock.bench_mock`), as multiples of real time;
* ``daemon_lockstep_<R>hz``: the daemon (the NDO-SBC law) flying ``hover-3m`` against the in-process
  mock in lockstep (``offboard demo``'s code path): the closed loop's real-time factor;
* ``timer_baseline_<R>hz``: an empty asyncio loop on the daemon's schedule: the lateness the machine
  itself adds (timer wake-ups, other processes), to read the daemon's lateness against;
* ``daemon_realtime_<R>hz`` and ``daemon_flood_<R>hz``: the daemon at R Hz on the wall clock against
  ``sitl-mock --speedup 1`` in a subprocess, without and with a junk flooder process
  (:mod:`offboard.daemon.bench`, :mod:`offboard.bench_flood`): loop rate, jitter, telemetry→setpoint
  latency, setpoint lateness and late setpoints, CPU, drop counters (skipped with ``--no-realtime``);
* ``mock_realtime_clients_<R>hz``: ``sitl-mock --speedup 1`` with 1 and with 4 UDP peers, ATTITUDE
  at R Hz: worst peer's rate, arrival-interval p50 / p99 / max, simulated / wall time, missed samples
  (:mod:`sitl_mock.bench_clients`; skipped with ``--no-realtime``);
* ``replay``: replay throughput of a 250 Hz recording (:mod:`offboard.replay.bench`);
* ``dataflash_replay``: ``offboard replay`` of ArduPilot's DataFlash log of the real ArduCopter SITL
  session (``../shared/sitl/ardupilot-hil-session.BIN``; the synthetic one when absent), with
  OUT.mcap + replay.json: the log's duration over the wall time and over the CPU time;
* ``memory``: peak resident set size of this process (``ru_maxrss``; everything in-process: the law,
  the simulations, the daemon, the replays), its peak after each section, and the peaks of the
  ``sitl-mock`` and flooder subprocesses (``VmHWM`` from ``/proc``: a child's ``ru_maxrss`` would
  include the copy of this process it was forked as).

Numbers describe the machine they ran on (``machine`` in bench.json); they belong in the README
with the machine named, never in a pass/fail test.
"""

from __future__ import annotations

import asyncio
import datetime
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from offboard.control import make_controller
from offboard.control.ndo import DisturbanceObserver
from offboard.control.types import Reference, VehicleState
from offboard.scenario import load_scenario
from offboard.simulate import simulate

SCHEMA_VERSION = 1
DEFAULT_OUT = Path("runs") / "bench"


def _per_call_us(fn: Any, n: int, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(samples)


def controller_step_us(variant: str, output: str, n: int, repeats: int) -> float:
    sc = load_scenario(sets=[f"controller.variant={variant}"])
    ctrl = make_controller(sc.controller, output=output)  # type: ignore[arg-type]
    state = VehicleState((4.9, 5.1, 9.9), (0.1, -0.1, 0.05), (0.02, -0.01, 0.09), (0.1, 0.0, -0.1))
    ref = Reference((5.0, 5.0, 10.0), 0.1)
    clock = [0.0]

    def step() -> None:
        clock[0] += 0.001
        ctrl.step(clock[0], state, ref)

    return _per_call_us(step, n, repeats)


def ndo_step_us(n: int, repeats: int) -> float:
    obs = DisturbanceObserver(10.0)
    v = [0.0]

    def step() -> None:
        v[0] += 1e-4
        obs.update(v[0], 0.001)
        obs.applied(0.5)

    return _per_call_us(step, n, repeats)


# -- the sections ------------------------------------------------------------------------------
def _controller(quick: bool) -> dict[str, float]:
    n, repeats = (2000, 3) if quick else (20000, 5)
    return {f"{variant}_{output}_step_us": controller_step_us(variant, output, n, repeats)
            for variant in ("robust", "paper", "pid") for output in ("torque", "rates")}


def _ndo(quick: bool) -> dict[str, float]:
    n, repeats = (2000, 3) if quick else (20000, 5)
    return {"step_us": ndo_step_us(n * 5, repeats)}


def _paper_sim(quick: bool) -> dict[str, float]:
    walls = [simulate(load_scenario()).wall_time_s for _ in range(1 if quick else 3)]
    return {"sim_s": 30.0, "wall_s": min(walls), "x_realtime": 30.0 / min(walls)}


def _physics(quick: bool) -> dict[str, float]:
    from sitl_mock.bench_physics import run

    return {f"{case}_step_us": r["step_us"] for case, r in run(20_000 if quick else 200_000).items()}


def _mock_lockstep(quick: bool) -> dict[str, float]:
    from sitl_mock.bench_mock import run

    r = run(2.0 if quick else 20.0)
    return {k: v for k, v in r.items() if k not in ("frame_ms",)}


def _daemon_lockstep(rate_hz: float, quick: bool) -> dict[str, Any]:
    from offboard.daemon.bench import bench_mission
    from offboard.demo import fly_mock

    run = asyncio.run(fly_mock("px4", bench_mission(1.0 if quick else None),
                               offboard_overrides=[({"daemon": {"rate_hz": rate_hz}}, "offboard bench")],
                               name="bench", command="offboard bench"))
    m = run.metrics
    return {"sim_s": m["sim_time_s"], "wall_s": m["wall_time_s"], "x_realtime": m["sim_time_s"] / m["wall_time_s"],
            "latency_p50_ms": m["latency_p50_ms"], "latency_p99_ms": m["latency_p99_ms"],
            "reason": m["reason"], "ok": m["ok"]}


def _daemon_realtime(rate_hz: float, flood_fps: float, quick: bool) -> dict[str, Any]:
    from offboard.daemon.bench import measure

    return asyncio.run(measure(rate_hz, flood_fps, hold_s=2.0 if quick else None))


def _mock_clients(rate_hz: float, quick: bool) -> dict[str, float]:
    from sitl_mock.bench_clients import run

    return run(4, 2.0 if quick else 10.0, rate_hz)


def _timer_baseline(rate_hz: float, quick: bool) -> dict[str, float]:
    from offboard.daemon.bench import timer_baseline

    return asyncio.run(timer_baseline(rate_hz, 2.0 if quick else 10.0))


def _replay(quick: bool) -> dict[str, float]:
    from offboard.replay.bench import run

    r = run(2.0, 1) if quick else run(20.0, 5)
    return {k: v for k, v in r.items() if k != "rate_hz"}


def _dataflash_replay(quick: bool) -> dict[str, Any]:
    import tempfile

    from offboard.replay import run_replay
    from offboard.replay.synthetic_dataflash import write_synthetic_dataflash

    real = Path(__file__).resolve().parents[2] / "shared" / "sitl" / "ardupilot-hil-session.BIN"
    with tempfile.TemporaryDirectory() as d:
        log = real
        if not real.exists():
            log = Path(d) / "synthetic.bin"
            write_synthetic_dataflash(log, duration_s=60.0, gap=(-1.0, -1.0))
        runs = []
        for k in range(1 if quick else 3):
            t0, c0 = time.perf_counter(), time.process_time()
            r = run_replay(log, out=Path(d) / f"r{k}" / "replay.mcap")
            runs.append((time.perf_counter() - t0, time.process_time() - c0))
        wall, cpu = statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)
    return {"x_realtime": r["duration_s"] / wall, "cpu_x_realtime": r["duration_s"] / cpu,
            "source": f"{log.name}: {r['duration_s']:.1f} s of log, {r['states']} states; median wall {wall:.2f} s, "
                      f"CPU {cpu:.2f} s"}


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
    root = Path(__file__).resolve().parents[1]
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
        ("controller", lambda: _controller(quick)),
        ("ndo", lambda: _ndo(quick)),
        ("paper_sim", lambda: _paper_sim(quick)),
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
        "peak_rss_flooder_process_mib": "VmHWM of the junk flooder subprocess (python -m offboard.bench_flood)",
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
