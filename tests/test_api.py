"""The Python API (offboard/api/) on the bundled mock in lockstep (``mock:px4``): what each command does and
raises, and that the daemon's guarantees hold underneath — a pilot's mode change, stale telemetry, a
cancellation or an exception in the block (handed over and confirmed), signing, the MCAP recording.
Outcomes are asserted as types (Stage, Phase, Stop / StopCause, HandOver, the errors), never as text.
Time is the mock's simulated clock: nothing here sleeps in real time."""

from __future__ import annotations

import asyncio
import itertools
import math
import os
from typing import Any

import pytest
from mcap_checks import validate_recording

import offboard
from offboard.api import CommandInterrupted, FlightEnded, PhaseError, Stage, Telemetry, Vehicle
from offboard.daemon.outcome import HandOver, Phase, Stop, StopCause, StopKind
from offboard.mavlink.codec import MavCodec
from offboard.trajectory import TrajectoryError

PX4_HOLD = HandOver("AUTO.LOITER", confirmed=True)
PX4_LANDED = HandOver("AUTO.LAND", confirmed=True, disarmed=True)
#: The mock's take-off point and heading (config/mock/: at the origin, facing north).
ACCEPTANCE_M = 0.1  # config/api/defaults.yaml api.acceptance_m


async def _north_beyond(vehicle: Vehicle, north_m: float) -> Telemetry:
    """The first telemetry sample north of *north_m* (the vehicle is on its way there)."""
    async for s in vehicle.telemetry():
        if s.position_ned_m[0] > north_m:
            return s
    raise AssertionError("the flight ended first")


def _set_mode_bytes(main: int, sub: int) -> bytes:
    """A ground station's (245/190) DO_SET_MODE to PX4 custom mode (main, sub): a pilot taking over."""
    c = MavCodec(245, 190)
    return c.encode(c.mav.command_long_encode(1, 1, 176, 0, 1, main, sub, 0, 0, 0, 0))


async def test_the_issue_example_flies_and_lands() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        assert vehicle.stage is Stage.GROUND and vehicle.phase is Phase.STARTING
        up = await vehicle.takeoff(altitude_m=2.5)
        assert up.arrived and up.error_m <= ACCEPTANCE_M and vehicle.stage is Stage.AIRBORNE
        leg = await vehicle.goto(north_m=5, east_m=0, down_m=-3, yaw_deg=90, speed_m_s=2)
        assert leg.kind == "goto" and leg.arrived and leg.error_m <= ACCEPTANCE_M
        here = vehicle.state
        assert here is not None and math.dist(here.position_ned_m, (5.0, 0.0, -3.0)) <= ACCEPTANCE_M
        assert abs(here.yaw_deg - 90.0) < 1.0  # the heading turned to on the way
        res = await vehicle.land()
    assert res.stop == Stop(StopCause.LAND_REQUESTED, "api") and res.stop.kind is StopKind.REQUESTED and res.ok
    assert res.handover == PX4_LANDED and res.landed and res.disarmed
    assert vehicle.stage is Stage.ENDED and [p for _, p in res.phases][-3:] == [Phase.FLYING, Phase.LANDING,
                                                                                  Phase.DONE]
    assert not vehicle.mock.armed


async def test_commands_out_of_phase_raise_phase_error_and_ask_nothing_of_the_vehicle() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        for call in (vehicle.goto(1, 0, -2, speed_m_s=1), vehicle.land(), vehicle.hold(1.0)):
            with pytest.raises(PhaseError) as err:
                await call
            assert err.value.stage is Stage.GROUND and err.value.phase is Phase.STARTING
        with pytest.raises(PhaseError):
            vehicle.reference  # noqa: B018
        assert vehicle.mock.mode == "AUTO.LOITER" and not vehicle.mock.armed
        await vehicle.takeoff(altitude_m=2.0)
        with pytest.raises(PhaseError) as err:
            await vehicle.takeoff(altitude_m=2.0)
        assert err.value.stage is Stage.AIRBORNE and err.value.phase is Phase.FLYING
        held = vehicle.reference
        # A target outside the geofence (daemon.geofence: 100 m about the origin) is refused before it flies.
        with pytest.raises(TrajectoryError):
            await vehicle.goto(150, 0, -2, speed_m_s=2)
        assert vehicle.reference == held and vehicle.stage is Stage.AIRBORNE
        await vehicle.land()
        with pytest.raises(FlightEnded) as ended:
            await vehicle.goto(1, 0, -2, speed_m_s=1)
        assert ended.value.stop.cause is StopCause.LAND_REQUESTED and ended.value.result is vehicle.result


