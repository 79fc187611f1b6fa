"""Lockstep flights repeat exactly: every timeout, retry, pause and heartbeat of the daemon counts on
the vehicle's clock in lockstep, so a lossy link's seeded faults hit the same frames in every run
(what makes a campaign's `--rerun SEED` fly the same flight)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.mission import Hover, Mission, load_mission
from offboard.daemon.outcome import Stop, StopCause
from offboard.demo import fly_mock, run_demo
from sitl_mock.vehicle import MockVehicle

LOSSY = ["mock.faults.inbound.loss_pct=20", "mock.faults.outbound.loss_pct=20"]


@pytest.mark.slow
@pytest.mark.parametrize("personality, extra", [("px4", ["mock.faults.inbound.latency_ms=30"]), ("ardupilot", [])])
async def test_two_lossy_lockstep_flights_are_identical(personality: str, extra: list[str]) -> None:
    runs = [await run_demo(personality, sets=[*LOSSY, *extra]) for _ in range(2)]
    a, b = (r.result for r in runs)
    assert runs[0].metrics["ok"] and a.events == b.events and a.modes == b.modes and a.phases == b.phases
    # The faults were there, the same in both runs, in both directions.
    c0, c1 = (r.mock.counters for r in runs)
    assert c0.faults_inbound.lost > 100 and c0.faults_outbound.lost > 100
    assert (c0.faults_inbound, c0.faults_outbound) == (c1.faults_inbound, c1.faults_outbound)
    assert a.record.rows.keys() == b.record.rows.keys()
    for key in a.record.rows:
        np.testing.assert_array_equal(np.asarray(a.record.rows[key], float), np.asarray(b.record.rows[key], float),
                                      err_msg=key)


def _short_mission() -> Mission:
    """Take off, hover 0.5 s at 3 m, hand over (no landing)."""
    m = load_mission("hover-3m")
    segs = [dataclasses.replace(s, hold_s=0.5) if isinstance(s, Hover) else s for s in m.segments]
    return dataclasses.replace(m, segments=type(m.segments)(segs), land_at_end=False)


@pytest.mark.slow
async def test_an_in_process_lockstep_flight_survives_a_stalled_machine() -> None:
    """A loaded machine (or a Dask worker thread starved of the GIL) can stop the whole event loop for
    longer than the mock's ``time.lockstep_timeout_wall_s`` (0.5 s). The in-process mock of
    ``fly_mock`` must then not free-run past the grant while its controller is alive: the flight is
    the same as one without the stall, frame for frame."""
    mission = _short_mission()
    stalled: list[float] = []

    async def stall(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        for t_s in (3.0, 6.0):  # on the ground (waiting for the arming) and in flight
            await mock.clock.sleep_until(t_s)
            time.sleep(1.5 * mock.config.time.lockstep_timeout_wall_s)  # noqa: ASYNC251 (blocks the loop, like a stalled process)
            stalled.append(mock.sim_time_s)

    calm = await fly_mock("px4", mission)
    hit = await fly_mock("px4", mission, during=stall)
    assert len(stalled) == 2  # both stalls happened during the flight
    assert hit.mock.counters.lockstep_stalls == 0 and not hit.mock.events_of("lockstep")[1:]
    a, b = calm.result, hit.result
    assert a.stop == b.stop == Stop(StopCause.MISSION_COMPLETE) and a.ok and b.ok
    assert a.events == b.events and a.modes == b.modes and a.phases == b.phases
    assert a.record.rows.keys() == b.record.rows.keys()
    for key in a.record.rows:
        np.testing.assert_array_equal(np.asarray(a.record.rows[key], float), np.asarray(b.record.rows[key], float),
                                      err_msg=key)
    assert calm.mock.sim_time_s == hit.mock.sim_time_s


@pytest.mark.slow
async def test_the_watch_s_wall_clock_timer_never_decides_a_lockstep_flight(monkeypatch: pytest.MonkeyPatch) -> None:
    """The watch (the task that takes the law's stop) also wakes on a wall-clock timer. Were a stop taken on
    it, the tick the hand-over starts at would depend on where between a tick and the vehicle's next frame
    the timer fired (seen once in 48 suite flights on a loaded machine). With the timer firing all the time
    the flight is still the one it is with it firing (nearly) never."""
    mission = _short_mission()
    calm = await fly_mock("px4", mission)
    monkeypatch.setattr(OffboardDaemon, "WATCH_POLL_S", 1e-4)
    busy = await fly_mock("px4", mission)
    a, b = calm.result, busy.result
    assert a.stop == b.stop == Stop(StopCause.MISSION_COMPLETE) and a.ok
    assert a.events == b.events and a.phases == b.phases
    for key in a.record.rows:
        np.testing.assert_array_equal(np.asarray(a.record.rows[key], float), np.asarray(b.record.rows[key], float),
                                      err_msg=key)
