"""Process-level wiring of the daemon: signals, summary, exit codes (``offboard run``)."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
from contextlib import suppress
from pathlib import Path
from typing import Any

from offboard.conf import to_plain
from offboard.daemon.config import DaemonSettings
from offboard.daemon.daemon import DaemonError, DaemonResult, OffboardDaemon
from offboard.daemon.link import CommandTimeout, NoVehicle
from offboard.daemon.mission import Mission, mission_to_json
from offboard.recording.writer import Recorder


def install_signal_handlers(stop: asyncio.Event) -> None:
    """First SIGINT/SIGTERM: graceful stop (hand over, confirm, exit 0). Second: exit now."""
    loop = asyncio.get_running_loop()
    count = {"n": 0}

    def handler(signame: str) -> None:
        count["n"] += 1
        if count["n"] == 1:
            print(f"\n{signame}: handing the vehicle over, then exiting (again to force)", file=sys.stderr)
            stop.set()
        else:
            print(f"{signame} again: forced exit", file=sys.stderr)
            os._exit(130)

    for sig in (signal.SIGINT, signal.SIGTERM):
        with suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, handler, sig.name)


def format_summary(res: DaemonResult) -> str:
    lines = [f"autopilot: {res.autopilot}", f"result: {'ok' if res.ok else 'FAILED'} — {res.reason}",
             f"modes: {' → '.join(res.modes)}", f"landed: {res.landed}  disarmed: {res.disarmed}"]
    lp = res.loop

    def f(v: Any, unit: str) -> str:
        return "—" if v is None else f"{v:.2f} {unit}"

    lines.append(f"loop: {f(lp.get('loop_rate_hz'), 'Hz')}, jitter {f(lp.get('jitter_ms'), 'ms')}, "
                 f"telemetry→setpoint latency p50 {f(lp.get('latency_p50_ms'), 'ms')} / "
                 f"p99 {f(lp.get('latency_p99_ms'), 'ms')}")
    if lp.get("step_on_telemetry"):
        lines.append(f"      per sample p50 {f(lp.get('sample_latency_p50_ms'), 'ms')} / "
                     f"p99 {f(lp.get('sample_latency_p99_ms'), 'ms')}; steps on telemetry "
                     f"{lp.get('telemetry_steps', 0):.0f}, by the watchdog {lp.get('timer_steps', 0):.0f}")
    lines.append("events:")
    lines += [f"  {t:9.3f} s  {text}" for t, text in res.events]
    return "\n".join(lines)


async def run_daemon(settings: DaemonSettings, mission: Mission, url: str, *, lockstep: bool = False,
                     record: Path | None = None) -> int:
    stop = asyncio.Event()
    install_signal_handlers(stop)
    with contextlib.ExitStack() as stack:
        recorder = None
        if record is not None:
            record.parent.mkdir(parents=True, exist_ok=True)
            recorder = stack.enter_context(Recorder(record, config=to_plain(settings), metadata={
                "command": "offboard run", "url": url, "mission": mission.name,
                "mission_json": mission_to_json(mission)}))
            print(f"recording to {record}", file=sys.stderr)
        daemon = OffboardDaemon(settings, mission, url, lockstep=lockstep, stop=stop, recorder=recorder)
        return await _run(daemon, stop)


async def _run(daemon: OffboardDaemon, stop: asyncio.Event) -> int:
    try:
        res = await daemon.run()
    except (NoVehicle, ConnectionError) as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 1
    except (DaemonError, CommandTimeout) as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 1
    print(format_summary(res))
    if stop.is_set() and res.reason.startswith("stop requested"):
        return 0 if "NOT confirmed" not in " ".join(t for _, t in res.events) else 1
    return 0 if res.ok else 1