async def test_leaving_before_the_take_off_asks_nothing_of_the_vehicle() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        mock = vehicle.mock
    assert vehicle.stage is Stage.ENDED and vehicle.result is None  # the daemon was stopped, never flew
    assert mock.mode == "AUTO.LOITER" and not mock.armed and mock.counters.commands_by_result == {}


async def test_telemetry_is_the_estimate_in_ned_frd_and_ends_with_the_flight() -> None:
    samples: list[Telemetry] = []

    async def read(vehicle: Vehicle) -> None:
        async for s in vehicle.telemetry():
            samples.append(s)

    async with offboard.connect("mock:px4") as vehicle:
        reader = asyncio.get_running_loop().create_task(read(vehicle))
        await vehicle.takeoff(altitude_m=2.0)
        await vehicle.goto(north_m=2, east_m=1, down_m=-2.5, yaw_deg=-90, speed_m_s=1)
        s = vehicle.state
        assert s is not None
        truth = vehicle.mock.truth  # the mock reports its exact truth (estimator.model: ideal)
        assert math.dist(s.position_ned_m, truth.pos_ned_m) < 0.01  # NED, m: at rest, a tick apart
        assert math.dist(s.position_ned_m, (2.0, 1.0, -2.5)) <= ACCEPTANCE_M and s.altitude_m > 2.4
        assert abs(s.yaw_deg + 90.0) < 1.0  # heading from north, clockwise: west
        assert s.armed and s.mode == "OFFBOARD" and s.phase is Phase.FLYING and not s.landed
        await vehicle.land()
        await asyncio.wait_for(reader, timeout=10)  # the iteration ended with the flight
    times = [x.time_s for x in samples]
    assert all(b > a for a, b in itertools.pairwise(times))
    # Before the take-off at the autopilot's own rate, then at the 100 Hz loop rate: most ticks are there.
    flying = [x for x in samples if x.phase is Phase.FLYING]
    span = flying[-1].time_s - flying[0].time_s
    assert len(flying) >= 0.95 * span * 100
    assert samples[-1].landed or not samples[-1].armed


async def test_a_pilots_mode_change_mid_goto_ends_the_flight_as_an_external_stop() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        await vehicle.takeoff(altitude_m=2.0)
        goto = asyncio.get_running_loop().create_task(vehicle.goto(10, 0, -2, speed_m_s=2))
        await _north_beyond(vehicle, 3.0)
        vehicle.mock.inject(_set_mode_bytes(4, 3))  # AUTO.LOITER from the pilot's ground station
        with pytest.raises(FlightEnded) as err:
            await goto
        stop = err.value.stop
        assert stop == Stop(StopCause.MODE_CHANGED, "AUTO.LOITER") and stop.kind is StopKind.EXTERNAL
        res = err.value.result
        assert res is not None and not res.ok
        assert res.handover == HandOver()  # the vehicle is the pilot's: nothing asked of it, the stream stopped
        assert Phase.HANDOVER not in [p for _, p in res.phases]
        assert vehicle.stage is Stage.ENDED
        with pytest.raises(FlightEnded):
            await vehicle.hold(1.0)
    assert vehicle.mock.mode == "AUTO.LOITER" and vehicle.mock.armed


async def test_stale_telemetry_mid_goto_raises_flight_ended_after_the_hand_over() -> None:
    # The take-off to 2 m is over at ~6 s of vehicle time, the goto then takes ~6 s: 9 s is mid-goto.
    async with offboard.connect("mock:px4", sets=["mock.faults.outbound.blackout_s=[[9.0, 13.0]]"]) as vehicle:
        await vehicle.takeoff(altitude_m=2.0)
        assert vehicle.mock.sim_time_s < 9.0
        with pytest.raises(FlightEnded) as err:
            await vehicle.goto(10, 0, -2, speed_m_s=2)
    res = err.value.result
    assert err.value.stop.cause is StopCause.TELEMETRY_STALE and err.value.stop.kind is StopKind.FAILED
    assert res is not None and res.handover == PX4_HOLD and not res.ok
    # The last sample before 9 s plus the 0.3 s limit (daemon.stale_after_s), within a tick.
    assert res.stopped_at_s is not None and 9.0 + 0.3 - 0.02 <= res.stopped_at_s <= 9.0 + 0.3 + 0.05


