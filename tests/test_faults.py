"""Fault behaviour of the daemon (issue 7 part 4): each fault ends in a defined safe state, with an
event-log entry, and the flight recording stays complete and readable.

Covered elsewhere (not repeated here): telemetry blackout (4 s, outbound only), mock restart in the
same process, loss + latency, another client's mode change, signals — tests/test_daemon_flight.py.

Here: the link down both ways for exactly 2 s, the boot clock jumping back to 0 without a restart,
duplicated and reordered telemetry, a second vehicle (system 2) on the same port, and the vehicle
*process* SIGKILLed and restarted on the same port (real time, a few seconds).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import itertools
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from offboard.conf import to_plain
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.mission import load_mission
from offboard.daemon.outcome import DaemonResult, HandOver, NoticeKind, Phase, StopCause
from offboard.daemon.state import StateAssembler
from offboard.demo import run_demo
from offboard.mavlink.codec import MavCodec
from offboard.recording import McapRecording
from offboard.recording.writer import Recorder
from sitl_mock.faults import BootClockReset
from sitl_mock.testing import free_port
from sitl_mock.vehicle import MockVehicle

TILT_LIMIT = 0.5236
PERIOD_S = 0.01  # the daemon's default 100 Hz loop
SCHEMA_CHECKS_PER_TOPIC = 50
#: Channels every daemon recording of a flight that reached offboard control has.
FLIGHT_TOPICS = ("/mavlink/in", "/mavlink/out", "/daemon/tick", "/setpoint", "/vehicle/state", "/vehicle/pose",
                 "/tf", "/control/signals", "/events")


def check_recording(path: Path, res: DaemonResult, *, lockstep: bool = True) -> dict[str, int]:
    """The recording is finalized (footer, summary), every message is readable JSON (the first
    ``SCHEMA_CHECKS_PER_TOPIC`` of each channel validate against its schema: tests/test_recording.py
    validates whole recordings),
    its log times (vehicle time in lockstep) never go back,
    every flight channel is there, and its counts agree with what the daemon did: one tick message
    per tick (in lockstep: exactly one per period between the first and the last), one outbound
    frame per setpoint, one state / control message per law step, every event."""
    rec = McapRecording(path)
    counts: collections.Counter[str] = collections.Counter()
    validators: dict[str, Any] = {}
    last = -1
    for m in rec.messages():  # every message is decoded (readable JSON)
        counts[m.topic] += 1
        if counts[m.topic] <= SCHEMA_CHECKS_PER_TOPIC:
            if m.topic not in validators:
                validators[m.topic] = jsonschema.Draft202012Validator(rec.schema_of(m.topic))
            validators[m.topic].validate(m.data)
        if lockstep:  # one clock (vehicle time): log times never go back (ticks are at k × period)
            assert m.log_time_ns >= last, m.topic
            last = max(last, m.log_time_ns)
    assert not rec.truncated and not rec.problems, rec.problems
    for topic in FLIGHT_TOPICS:
        assert counts[topic] > 0, topic
    assert counts["/daemon/tick"] == res.loop.ticks
    assert counts["/setpoint"] == counts["/mavlink/out"]
    assert counts["/vehicle/state"] == counts["/control/signals"] == len(res.record.rows["t_s"])
    assert counts["/events"] == len(res.events)
    texts = [m.data["text"] for m in rec.messages(["/events"])]
    assert texts == [e for _, e in res.events]
    if lockstep:
        ticks = [m.data["t_s"] for m in rec.messages(["/daemon/tick"])]
        assert len(ticks) == round((ticks[-1] - ticks[0]) / PERIOD_S) + 1
        assert all(abs(b - a - PERIOD_S) < 1e-6 for a, b in itertools.pairwise(ticks))
    return dict(counts)


def _events(res: DaemonResult, prefix: str) -> list[tuple[float, str]]:
    return [(t, e) for t, e in res.events if e.startswith(prefix)]


def _entered(res: DaemonResult, phase: Phase) -> list[float]:
    """The times the flight entered *phase*."""
    return [t for t, p in res.phases if p is phase]


def _assert_good_flight(m: dict[str, Any]) -> None:
    """The clean demo's acceptance bounds (tests/test_daemon_flight.py)."""
    assert m["ok"], m["reason"]
    assert m["settle_time_s"] is not None and m["settle_time_s"] <= 15.0
    assert m["rms_position_error_m"] <= 0.03
    assert abs(m["final_yaw_error_rad"]) <= 0.01
    assert m["max_commanded_tilt_rad"] <= TILT_LIMIT + 1e-9
    assert m["landed"] and m["disarmed"]
    assert m["loop_rate_hz"] == pytest.approx(100.0, rel=0.01)


