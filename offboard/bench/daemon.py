"""Daemon loop benchmark in real time: rate, jitter, latency, late setpoints, CPU; optionally under a flood.

``python -m offboard.bench.daemon [--rates 100 250 500] [--flood-fps 10000] [--profile] [--out DIR]``.
For each loop rate the mock runs as a separate process (``sitl-mock --speedup 1``, so the daemon's
CPU time is its own), the daemon flies ``config/missions/hover-3m.yaml`` on the wall clock (not
lockstep), with ATTITUDE and LOCAL_POSITION_NED requested at the loop rate. The mock reports its
exact state (``estimator.model=ideal``), so every message carries a new sample: the benchmark
measures the daemon's loop, not the publication rate of an estimator (PX4 SIH's 125 Hz estimate
would leave every other tick of a 250 Hz loop without a new sample — a watchdog step by design).

* **latency**: per setpoint sent (``flying`` phase), the age of the newest telemetry it used: from
  that telemetry's receipt (its arrival in the event loop) to the send (the daemon's ``loop``
  statistics); **sample latency**: per complete new sample (attitude + position), from its arrival
  to the send of the first setpoint made from it;
* **lateness**: each setpoint's send time minus its scheduled time on the wall clock (a timer tick's
  time; with ``step_on_telemetry``, the watchdog's deadline: a telemetry step comes before it, so
  its lateness is negative); a setpoint is **late** when that exceeds one loop period (every
  streamed setpoint counts);
* with ``--flood-fps N`` a second process (:mod:`offboard.bench.flood`) sends N junk datagrams per
  second to the daemon's UDP port for the whole flight (MAVLink 2 frames from other system ids,
  unknown message ids, random bytes), and what it actually sent, the daemon's drop counters and
  the kernel's receive drops on the daemon's socket are reported beside the loop figures.
* ``--profile`` runs the daemon under cProfile and prints the top functions (cumulative CPU in
  the daemon process; the profiler's own overhead inflates the latencies of that run).

Numbers describe this machine only.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import cProfile
import dataclasses
import gc
import io
import json
import os
import pstats
import resource
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from offboard.bench.flood import peak_rss_mib
from offboard.clock import WallClock
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.mission import Hover, Mission, load_mission
from offboard.daemon.schedulers import LoopStats
from sitl_mock.testing import free_port


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _preempted() -> int:
    """Involuntary context switches of this process so far (the OS took the CPU away)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw


def _num(v: Any) -> float | None:
    return None if v is None else float(v)


def bench_mission(hold_s: float | None = None) -> Mission:
    """``hover-3m``, with its hover held *hold_s* instead of 15 s if given (a shorter flight)."""
    mission = load_mission("hover-3m")
    if hold_s is None:
        return mission
    segments = [dataclasses.replace(s, hold_s=hold_s) if isinstance(s, Hover) else s for s in mission.segments]
    return dataclasses.replace(mission, segments=type(mission.segments)(segments))


async def _start_flooder(port: int, flood_fps: float) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "offboard.bench.flood", "--target", f"127.0.0.1:{port}", "--rate-fps", str(flood_fps),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL)


async def _stop_flooder(proc: asyncio.subprocess.Process) -> dict[str, Any] | None:
    if proc.returncode is None:
        proc.terminate()
    out, _ = await asyncio.wait_for(proc.communicate(), 20)
    try:
        return json.loads(out.decode().strip().splitlines()[-1])  # type: ignore[no-any-return]
    except (ValueError, IndexError):
        return None


