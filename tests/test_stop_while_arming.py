"""A stop taken while the daemon is still sequencing into offboard (a signal during ARMING) ends the
sequencing before the hand-over: nothing but the hand-over is asked of the vehicle after the stop — no
arming, no offboard mode behind the Hold the daemon just confirmed."""

from __future__ import annotations

import pytest

from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.outcome import Phase, StopCause
from offboard.demo import run_demo
from sitl_mock.vehicle import MockVehicle


@pytest.mark.parametrize("personality,hold", [("px4", "AUTO.LOITER"), ("ardupilot", "LOITER")])
async def test_a_signal_while_arming_leaves_the_vehicle_disarmed_in_hold(personality: str, hold: str) -> None:
    stop_s: list[float] = []

    async def signal_while_arming(daemon: OffboardDaemon, mock: MockVehicle, port: int | None) -> None:
        await daemon.wait_phase(Phase.ARMING)
        stop_s.append(mock.sim_time_s)
        daemon.stop_request.set()

    run = await run_demo(personality, during=signal_while_arming)
    res = run.result
    assert res.stop.cause is StopCause.SIGNAL, res.stop
    assert res.handover.confirmed
    # After the stop, the vehicle's modes are the hand-over's only, and it never armed.
    after = [(e.kind, e.detail) for e in run.mock.events if e.t_s >= stop_s[0] and e.kind in ("mode", "arming")]
    assert all(kind == "mode" for kind, _ in after), after
    assert res.handover.mode == hold and run.mock.mode == hold and not run.mock.armed