# --- link down for exactly 2 s ------------------------------------------------------------------------

async def test_link_down_both_ways_for_2_s_hands_over_to_hold(tmp_path: Path) -> None:
    """Both directions black out for 2.0 s of vehicle time at 20 s (mid-hover). Defined behaviour
    (the fault table of docs/hardening.md): the daemon's staleness limit (``stale_after_s`` = 0.3 s) is far shorter
    than the outage, so the law stops 0.3 s in and the daemon asks for Hold; while the link is down
    its command is lost and the vehicle's own offboard-loss failsafe fires COM_OF_LOSS_T = 1 s after
    the last setpoint it got (PX4: COM_OBL_RC_ACT 0 → POSCTL); when the link returns the daemon's
    retried request is answered and Hold (AUTO.LOITER) is confirmed. It never resumes offboard
    control by itself, and an outage this short stays under ``heartbeat_lost_s`` (3 s)."""
    path = tmp_path / "flight.mcap"
    run = await run_demo("px4", sets=["mock.faults.inbound.blackout_s=[[20.0, 22.0]]",
                                      "mock.faults.outbound.blackout_s=[[20.0, 22.0]]"], record=path)
    res, mock = run.result, run.mock
    assert res.stop.cause is StopCause.TELEMETRY_STALE and res.stopped_at_s is not None
    assert 20.0 + 0.3 - 0.02 <= res.stopped_at_s <= 20.0 + 0.3 + 0.05
    # The vehicle's failsafe, on its own clock, 1 s after the last setpoint that reached it (< 20 s).
    fs = mock.events_of("failsafe")
    assert "offboard lost" in fs[0].detail and 20.9 <= fs[0].t_s <= 21.01
    assert [e.detail for e in fs[1:]] == ["cleared by mode change"]  # the daemon's Hold, once the link is back
    assert fs[1].t_s >= 22.0
    assert res.handover == HandOver("AUTO.LOITER", confirmed=True)
    assert len(_entered(res, Phase.FLYING)) == 1  # no resumption
    assert mock.mode == "AUTO.LOITER" and mock.armed and res.modes[-1] == "AUTO.LOITER"
    assert mock.truth.pos_ned_m[2] < -1.0  # holding in the air, not on the ground
    assert not res.ok
    faults = mock.counters
    assert faults.faults_inbound.blacked_out > 0 and faults.faults_outbound.blacked_out > 0
    check_recording(path, res)


# --- the boot clock jumps back to 0 (no restart) ------------------------------------------------------

