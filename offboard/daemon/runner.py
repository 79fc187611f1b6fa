"""Process-level wiring of the daemon: signals, summary, exit codes (``offboard run``)."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
from collections.abc import Awaitable, Callable
from contextlib import suppress
from pathlib import Path
from typing import Any

from offboard.conf import to_plain
from offboard.daemon.config import DaemonSettings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.legs import Leg, SourceLeg, TakeoffLeg
from offboard.daemon.link import CommandTimeout, NoVehicle
from offboard.daemon.mission import Mission, mission_to_json
from offboard.daemon.outcome import DaemonResult, LoopSummary
from offboard.daemon.reference_link import ReferenceLink
from offboard.daemon.reference_stream import StreamSource
from offboard.daemon.sequencing import DaemonError
from offboard.recording.writer import Recorder
from offboard.trajectory.limits import Limits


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
    lp: LoopSummary = res.loop

    def f(v: Any, unit: str) -> str:
        return "—" if v is None else f"{v:.2f} {unit}"

    lines.append(f"loop: {f(lp.loop_rate_hz, 'Hz')}, jitter {f(lp.jitter_ms, 'ms')}, "
                 f"telemetry→setpoint latency p50 {f(lp.latency_p50_ms, 'ms')} / "
                 f"p99 {f(lp.latency_p99_ms, 'ms')}")
    if lp.step_on_telemetry:
        lines.append(f"      per sample p50 {f(lp.sample_latency_p50_ms, 'ms')} / "
                     f"p99 {f(lp.sample_latency_p99_ms, 'ms')}; steps on telemetry "
                     f"{lp.telemetry_steps}, by the watchdog {lp.timer_steps}")
    lines.append("events:")
    lines += [f"  {t:9.3f} s  {text}" for t, text in res.events]
    return "\n".join(lines)


async def run_daemon(settings: DaemonSettings, mission: Mission | None, url: str, *, lockstep: bool = False,
                     record: Path | None = None, reference: str | None = None) -> int:
    """``offboard run``: fly *mission* after the take-off — or, with *reference* (a URL), whatever a
    planner streams on that link (:mod:`offboard.daemon.reference_link`) — and hand the vehicle back."""
    stop = asyncio.Event()
    install_signal_handlers(stop)
    with contextlib.ExitStack() as stack:
        recorder = None
        if record is not None:
            record.parent.mkdir(parents=True, exist_ok=True)
            meta = {"command": "offboard run", "url": url}
            if mission is not None:
                meta |= {"mission": mission.name, "mission_json": mission_to_json(mission)}
            if reference is not None:
                meta["reference_url"] = reference
            recorder = stack.enter_context(Recorder(record, config=to_plain(settings), metadata=meta))
            print(f"recording to {record}", file=sys.stderr)
        if reference is None:
            daemon = OffboardDaemon(settings, mission, url, lockstep=lockstep, stop=stop, recorder=recorder)
            return await _run(daemon)
        return await _run_with_reference(settings, url, reference, lockstep, stop, recorder)


async def _run_with_reference(settings: DaemonSettings, url: str, reference: str, lockstep: bool,
                              stop: asyncio.Event, recorder: Recorder | None) -> int:
    """The take-off, then the live stream (never done by itself: a signal, the planner's NAV_LAND or a
    safety stop ends it)."""
    cfg = settings.daemon
    rs = cfg.reference_stream
    source = StreamSource(Limits.from_settings(settings), timeout_s=rs.timeout_s, extrapolate_s=rs.extrapolate_s)
    legs: list[Leg] = [TakeoffLeg(cfg.takeoff_altitude_m, cfg.takeoff_timeout_s, then="flying the reference stream"),
                       SourceLeg(source, name="reference stream")]
    daemon = OffboardDaemon(settings, None, url, lockstep=lockstep, stop=stop, recorder=recorder, legs=legs)
    try:
        link = ReferenceLink(reference, source, daemon)
        await link.__aenter__()
    except OSError as exc:
        print(f"offboard: error: the reference link {reference}: {exc}", file=sys.stderr)
        return 1
    return await _run(daemon, before_summary=lambda: link.__aexit__(None, None, None))


async def _run(daemon: OffboardDaemon, before_summary: Callable[[], Awaitable[Any]] | None = None) -> int:
    """The exit code: 0 for a completed mission or a confirmed hand-over after a signal
    (:attr:`DaemonResult.ok`), 1 otherwise. *before_summary*: closed once the flight is over, before its
    events are printed (a reference link logs its counts)."""
    try:
        res = await daemon.run()
    except (NoVehicle, ConnectionError) as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 1
    except (DaemonError, CommandTimeout) as exc:
        print(f"offboard: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if before_summary is not None:
            await before_summary()
    print(format_summary(res))
    return 0 if res.ok else 1
