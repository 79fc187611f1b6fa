"""The wall-clock loop that steps the law on each complete new sample, with the timer as its
watchdog (offboard/daemon/schedulers.py, ``daemon.step_on_telemetry``; issue 12 part 4).

Real time against the in-process mock (``sitl-mock --speedup 1``'s code), a short mission. These
tests check what the loop did — which ticks came from telemetry, which from the watchdog, that the
recording replays exactly — never how fast: speed is `offboard bench`'s (docs/links.md).
"""

from __future__ import annotations

import asyncio
import dataclasses
import socket
from pathlib import Path
from typing import Any

import pytest

from offboard.daemon.mission import Hover, Mission, load_mission
from offboard.daemon.outcome import StopCause
from offboard.daemon.schedulers import WATCHDOG_PERIODS, _newer
from offboard.demo import fly_mock
from offboard.mavlink.connection import MavConnection
from offboard.recording import McapRecording
from offboard.replay.mcap_replay import replay_recording
from sitl_mock.testing import free_port


def _short_mission() -> Mission:
    """Take off, hover 0.5 s at 3 m, hand over to Hold (no landing): ~10 s of real time."""
    m = load_mission("hover-3m")
    segs = [dataclasses.replace(s, hold_s=0.5) if isinstance(s, Hover) else s for s in m.segments]
    return dataclasses.replace(m, segments=type(m.segments)(segs), land_at_end=False)


def test_a_complete_new_sample_needs_both_parts_newer() -> None:
    used = (0, 10, 10)
    assert not _newer((0, 11, 10), used) and not _newer((0, 10, 11), used)
    assert _newer((0, 11, 11), used) and _newer((1, 0, 0), used)  # a reboot restarts the counts


@pytest.mark.slow
@pytest.mark.parametrize("personality", ["px4", "ardupilot"])
async def test_real_time_flight_steps_on_telemetry_and_replays_exactly(tmp_path: Path, personality: str) -> None:
    path = tmp_path / "flight.mcap"
    run = await fly_mock(personality, _short_mission(), lockstep=False, record=path,
                         offboard_overrides=[({"daemon": {"rate_hz": 100.0}}, "test")])
    res = run.result
    assert res.stop.cause is StopCause.MISSION_COMPLETE and res.ok, res.events[-8:]
    lp = res.loop
    assert lp.step_on_telemetry is True and lp.phase_locked is None
    assert lp.telemetry_steps + lp.timer_steps == lp.ticks
    assert lp.sample_latency_p50_ms is not None and lp.latency_p50_ms is not None
    rec = McapRecording(path)
    ticks = [m.data for m in rec.messages(["/daemon/tick"])]
    triggers = [d.get("trigger") for d in ticks]
    assert set(triggers) <= {"telemetry", "timer"} and triggers.count("telemetry") == lp.telemetry_steps
    # Flying, with ATTITUDE + LOCAL_POSITION_NED at the loop rate, nearly every tick is a telemetry
    # step; the watchdog only fills gaps longer than 1.5 periods (a late sample, a loaded machine).
    # (Before ArduPilot's EKF has a position there is no complete sample: the watchdog does it all.)
    flying = [d.get("trigger") for d in ticks if d["phase"] == "flying"]
    assert len(flying) > 300 and flying.count("telemetry") > 0.8 * len(flying)
    chunks = list(rec.messages(["/mavlink/in"]))
    assert chunks and all("t_mono_s" in m.data for m in chunks)  # wall-clock receive times, for analysis
    # The ticks came at the telemetry's moments, not on a grid: the replay follows them exactly.
    report = replay_recording(path)
    assert report["compared_setpoints"] > 200 and report["max_abs_setpoint_diff"] == 0.0, report


@pytest.mark.slow
async def test_the_watchdog_keeps_the_setpoints_going_when_telemetry_stops(tmp_path: Path) -> None:
    """0.2 s without telemetry mid-hover (shorter than stale_after_s, so the law flies on): the
    watchdog steps the law on the state it has, one period apart, until samples come again."""
    mission = _short_mission()
    mission = dataclasses.replace(mission, segments=type(mission.segments)(
        [dataclasses.replace(s, hold_s=3.0) for s in mission.segments]))
    run = await fly_mock("px4", mission, lockstep=False,
                         mock_overrides=[({"faults": {"outbound": {"blackout_s": [[8.0, 8.2]]}}}, "test")])
    res = run.result
    assert res.stop.cause is StopCause.MISSION_COMPLETE and res.ok, res.events[-8:]
    assert run.mock.counters.faults_outbound.blacked_out > 10
    # 0.2 s at 100 Hz: ~19 watchdog steps (the first 1.5 periods after the last sample, then 1 each).
    assert res.loop.timer_steps >= 0.2 / 0.01 - WATCHDOG_PERIODS - 3, res.loop


async def test_tcp_links_send_without_nagle() -> None:
    """Both ends of the project's TCP transport have TCP_NODELAY (asyncio sets it; checked, since
    a held-back setpoint would be latency the loop cannot see)."""
    port = free_port()
    async with MavConnection(f"tcpin:127.0.0.1:{port}", 1, 1) as server, \
            MavConnection(f"tcp:127.0.0.1:{port}", 255, 190) as client:
        got: list[Any] = []
        server.on_message.append(lambda m, ch: got.append(m))
        client.send(client.mav.heartbeat_encode(18, 8, 0, 0, 4))
        for _ in range(200):
            if got:
                break
            await asyncio.sleep(0.01)
        assert [m.get_type() for m in got] == ["HEARTBEAT"]
        assert client.transport.nodelay == [True] and server.transport.nodelay == [True]  # type: ignore[attr-defined]


@pytest.mark.slow
async def test_real_time_flight_over_tcp_like_ardupilot_sitl(tmp_path: Path) -> None:
    """The ArduPilot personality on a TCP server (ArduPilot SITL's SERIAL0, 5760), the daemon a TCP
    client, real time: ATTITUDE and LOCAL_POSITION_NED come in one read, each completes a sample,
    the law steps on it; the flight completes and its recording replays exactly."""
    from offboard.conf import to_plain
    from offboard.daemon.config import load_daemon_settings
    from offboard.daemon.daemon import OffboardDaemon
    from offboard.recording.writer import Recorder
    from sitl_mock.config import load_mock_config
    from sitl_mock.vehicle import MockVehicle

    port = free_port(socket.SOCK_STREAM)
    mock_cfg = load_mock_config("ardupilot", overrides=[({"link": {"udp_listen": None, "udp_send": None,
                                                                   "tcp": f"127.0.0.1:{port}"},
                                                          "time": {"lockstep": False, "speedup": 1.0}}, "test")])
    settings = load_daemon_settings()
    path = tmp_path / "flight.mcap"
    async with MockVehicle(mock_cfg):
        with Recorder(path, config=to_plain(settings), metadata={"command": "test"}) as rec:
            res = await OffboardDaemon(settings, _short_mission(), f"tcp:127.0.0.1:{port}", recorder=rec).run()
    assert res.stop.cause is StopCause.MISSION_COMPLETE and res.ok, res.events[-8:]
    assert res.autopilot == "ardupilot" and res.loop.telemetry_steps > 300
    report = replay_recording(path)
    assert report["compared_setpoints"] > 200 and report["max_abs_setpoint_diff"] == 0.0, report