async def test_boot_clock_jump_to_zero_is_taken_as_a_reboot_and_handed_over(tmp_path: Path) -> None:
    """At 15 s the vehicle's time_boot_ms restarts from 0 (process, physics, mode unchanged). The
    samples on the new clock are not used until it has persisted (0.25 s of it, 25 ticks) and a
    HEARTBEAT came on it (1 Hz) — so the law first stops on stale telemetry 0.3 s after the last
    sample of the old clock, saying the clock went back, and asks for Hold, which the (still flying)
    vehicle confirms; the reboot is declared within max(0.25 s, the next HEARTBEAT) + a tick of the
    jump (≤ 1.02 s here) and the state from before it forgotten, never mixed across it."""
    path = tmp_path / "flight.mcap"
    reset = BootClockReset(at_s=15.0)

    async def during(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        reset.install(mock)

    run = await run_demo("px4", during=during, record=path)
    res, mock = run.result, run.mock
    assert reset.rewritten > 100
    assert res.stop.cause is StopCause.TELEMETRY_STALE and not res.ok
    assert res.stop.note == "the vehicle's clock went back to 0.000 s (from 14.990 s): a reboot, if it persists"
    assert res.stopped_at_s is not None and 15.0 + 0.3 - 0.02 <= res.stopped_at_s <= 15.0 + 0.3 + 0.05
    (jump,) = res.clock_jumps
    assert jump.back and (jump.from_s, jump.to_s) == (pytest.approx(14.99), 0.0)
    assert jump.by_heartbeat  # a HEARTBEAT on the new clock corroborated it
    assert 15.25 <= jump.t_s <= 15.0 + 1.02
    assert res.handover == HandOver("AUTO.LOITER", confirmed=True)
    assert mock.mode == "AUTO.LOITER" and mock.armed and mock.truth.pos_ned_m[2] < -1.0
    # The law flew on the state from before the jump until it was stale, and no step used a sample
    # from after it: every flying tick's state time is before 15 s.
    t = res.record.rows["t_s"]
    flying = [ti for ti, f in zip(t, res.record.rows["flying"], strict=True) if f]
    assert flying and max(flying) <= 15.0 + 0.3 + 1e-9
    ticks = [m.data for m in McapRecording(path).messages(["/daemon/tick"]) if m.data["phase"] == "flying"]
    assert ticks and max(d["state_time_s"] for d in ticks) < 15.0
    assert [e[0] for e in res.events] == sorted(e[0] for e in res.events)  # the log's times never go back
    check_recording(path, res)


# --- duplicated and reordered telemetry ---------------------------------------------------------------

def _att(ms: int, roll: float) -> Any:
    return MavCodec(1, 1).mav.attitude_encode(ms, roll, 0.0, 0.0, 0.0, 0.0, 0.0)


def _pos(ms: int, x: float) -> Any:
    return MavCodec(1, 1).mav.local_position_ned_encode(ms, x, 0.0, -1.0, 0.0, 0.0, 0.0)


def test_older_or_duplicated_samples_never_overwrite_newer_state() -> None:
    a = StateAssembler()
    a.update(_att(2000, 0.1), rx_time_s=10.0)
    a.update(_pos(2000, 5.0), rx_time_s=10.0)
    a.update(_att(1990, 0.7), rx_time_s=11.0)  # reordered: older
    a.update(_pos(1990, 9.0), rx_time_s=11.0)
    a.update(_att(2000, 0.1), rx_time_s=12.0)  # duplicate, arriving late
    st = a.state()
    assert st is not None and st.pos_enu_m[1] == 5.0  # NED x → ENU y
    assert st.euler_rad[0] == pytest.approx(0.1)
    assert a.stats.stale_order == 2 and a.stats.duplicates == 1
    # The late duplicate did not make the sample look fresh (the receive time is the first one's).
    assert a.ages_s(12.0)["attitude"] == pytest.approx(2.0)
    a.update(_att(2010, 0.2), rx_time_s=12.0)
    assert a.state().euler_rad[0] == pytest.approx(0.2) and a.ages_s(12.0)["attitude"] == 0.0


async def test_duplicated_and_reordered_telemetry_flies_the_clean_bounds(tmp_path: Path) -> None:
    """20 % of the vehicle's frames duplicated, 20 % swapped with the next frame, and 15 ± 12 ms of
    latency jitter (so an ATTITUDE can overtake the one before it): the stale copies are dropped and
    counted, and the flight meets the clean demo's bounds."""
    path = tmp_path / "flight.mcap"
    run = await run_demo("px4", sets=["mock.faults.outbound.duplicate_pct=20", "mock.faults.outbound.reorder_pct=20",
                                      "mock.faults.outbound.latency_ms=15", "mock.faults.outbound.jitter_ms=12"],
                         record=path)
    _assert_good_flight(run.metrics)
    ls = run.result.link_stats
    fo = run.mock.counters.faults_outbound
    assert fo.duplicated > 1000 and fo.reordered > 1000
    assert ls.telemetry_duplicates > 500 and ls.telemetry_out_of_order > 500
    assert ls.telemetry_non_finite == {}
    # The counters are in the recording too (its last event, as JSON).
    counters = _events(run.result, "link counters: ")
    assert len(counters) == 1
    assert json.loads(counters[0][1].removeprefix("link counters: "))["telemetry_duplicates"] == ls.telemetry_duplicates
    check_recording(path, run.result)


# --- a second vehicle on the same port ----------------------------------------------------------------

INTRUDER_NED = (40.0, -30.0, -25.0)


async def _intruder(port: int, clock: Any, start_s: float, period_s: float = 0.01) -> None:
    """System 2 on the daemon's port: an armed PX4 in AUTO.LOITER heartbeating at 1 Hz, ATTITUDE and
    LOCAL_POSITION_NED at 100 Hz (far from system 1, with timestamps 100 s ahead of it) and
    SYSTEM_TIME markers 100 s ahead — all paced on system 1's simulated clock."""
    import socket

    codec = MavCodec(2, 1)
    mav = codec.mav
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    await clock.sleep_until(start_s)
    n = 0
    try:
        while True:
            t_ms = round(clock.now() * 1e3) + 100_000
            frames = [codec.encode(mav.attitude_encode(t_ms, 0.6, -0.6, 2.0, 1.0, 1.0, 1.0)),
                      codec.encode(mav.local_position_ned_encode(t_ms, *INTRUDER_NED, 3.0, 3.0, 3.0)),
                      codec.encode(mav.system_time_encode(0, t_ms))]
            if n % 100 == 0:
                frames.insert(0, codec.encode(mav.heartbeat_encode(2, 12, 0x9D, 50593792, 4)))  # LOITER, armed
            sock.sendto(b"".join(frames), ("127.0.0.1", port))
            n += 1
            await clock.sleep(period_s)
    finally:
        sock.close()


@pytest.mark.parametrize("pinned", [False, True], ids=["joins-after-connect", "there-from-the-start-sysid-set"])
async def test_second_vehicle_on_the_same_port_is_ignored(tmp_path: Path, pinned: bool) -> None:
    """A second vehicle (system 2) streams on the daemon's port. The daemon follows system 1 only:
    the intruder's frames are dropped at their header and counted, logged once, and the flight is
    the clean one. With ``sysid: null`` the daemon follows the *first* autopilot it hears, so a
    vehicle already there at connect needs ``sysid`` set (the second case)."""
    path = tmp_path / "flight.mcap"
    seen: dict[str, Any] = {}

    async def during(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        seen["daemon"] = daemon
        await _intruder(daemon.link.conn.transport.local_address[1], mock.clock, 0.0 if pinned else 2.0)

    sets = ["offboard.daemon.sysid=1"] if pinned else []
    run = await run_demo("px4", during=during, sets=sets, record=path, link="udp")  # an intruder on UDP
    _assert_good_flight(run.metrics)
    res = run.result
    assert res.modes == ["AUTO.LOITER", "OFFBOARD", "AUTO.LAND", "OFFBOARD"]  # OFFBOARD again after the landing disarm
    assert res.target_system == 1
    ls = res.link_stats
    assert ls.filtered_by_system.get(2, 0) > 3000 and set(ls.filtered_by_system) == {2}
    assert [n.detail for n in res.notices if n.kind is NoticeKind.OTHER_SYSTEM] == ["2"]  # noticed once
    # Nothing of system 2 reached the state: never near its position, never its 0.6 rad roll.
    rows = res.record.rows
    far = math.dist(INTRUDER_NED, (0.0, 0.0, 0.0)) / 2
    assert all(math.hypot(x - INTRUDER_NED[1], y - INTRUDER_NED[0]) > far for x, y in zip(rows["x_m"], rows["y_m"],
                                                                                         strict=True))
    assert max(abs(r) for r in rows["roll_rad"]) < 0.55
    assert seen["daemon"].assembler.vehicle_time_s < run.mock.sim_time_s + 1.0  # not system 2's clock
    check_recording(path, res)


# --- the vehicle process killed and restarted (real time) ---------------------------------------------

def _start_mock(p_vehicle: int, p_daemon: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "sitl_mock.cli", "--udp-listen", f"127.0.0.1:{p_vehicle}",
                             "--udp-send", f"127.0.0.1:{p_daemon}", "--speedup", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


async def _wait(predicate: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.02)
    return True


@pytest.mark.slow
async def test_vehicle_process_killed_and_restarted_is_failed_safe(tmp_path: Path) -> None:
    """Real time: the daemon flies ``sitl-mock`` (a separate process, wall clock); 0.5 s into
    offboard control the process is SIGKILLed and a new one started on the same ports. The law stops
    on stale telemetry (0.3 s), the daemon asks the vehicle that answers — the restarted one, on the
    ground and disarmed — for Hold and confirms it; the recording is finalized."""
    p_vehicle, p_daemon = free_port(), free_port()
    path = tmp_path / "flight.mcap"
    settings = load_daemon_settings()
    mission = load_mission("hover-3m")
    procs = [_start_mock(p_vehicle, p_daemon)]
    try:
        with Recorder(path, config=to_plain(settings), metadata={"command": "test"}) as rec:
            daemon = OffboardDaemon(settings, mission, f"udpin:127.0.0.1:{p_daemon}",
                                    remotes=(("127.0.0.1", p_vehicle),), recorder=rec)
            task = asyncio.get_running_loop().create_task(daemon.run())
            assert await _wait(lambda: daemon.phase is Phase.FLYING or task.done(), 30.0), "never reached offboard"
            assert daemon.phase is Phase.FLYING, task.exception() if task.done() else daemon.events
            t_flying = daemon.vehicle_time_s
            assert await _wait(lambda: daemon.vehicle_time_s >= t_flying + 0.5 or task.done(), 5.0)
            procs[0].send_signal(signal.SIGKILL)
            procs[0].wait(5.0)
            killed_at = time.monotonic()
            procs.append(_start_mock(p_vehicle, p_daemon))
            res = await asyncio.wait_for(task, 40.0)
            wall_s = time.monotonic() - killed_at
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(signal.SIGKILL)
            p.wait(5.0)
    # Stale telemetry (0.3 s after the kill) — or, if the loop was starved that long on a loaded
    # machine, the restarted vehicle's clock going back (a reboot): both stop the law.
    assert res.stop.cause in (StopCause.TELEMETRY_STALE, StopCause.REBOOTED), res.events
    assert len(_entered(res, Phase.HANDOVER)) == 1 and not res.ok
    # The restarted vehicle answered the hand-over (Hold), or — on a machine too slow to start it in
    # the retries' time — the daemon says so and still ends (never streams on, never hangs).
    assert res.handover.mode == "AUTO.LOITER"
    assert res.handover.confirmed or res.reason.endswith("was not confirmed")
    assert wall_s < 30.0
    if res.handover.confirmed:  # the new process's telemetry (its clock from 0) was seen as a reboot
        assert daemon.assembler.reboots == 1 and [j.back for j in res.clock_jumps] == [True]
    check_recording(path, res, lockstep=False)
