"""``offboard demo``: the daemon flies the paper's hover scenario against the embedded mock vehicle.

The mock (``sitl_mock``) runs in-process in lockstep; the daemon talks to it through its usual
:class:`~offboard.mavlink.connection.MavConnection` over an in-process link (``mem:NAME``, the
same MAVLink bytes and codec as over UDP, without the sockets) — or, with ``link="udp"``, over real
loopback UDP on free ports, exactly as it would to PX4 SITL (14580/14540). Both are the code path
of ``offboard run`` and give the same flight frame for frame. Simulated time advances only as fast
as the daemon grants it, so the flight is deterministic and runs many times faster than real time.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from offboard.conf import ConfigError, Layers, read_yaml, to_plain
from offboard.daemon.config import DaemonSettings, load_daemon_settings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.mission import Hover, Mission, load_mission, mission_to_json
from offboard.daemon.outcome import DaemonResult
from offboard.mavlink.memory import fresh_name
from offboard.metrics import flight_metrics
from offboard.plots import plots_available, write_figures
from offboard.recording.writer import Recorder
from offboard.scenario import CONFIG_DIR
from sitl_mock.config import MockConfig, load_mock_config
from sitl_mock.disturbances import DisturbanceSet
from sitl_mock.testing import free_port
from sitl_mock.vehicle import MockVehicle

DEFAULT_DEMO = CONFIG_DIR / "scenarios" / "demo.yaml"
#: How the daemon and the in-process mock are linked (:func:`fly_mock`).
LinkKind = Literal["memory", "udp"]


@dataclass
class DemoRun:
    metrics: dict[str, Any]
    result: DaemonResult
    mock: MockVehicle
    settings: DaemonSettings
    mock_config: MockConfig
    wall_time_s: float
    mission: Mission | None = None
    #: The mission runner's log: (vehicle time, "segment N (kind) started" / "reached" / "done").
    mission_log: list[tuple[float, str]] = field(default_factory=list)


def _sections(scenario: str | Path | None, sets: list[str]) -> tuple[Layers, str]:
    path = Path(scenario) if scenario else DEFAULT_DEMO
    layers = Layers().add(read_yaml(path), str(path)).add_sets(sets)
    unknown = set(layers.data) - {"name", "description", "mission", "mock", "offboard"}
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(f"{layers.source_of(key)}: {key}: unknown key (known: name, description, mission, "
                          "mock, offboard)")
    return layers, str(path)


async def run_demo(personality: str = "px4", scenario: str | Path | None = None, sets: list[str] | None = None,
                   lockstep: bool = True,
                   during: Callable[[OffboardDaemon, MockVehicle, int | None], Awaitable[None]] | None = None,
                   record: Path | None = None, link: LinkKind | None = None) -> DemoRun:
    """Fly the demo. *during* (tests) runs beside the flight with the daemon, the mock and its UDP port
    (None on an in-memory link); *link* as in :func:`fly_mock`."""
    layers, source = _sections(scenario, list(sets or []))
    mission = load_mission(str(layers.get("mission", "paper-hover")))
    return await fly_mock(personality, mission, mock_overrides=[(layers.get("mock", {}) or {}, source)],
                          offboard_overrides=[(layers.get("offboard", {}) or {}, source)],
                          name=str(layers.get("name", "demo")), lockstep=lockstep, during=during, record=record,
                          link=link)


#: The tuning profile for a mock that reports its exact truth (config/controllers/tuning/).
EXACT_TELEMETRY_TUNING = "exact-telemetry"


def exact_telemetry_tuning(mock_cfg: MockConfig) -> list[tuple[dict[str, Any], str]]:
    """The daemon layer that selects the exact-telemetry tuning when the mock reports exact truth
    (``estimator.model: ideal``), under the scenario's own ``offboard`` overrides: the daemon's
    defaults are tuned for real autopilots and their estimates, which the ideal mock is not."""
    if mock_cfg.estimator.model != "ideal":
        return []
    return [({"tuning": EXACT_TELEMETRY_TUNING}, "the embedded mock reports exact truth (estimator.model: ideal)")]


async def fly_mock(personality: str, mission: Mission,
                   mock_overrides: Sequence[tuple[Mapping[str, Any], str]] = (),
                   offboard_overrides: Sequence[tuple[Mapping[str, Any], str]] = (),
                   name: str = "demo", lockstep: bool = True,
                   during: Callable[[OffboardDaemon, MockVehicle, int | None], Awaitable[None]] | None = None,
                   record: Path | None = None, command: str = "offboard demo",
                   link: LinkKind | None = None,
                   after: Callable[[OffboardDaemon, MockVehicle, int | None], Awaitable[None]] | None = None,
                   ) -> DemoRun:
    """The daemon flies *mission* against the in-process mock (the one code path of ``offboard demo``
    and ``offboard hil run``). *mock_overrides* / *offboard_overrides* are (mapping, source) layers on
    the mock's configuration and the daemon's settings. *link*: ``memory`` (the default in lockstep:
    an in-process ``mem:`` link, :mod:`offboard.mavlink.memory`) or ``udp`` (free loopback UDP ports,
    as to PX4 SITL; the default on the wall clock, and for tests that speak to either side by UDP):
    the same bytes through the same codec, the same flight frame for frame. *during* runs beside the
    flight (cancelled when it ends); *after* once it ended, however it ended, while the mock still runs
    (both get the mock's UDP port, None on a memory link)."""
    kind = link or ("memory" if lockstep else "udp")
    if kind == "memory":
        link_name = fresh_name("flight")
        p_vehicle: int | None = None
        link_cfg: dict[str, Any] = {"udp_listen": None, "udp_send": None, "tcp": None, "memory": link_name}
        url, remotes = f"mem:{link_name}", ()
    else:
        p_vehicle, p_client = free_port(), free_port()
        link_cfg = {"udp_listen": f"127.0.0.1:{p_vehicle}", "udp_send": f"127.0.0.1:{p_client}", "tcp": None,
                    "memory": None}
        url, remotes = f"udpin:127.0.0.1:{p_client}", (("127.0.0.1", p_vehicle),)
    time_cfg = {"lockstep": lockstep, "hold_until_first_grant": lockstep, "speedup": 1e9 if lockstep else 1.0}
    mock_cfg = load_mock_config(personality, overrides=[*mock_overrides,
                                                        ({"link": link_cfg, "time": time_cfg}, command)])
    settings = load_daemon_settings(overrides=[*exact_telemetry_tuning(mock_cfg), *offboard_overrides])
    wall0 = time.monotonic()
    with contextlib.ExitStack() as stack:
        recorder = None
        if record is not None:
            record.parent.mkdir(parents=True, exist_ok=True)
            recorder = stack.enter_context(Recorder(record, config=to_plain(settings), metadata={
                "command": command, "personality": personality, "mission": mission.name,
                "mission_json": mission_to_json(mission),
                "mock_config": json.dumps(to_plain(mock_cfg), default=str)}))
        daemon = OffboardDaemon(settings, mission, url, lockstep=lockstep, remotes=remotes, recorder=recorder)
        task = asyncio.get_running_loop().create_task(daemon.run(), name="daemon")
        await daemon.link_open.wait()  # the vehicle's first frames must find our socket open
        # The daemon is the mock's only controller: while its task runs, a missed lockstep timeout
        # is a stalled process (loaded machine, Dask worker thread), never a reason to free-run.
        async with MockVehicle(mock_cfg, controller_alive=lambda: not task.done()) as mock:
            side = asyncio.get_running_loop().create_task(during(daemon, mock, p_vehicle)) if during else None
            try:
                result = await task
            finally:
                if side is not None:
                    side.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await side
                if after is not None:
                    if not task.done():  # interrupted: the daemon's socket closes before anything else talks
                        task.cancel()
                        with contextlib.suppress(asyncio.CancelledError, Exception):
                            await task
                    await after(daemon, mock, p_vehicle)
    wall = time.monotonic() - wall0
    series = {k: np.asarray(v, dtype=float) for k, v in result.record.rows.items()}
    metrics: dict[str, Any] = {"scenario": name, "personality": personality,
                               "variant": settings.controller.variant}
    if series:
        d_true = true_disturbance(mock_cfg.disturbance, series["t_s"])
        series.update({f"d_{c}": v for c, v in d_true.items()})
        result.record.rows.update({f"d_{c}": list(v) for c, v in d_true.items()})
        metrics.update(first_hover_metrics(series, mission, result.offboard_start_s, settings, d_true=d_true,
                                           observer_start_s=result.law_start_s))
    metrics.update({
        "ok": result.ok, "reason": result.reason,
        "loop_rate_hz": result.loop.ticks / max(mock.sim_time_s, 1e-9),
        "loop_rate_wall_hz": result.loop.loop_rate_hz,
        "latency_p50_ms": result.loop.latency_p50_ms, "latency_p99_ms": result.loop.latency_p99_ms,
        "mode_changes": result.modes, "landed": bool(mock.truth.landed if hasattr(mock.truth, "landed") else
                                                     result.landed),
        "disarmed": not mock.armed, "sim_time_s": mock.sim_time_s, "wall_time_s": wall,
        "events": [f"{t:.3f} {e}" for t, e in result.events],
    })
    return DemoRun(metrics, result, mock, settings, mock_cfg, wall, mission=mission,
                   mission_log=list(daemon.runner.log))


def true_disturbance(models: Any, t_s: np.ndarray) -> dict[str, np.ndarray]:
    """The mock's injected disturbance (its ``disturbance`` models, ENU m/s²) at the times *t_s*, per channel."""
    dist = DisturbanceSet(models)
    rows = [dist.at(t) for t in t_s]
    return {c: np.array([row[i] for row in rows], dtype=float) for i, c in enumerate(("x", "y", "z"))}


def first_hover_metrics(series: dict[str, np.ndarray], mission: Mission, offboard_start_s: float | None,
                        settings: DaemonSettings, d_true: dict[str, np.ndarray] | None = None,
                        settle_tol_m: float | None = None, observer_start_s: float | None = None) -> dict[str, Any]:
    """:func:`offboard.metrics.flight_metrics` of the mission's first hover point (the demo's metrics: settle
    from the switch into offboard, within *settle_tol_m*, default 5 cm); {} without a hover segment, rows or
    an offboard start. *d_true* (the mock's true disturbance) adds the observer's error against it, from 5 s
    after *observer_start_s* (the law's start: ``DaemonResult.law_start_s``; default the offboard start)."""
    hover = next((s for s in mission.segments if isinstance(s, Hover)), None)
    if not series or hover is None or offboard_start_s is None:
        return {}
    extra = {} if settle_tol_m is None else {"settle_tol_m": settle_tol_m}
    return flight_metrics(series, hover.target_enu_m, hover.yaw_rad, offboard_start_s, d_true=d_true,
                          max_tilt_limit_rad=settings.controller.limits.max_tilt_rad, t_observer_s=observer_start_s,
                          **extra)


def write_demo_outputs(run: DemoRun, out_dir: Path, figures: bool = True) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(run.metrics, indent=2, default=str) + "\n")
    series = {k: np.asarray(v, dtype=float) for k, v in run.result.record.rows.items()}
    if series:
        np.savez_compressed(out_dir / "series.npz", **series)
        if figures and plots_available():
            write_figures(series, out_dir, title=f"(demo, {run.metrics['personality']})")


