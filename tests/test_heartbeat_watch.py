"""The vehicle-silent watch (``heartbeat_lost_s``) in lockstep counts on the vehicle's clock too.

A lockstep flight runs as fast as the machine lets it: on a loaded machine one simulated second of
the mock's 1 Hz HEARTBEAT can take longer than ``heartbeat_lost_s`` of wall time. The watch must not
read that as a vehicle that stopped answering; a vehicle whose HEARTBEAT really stops (its frames
still coming) must still be caught, no sooner than ``heartbeat_lost_s`` of *vehicle* time after its
last one (and of wall time: a lossy link's missing heartbeats in a fast lockstep flight are not a
silent vehicle either).
"""

from __future__ import annotations

import time
import types

import pytest

import offboard.daemon.daemon as daemon_module
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.outcome import Phase, StopCause, StopKind
from offboard.demo import run_demo
from sitl_mock.vehicle import MockVehicle

HEARTBEAT_LOST_S = 3.0  # config/daemon/defaults.yaml
MSG_ID_HEARTBEAT = 0


async def test_a_wall_clock_stall_in_lockstep_is_not_a_silent_vehicle(monkeypatch: pytest.MonkeyPatch) -> None:
    # From 12 s of flight on, the daemon's wall clock reads 10 s later than the receive times of the
    # frames: what a machine stalled for 10 s between two frames looks like to the watch.
    shift = [0.0]
    monkeypatch.setattr(daemon_module, "time", types.SimpleNamespace(monotonic=lambda: time.monotonic() + shift[0]))

    async def stall(daemon: OffboardDaemon, mock: MockVehicle, port: int | None) -> None:
        await mock.clock.sleep_until(12.0)
        assert daemon.phase is Phase.FLYING
        shift[0] = 10.0

    run = await run_demo("px4", during=stall)
    assert shift[0] == 10.0
    assert run.result.ok and run.result.stop.cause is StopCause.MISSION_COMPLETE, run.result.stop


async def test_heartbeats_that_stop_in_lockstep_are_caught_on_the_vehicle_clock(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # As the silence begins the wall clock jumps 10 s ahead (a slow machine): from then on the vehicle's
    # clock decides when the limit is reached.
    shift = [0.0]
    monkeypatch.setattr(daemon_module, "time", types.SimpleNamespace(monotonic=lambda: time.monotonic() + shift[0]))
    stopped_at_s = 12.0

    async def silence(daemon: OffboardDaemon, mock: MockVehicle, port: int | None) -> None:
        await mock.clock.sleep_until(stopped_at_s)
        assert daemon.phase is Phase.FLYING
        for link in mock.links:
            send = link.send_frame

            def no_heartbeat(frame: bytes, _send=send) -> None:  # type: ignore[no-untyped-def]
                if int.from_bytes(frame[7:10], "little") != MSG_ID_HEARTBEAT:  # MAVLink 2 msgid
                    _send(frame)

            link.send_frame = no_heartbeat
        shift[0] = 10.0

    run = await run_demo("px4", during=silence)
    res = run.result
    assert res.stop.cause is StopCause.VEHICLE_SILENT and res.stop.kind is StopKind.FAILED, res.stop
    # The last HEARTBEAT came at most 1 s (its period) before the silence began; the stop no sooner than
    # the limit after it on the vehicle's clock, and at the watch's next look (every 0.1 s of wall time:
    # up to 2 s of a lockstep flight's vehicle time on a fast machine).
    assert res.stopped_at_s is not None
    assert stopped_at_s - 1.0 + HEARTBEAT_LOST_S <= res.stopped_at_s <= stopped_at_s + HEARTBEAT_LOST_S + 2.0