async def test_an_exception_in_the_block_hands_over_and_confirms() -> None:
    with pytest.raises(ZeroDivisionError):
        async with offboard.connect("mock:px4") as vehicle:
            await vehicle.takeoff(altitude_m=2.0)
            _ = 1 / 0
    res = vehicle.result
    assert res is not None and res.stop.cause is StopCause.HANDOVER_REQUESTED and res.ok
    assert res.handover == PX4_HOLD
    assert vehicle.mock.mode == "AUTO.LOITER" and vehicle.mock.armed  # holding in the air, as asked


async def test_cancelling_the_flight_mid_goto_hands_over_and_confirms_even_cancelled_again() -> None:
    vehicle = offboard.connect("mock:px4")
    entered = asyncio.Event()

    async def fly() -> None:
        async with vehicle:
            entered.set()
            await vehicle.takeoff(altitude_m=2.0)
            await vehicle.goto(10, 0, -2, speed_m_s=2)
        raise AssertionError("the goto was cancelled")

    task = asyncio.get_running_loop().create_task(fly())
    await entered.wait()
    await _north_beyond(vehicle, 3.0)
    task.cancel()
    for _ in range(50):  # into the hand-over …
        await asyncio.sleep(0)
    assert vehicle.phase in (Phase.FLYING, Phase.HANDOVER)
    task.cancel()  # … and cancelled again there: the hand-over is not cut short
    with pytest.raises(asyncio.CancelledError):
        await task
    res = vehicle.result
    assert res is not None and res.stop.cause is StopCause.HANDOVER_REQUESTED and res.ok
    assert res.handover == PX4_HOLD
    assert vehicle.mock.mode == "AUTO.LOITER" and vehicle.mock.armed


async def test_a_cancelled_goto_stops_where_it_is_and_the_flight_goes_on() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        await vehicle.takeoff(altitude_m=2.0)
        goto = asyncio.get_running_loop().create_task(vehicle.goto(10, 0, -2, speed_m_s=2))
        at = await _north_beyond(vehicle, 3.0)
        goto.cancel()
        with pytest.raises(asyncio.CancelledError):
            await goto
        assert vehicle.stage is Stage.AIRBORNE
        held = await vehicle.hold(3.0)  # the reference of the moment of the cancellation, at rest
        north = held.target.pos_enu_m[1]
        assert at.position_ned_m[0] - 0.2 < north < 5.0  # ~2 m/s: stopped well short of 10 m
        assert held.error_m < ACCEPTANCE_M  # braked and holding it
        res = await vehicle.land()
    assert res.ok and res.handover == PX4_LANDED


async def test_a_newer_command_interrupts_the_one_flying() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        await vehicle.takeoff(altitude_m=2.0)
        first = asyncio.get_running_loop().create_task(vehicle.goto(10, 0, -2, speed_m_s=2))
        await _north_beyond(vehicle, 2.0)
        second = await vehicle.goto(0, 4, -2, speed_m_s=2)
        with pytest.raises(CommandInterrupted) as err:
            await first
        assert err.value.command == "goto" and err.value.by == "goto"
        assert second.arrived and second.target.pos_enu_m == pytest.approx((4.0, 0.0, 2.0), abs=1e-9)
        s = vehicle.state
        assert s is not None and math.dist(s.position_ned_m, (0.0, 4.0, -2.0)) <= ACCEPTANCE_M
        await vehicle.land()


async def test_a_land_interrupts_the_command_flying_and_lands() -> None:
    async with offboard.connect("mock:px4") as vehicle:
        await vehicle.takeoff(altitude_m=2.0)
        goto = asyncio.get_running_loop().create_task(vehicle.goto(10, 0, -2, speed_m_s=2))
        await _north_beyond(vehicle, 2.0)
        res = await vehicle.land()
        with pytest.raises(CommandInterrupted) as err:
            await goto
        assert err.value.by == "land"
    assert res.stop.cause is StopCause.LAND_REQUESTED and res.handover == PX4_LANDED