def format_demo(m: dict[str, Any]) -> str:
    def f(key: str, scale: float = 1.0, unit: str = "", digits: int = 2) -> str:
        v = m.get(key)
        return "—" if v is None else f"{v * scale:.{digits}f}{unit}"

    return "\n".join([
        f"demo ({m['personality']}, {m['variant']}): {'ok' if m.get('ok') else 'FAILED'} — {m.get('reason')}",
        f"  modes: {' → '.join(m.get('mode_changes', []))}",
        f"  settle (5 cm) after offboard: {f('settle_time_s', unit=' s')}",
        f"  RMS hover error, last 10 s: {f('rms_position_error_m', 1e3, ' mm')}   "
        f"final yaw error: {f('final_yaw_error_rad', 1e3, ' mrad')}",
        f"  max tilt: {f('max_tilt_rad', 57.29578, '°', 1)} (commanded {f('max_commanded_tilt_rad', 57.29578, '°', 1)})"
        f"   thrust: {f('thrust_norm_min', digits=3)}..{f('thrust_norm_max', digits=3)}",
        f"  landed: {m.get('landed')}  disarmed: {m.get('disarmed')}",
        f"  loop: {f('loop_rate_hz', unit=' Hz', digits=1)} (vehicle time), latency p50/p99 "
        f"{f('latency_p50_ms', unit=' ms', digits=3)} / {f('latency_p99_ms', unit=' ms', digits=3)}",
        f"  simulated {f('sim_time_s', unit=' s', digits=1)} in {f('wall_time_s', unit=' s', digits=1)} wall",
    ])


def main_demo(personality: str, scenario: str | None, sets: list[str], out: Path, figures: bool = True) -> int:
    run = asyncio.run(run_demo(personality, scenario, sets, record=out / "flight.mcap"))
    write_demo_outputs(run, out, figures)
    print(format_demo(run.metrics))
    print(f"\nwrote {out}/")
    return 0 if run.metrics.get("ok") and run.metrics.get("disarmed") else 1