async def measure(rate_hz: float = 250.0, flood_fps: float = 0.0, hold_s: float | None = None,
                  profile: cProfile.Profile | None = None, sets: Sequence[str] = ()) -> dict[str, Any]:
    """One real-time flight of the daemon against ``sitl-mock --speedup 1`` (see the module docstring)."""
    p_vehicle, p_daemon = free_port(), free_port()
    mock = await asyncio.create_subprocess_exec(
        str(Path(sys.executable).parent / "sitl-mock"), "--udp-listen", f"127.0.0.1:{p_vehicle}", "--udp-send",
        f"127.0.0.1:{p_daemon}", "--speedup", "1", "--set", "estimator.model=ideal", stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.DEVNULL)
    flooder = await _start_flooder(p_daemon, flood_fps) if flood_fps > 0 else None
    flood: dict[str, Any] | None = None
    try:
        # The vehicle is named: with "the first autopilot heard", a junk HEARTBEAT could be taken for it.
        settings = load_daemon_settings(sets=[f"daemon.rate_hz={rate_hz}", "daemon.sysid=1", *sets])
        daemon = OffboardDaemon(settings, bench_mission(hold_s), f"udpin:127.0.0.1:{p_daemon}")
        pauses: list[float] = []
        gc_start = [0.0]

        def on_gc(phase: str, info: dict[str, Any]) -> None:
            if phase == "start":
                gc_start[0] = time.perf_counter()
            else:
                pauses.append(time.perf_counter() - gc_start[0])

        gc.callbacks.append(on_gc)
        cpu0, wall0, preempted0 = _cpu_s(), time.monotonic(), _preempted()
        if profile is not None:
            profile.enable()
        try:
            res = await daemon.run()
        finally:
            if profile is not None:
                profile.disable()
            gc.callbacks.remove(on_gc)
        cpu, wall, preempted = _cpu_s() - cpu0, time.monotonic() - wall0, _preempted() - preempted0
    finally:
        mock_rss = peak_rss_mib(mock.pid)
        if flooder is not None:
            flood = await _stop_flooder(flooder)
        mock.terminate()
        await asyncio.wait_for(mock.wait(), 10)
    lp = res.loop
    assert res.link_stats is not None
    ls = dataclasses.asdict(res.link_stats)
    late = daemon.stats.lateness_s
    conn = daemon.link.conn
    row: dict[str, Any] = {
        "rate_hz": rate_hz, "ok": res.ok, "reason": res.reason, "loop_rate_hz": lp.loop_rate_hz,
        "jitter_ms": lp.jitter_ms, "latency_p50_ms": lp.latency_p50_ms, "latency_p99_ms": lp.latency_p99_ms,
        "sample_latency_p50_ms": lp.sample_latency_p50_ms, "sample_latency_p99_ms": lp.sample_latency_p99_ms,
        "telemetry_steps_count": float(lp.telemetry_steps), "timer_steps_count": float(lp.timer_steps),
        "step_on_telemetry": lp.step_on_telemetry,
        "lateness_p99_ms": lp.lateness_p99_ms, "lateness_max_ms": lp.lateness_max_ms,
        "late_setpoints_count": _num(lp.late_setpoints), "setpoints_count": float(len(late)),
        # When the worst one was sent: seconds of streaming before it (setpoint index x period).
        "lateness_max_at_s": late.index(max(late)) * daemon.stats.period_s if late else None,
        "phase_locked": lp.phase_locked, "phase_shift_ms": lp.phase_shift_ms,
        "cpu_percent_of_one_core": 100.0 * cpu / wall, "wall_s": wall,
        "involuntary_context_switches_count": float(preempted), "load_avg_1min_at_end": os.getloadavg()[0],
        "datagrams_in_count": float(conn.transport.stats.chunks_in),
        "transport_dropped_count": float(ls.get("dropped_in", conn.transport.stats.dropped_in)),
        "codec_frames_ok_count": float(conn.codec.stats.frames_ok),
        "codec_frames_bad_count": float(conn.codec.stats.frames_bad),
        "codec_frames_unknown_id_count": float(conn.codec.stats.frames_unknown),
        "other_system_frames_count": float(ls.get("other_system", daemon.link.stats.other_system)),
        "kernel_socket_drops_count": _num(ls.get("kernel_drops")),
        "receive_queue_peak_count": _num(ls.get("queue_peak")),
        "gc_collections_count": float(len(pauses)), "gc_pause_max_ms": 1e3 * max(pauses) if pauses else None,
        "sitl_mock_peak_rss_mib": mock_rss, "flood_fps_target": flood_fps,
        "link_stats": {**{k: v for k, v in ls.items()
                          if k not in ("filtered_by_system", "codec_bad", "unknown_message_id")},
                       "unknown_message_ids": len(ls.get("unknown_message_id") or {}),
                       "filtered_systems": len(ls.get("filtered_by_system") or {}),
                       "codec_bad_top10": dict(collections.Counter(ls.get("codec_bad") or {}).most_common(10))},
    }
    if flood is not None:
        row.update({"flood_sent_frames_count": float(flood["sent_frames"]), "flood_sent_fps": flood["achieved_fps"],
                    "flood_sent_by_kind": flood["sent_by_kind"],
                    "flood_cpu_percent_of_one_core": 100.0 * flood["cpu_s"] / flood["elapsed_s"],
                    "flooder_peak_rss_mib": _num(flood.get("peak_rss_mib"))})
        if row["kernel_socket_drops_count"] is None:  # the daemon could not read it: the flooder's view
            row["kernel_socket_drops_count"] = _num(flood.get("target_socket_drops"))
    elif flood_fps > 0:
        row["flood_error"] = "the flooder reported nothing"
    return row


async def timer_baseline(rate_hz: float = 250.0, seconds: float = 10.0) -> dict[str, float]:
    """The control loop's schedule with nothing in it: an empty asyncio loop ticking at *rate_hz* the way
    the daemon's wall-clock loop does (``wall_next += period``, :meth:`WallClock.sleep_until`). Its
    lateness is what the machine (timer wake-ups, other processes) adds before the daemon does anything;
    compare the daemon's ``lateness_*`` and ``late_setpoints_count`` with it."""
    period, clock = 1.0 / rate_hz, WallClock()
    lateness: list[float] = []
    preempted0 = _preempted()
    wall_next = time.monotonic()
    for _ in range(max(1, round(seconds * rate_hz))):
        wall_next += period
        await clock.sleep_until(wall_next)
        lateness.append(time.monotonic() - wall_next)
    s = LoopStats(lateness_s=lateness, period_s=period).summary()
    return {"rate_hz": rate_hz, "ticks_count": float(len(lateness)),
            "lateness_p50_ms": 1e3 * statistics.median(lateness), "lateness_p99_ms": s.lateness_p99_ms or 0.0,
            "lateness_max_ms": s.lateness_max_ms or 0.0, "late_ticks_count": float(s.late_setpoints or 0),
            "involuntary_context_switches_count": float(_preempted() - preempted0)}


