"""The daemon flying legs given while it flies, as the Python API will (issue 18 part 3), against the mock
in lockstep: only a take-off at the start, holding after it; once in the ``flying`` phase a leg is
added and its completion awaited; then a land request lands the vehicle and the flight ends on it."""

from __future__ import annotations

import asyncio
import math
from typing import Any

from offboard.daemon.config import load_daemon_settings
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.legs import Leg, SourceLeg, TakeoffLeg
from offboard.daemon.mission import Hover, Mission, MissionRunner, load_mission
from offboard.daemon.outcome import HandOver, Phase, Stop, StopCause, StopKind
from offboard.daemon.supervisor import AfterLastLeg
from offboard.demo import exact_telemetry_tuning
from sitl_mock.config import load_mock_config
from sitl_mock.testing import free_port
from sitl_mock.vehicle import MockVehicle

GOTO_ENU_M = (1.0, -0.5, 2.0)


async def test_a_leg_added_while_flying_is_flown_and_awaited_then_a_land_request_lands() -> None:
    p_vehicle, p_client = free_port(), free_port()
    mock_cfg = load_mock_config("px4", overrides=[({
        "link": {"udp_listen": f"127.0.0.1:{p_vehicle}", "udp_send": f"127.0.0.1:{p_client}", "tcp": None},
        "time": {"lockstep": True, "hold_until_first_grant": True, "speedup": 1e9}}, "test")])
    settings = load_daemon_settings(overrides=exact_telemetry_tuning(mock_cfg))
    cfg = settings.daemon
    daemon = OffboardDaemon(settings, load_mission("hover-3m"), f"udpin:127.0.0.1:{p_client}", lockstep=True,
                            remotes=(("127.0.0.1", p_vehicle),),
                            legs=[TakeoffLeg(cfg.takeoff_altitude_m, cfg.takeoff_timeout_s, then="")],
                            after_last_leg=AfterLastLeg.HOLD)
    sup = daemon.supervisor
    loop = asyncio.get_running_loop()
    task = loop.create_task(daemon.run())
    await daemon.link_open.wait()
    ended: asyncio.Future[tuple[Leg, bool, float]] = loop.create_future()
    goto = SourceLeg(MissionRunner(Mission("goto", [Hover(kind="hover", hold_s=2.0, position_enu_m=GOTO_ENU_M,
                                                          yaw_enu_rad=0.0, acceptance_m=0.05)])), name="goto")

    def leg_end(leg: Leg, completed: bool) -> None:
        if leg is goto and not ended.done():
            ended.set_result((leg, completed, sup.now_s))

    sup.on_leg_end.append(leg_end)
    seen: dict[str, Any] = {}
    async with MockVehicle(mock_cfg, controller_alive=lambda: not task.done()) as mock:
        await daemon.wait_phase(Phase.FLYING)
        seen["flying_at_s"] = mock.sim_time_s
        sup.add_leg(goto)  # queued behind the take-off: flown within the tick the take-off is done
        _, completed, t_done = await ended
        seen["pos_at_done"] = mock.truth.pos_ned_m
        sup.request(Stop(StopCause.LAND_REQUESTED, "test"))
        res = await task
    assert completed
    rows = res.record.rows
    k = rows["t_s"].index(t_done)  # the tick the leg ended in: the estimate the law flew on
    assert math.dist((rows["x_m"][k], rows["y_m"][k], rows["z_m"][k]), GOTO_ENU_M) < 0.05
    assert (rows["target_x"][k], rows["target_y"][k], rows["target_z"][k]) == GOTO_ENU_M
    north, east, down = seen["pos_at_done"]
    assert math.dist((east, north, -down), GOTO_ENU_M) < 0.3  # the mock's truth (its estimator's error aside)
    assert res.stop == Stop(StopCause.LAND_REQUESTED, "test") and res.stop.kind is StopKind.REQUESTED
    assert res.handover == HandOver("AUTO.LAND", confirmed=True, disarmed=True) and res.ok
    assert res.stopped_at_s is not None and t_done <= res.stopped_at_s <= t_done + 0.05
    assert [p for _, p in res.phases][-3:] == [Phase.FLYING, Phase.LANDING, Phase.DONE]
    assert not mock.armed