async def test_an_api_flight_is_recorded_and_replays_bit_for_bit(tmp_path: Any) -> None:
    from offboard.hil.judge import read_flight
    from offboard.replay.mcap_replay import replay_recording

    path = tmp_path / "api.mcap"
    async with offboard.connect("mock:px4", record=path) as vehicle:
        await vehicle.takeoff(altitude_m=2.0)
        await vehicle.goto(3, 2, -2.5, speed_m_s=2, yaw="velocity")
        res = await vehicle.land()
    counts, _ = validate_recording(path, monotonic_log_time=True)
    steps = len(res.record.rows["t_s"])  # every law step of the flight
    assert steps > 500 and counts["/control/signals"] == steps
    flight = read_flight(path)  # what `offboard hil judge` rebuilds from the file
    assert flight.result.stop == res.stop and flight.result.handover == res.handover
    assert flight.metadata["command"] == "offboard.connect" and flight.mock_config is not None
    same = replay_recording(path)
    assert same["compared_setpoints"] == steps and same["state_mismatches"] == 0
    assert same["max_abs_setpoint_diff"] == 0.0


async def test_signing_required_on_both_sides(monkeypatch: pytest.MonkeyPatch) -> None:
    env = "OFFBOARD_TEST_API_SIGNING_KEY"
    monkeypatch.setenv(env, bytes(range(1, 33)).hex())
    sets = [f"mock.signing.key_env={env}", "mock.signing.require=true", f"daemon.signing.key_env={env}",
            "daemon.signing.require=true"]
    async with offboard.connect("mock:px4", sets=sets) as vehicle:
        await vehicle.takeoff(altitude_m=1.0)
        res = await vehicle.land()
        assert vehicle.daemon is not None
        codec = vehicle.daemon.link.conn.codec
    assert res.ok and codec.signing_required and codec.mav.signing.goodsig_count > 100
    assert all(link.conn.codec.signing_required for link in vehicle.mock.links)
    assert os.environ[env] not in repr(res)


def test_bad_settings_and_urls_are_refused_before_anything_is_opened() -> None:
    from offboard.conf import ConfigError
    from offboard.mavlink.url import UrlError

    with pytest.raises(ConfigError, match=r"api\.acceptance_m"):
        offboard.connect("mock:px4", sets=["api.acceptance_m=-1"])
    with pytest.raises(UrlError):
        offboard.connect("127.0.0.1:14540")
    with pytest.raises(ValueError, match="mock:sih"):
        offboard.connect("mock:sih")
    with pytest.raises(ConfigError, match="mock"):
        offboard.connect("udpin:127.0.0.1:14540", sets=["mock.estimator.model=ekf"])


async def test_no_vehicle_on_the_url_is_connection_failed() -> None:
    from offboard.api import ConnectionFailed
    from sitl_mock.testing import free_port

    with pytest.raises(ConnectionFailed):
        async with offboard.connect(f"udpin:127.0.0.1:{free_port()}", sets=["daemon.connect_timeout_s=0.3"]):
            raise AssertionError("nobody answered")


@pytest.mark.slow
async def test_a_url_flight_against_a_real_time_mock_over_udp() -> None:
    """Any other URL is a real link: the mock as its own vehicle on loopback UDP, on the wall clock (as PX4
    SITL's offboard link), the daemon's defaults (tuned for real autopilots) — a short flight, ~10 s."""
    from sitl_mock.testing import mock_config
    from sitl_mock.vehicle import MockVehicle

    cfg, p_vehicle, p_client = mock_config("px4", vehicle="quad-x", speedup=1.0)
    async with MockVehicle(cfg) as mock:
        async with offboard.connect(f"udpin:127.0.0.1:{p_client}", remotes=[("127.0.0.1", p_vehicle)]) as vehicle:
            assert vehicle.mock is None and vehicle.stage is Stage.GROUND
            up = await vehicle.takeoff(altitude_m=1.0)
            assert up.arrived and mock.armed and mock.mode == "OFFBOARD"
            s = vehicle.state
            assert s is not None and math.dist(s.position_ned_m, mock.truth.pos_ned_m) < 0.05
            res = await vehicle.land()
    assert res.stop.cause is StopCause.LAND_REQUESTED and res.handover == PX4_LANDED
    assert res.loop.latency_p99_ms is not None  # measured on the wall clock: a real link, not lockstep