def run(rates: list[float], flood_fps: float = 0.0, hold_s: float | None = None,
        sets: Sequence[str] = ()) -> list[dict[str, Any]]:
    return [asyncio.run(measure(r, flood_fps, hold_s, sets=sets)) for r in rates]


def format_rows(rows: list[dict[str, Any]]) -> str:
    def f(v: Any, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    lines = [f"{'rate':>6} {'flood':>7} {'achieved':>9} {'jitter':>8} {'lat p50':>8} {'lat p99':>8} {'late p99':>8} "
             f"{'late max':>8} {'>1 period':>9} {'CPU':>6}  result"]
    for r in rows:
        lines.append(
            f"{r['rate_hz']:6.0f} {r['flood_fps_target']:6.0f}/s {f(r['loop_rate_hz'], '8.1f')}Hz "
            f"{f(r['jitter_ms'], '6.2f')}ms {f(r['latency_p50_ms'], '6.2f')}ms {f(r['latency_p99_ms'], '6.2f')}ms "
            f"{f(r['lateness_p99_ms'], '6.2f')}ms {f(r['lateness_max_ms'], '6.2f')}ms "
            f"{f(r['late_setpoints_count'], '9.0f')} {r['cpu_percent_of_one_core']:5.1f}%  {r['reason']}"
            + (f" (steps on telemetry / watchdog: {f(r.get('telemetry_steps_count'), '.0f')} / "
               f"{f(r.get('timer_steps_count'), '.0f')}; per-sample latency p50 / p99 "
               f"{f(r.get('sample_latency_p50_ms'), '.2f')} / {f(r.get('sample_latency_p99_ms'), '.2f')} ms)"
               if r.get("step_on_telemetry") else f" (phase locked: {r.get('phase_locked')})"))
        if "flood_sent_fps" in r:
            lines.append(f"       flood sent {r['flood_sent_fps']:.0f} frames/s {r['flood_sent_by_kind']}; "
                         f"flooder CPU {r['flood_cpu_percent_of_one_core']:.0f}%")
        lines.append(f"       daemon: datagrams in {r['datagrams_in_count']:.0f}, queue drops "
                     f"{r['transport_dropped_count']:.0f}, kernel drops {f(r['kernel_socket_drops_count'], '.0f')}, "
                     f"queue peak {f(r['receive_queue_peak_count'], '.0f')}, bad frames "
                     f"{r['codec_frames_bad_count']:.0f}, unknown ids {r['codec_frames_unknown_id_count']:.0f}, "
                     f"other-system frames {r['other_system_frames_count']:.0f}")
        lines.append(f"       GC: {r['gc_collections_count']:.0f} collections, longest "
                     f"{f(r['gc_pause_max_ms'], '.2f')} ms; "
                     f"preempted {r['involuntary_context_switches_count']:.0f} times; machine load average "
                     f"{r['load_avg_1min_at_end']:.2f} at the end")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0, 500.0])
    ap.add_argument("--flood-fps", type=float, default=0.0, help="junk datagrams per second at the daemon's port")
    ap.add_argument("--hold-s", type=float, help="hover this long instead of hover-3m's 15 s")
    ap.add_argument("--profile", action="store_true", help="profile the daemon (one rate) and print the top functions")
    ap.add_argument("--set", dest="sets", metavar="K=V", action="append", default=[],
                    help="daemon setting override, e.g. --set daemon.phase_lock=false")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if args.profile:
        prof = cProfile.Profile()
        rows = [asyncio.run(measure(args.rates[0], args.flood_fps, args.hold_s, profile=prof, sets=args.sets))]
    else:
        rows = run(args.rates, args.flood_fps, args.hold_s, sets=args.sets)
    print(format_rows(rows))
    base = asyncio.run(timer_baseline(args.rates[0], 10.0))
    print(f"empty {base['rate_hz']:.0f} Hz asyncio loop on this machine (10 s): lateness p50/p99/max "
          f"{base['lateness_p50_ms']:.2f}/{base['lateness_p99_ms']:.2f}/{base['lateness_max_ms']:.2f} ms, "
          f"{base['late_ticks_count']:.0f} of {base['ticks_count']:.0f} ticks late by more than one period")
    if args.profile:
        out = io.StringIO()
        stats = pstats.Stats(prof, stream=out)
        stats.sort_stats("tottime").print_stats(30)
        stats.sort_stats("cumulative").print_stats(40)
        print(out.getvalue())
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "daemon_bench.json").write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
