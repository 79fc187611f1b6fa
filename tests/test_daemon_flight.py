"""The daemon against the mock vehicle over loopback UDP, in lockstep (no real-time sleeps).

Reference numbers are the acceptance bounds of the daemon issue: settle within 15 s of reaching
offboard, RMS hover error over the last 10 s ≤ 3 cm, limits never commanded past, lands and disarms.
"""

from __future__ import annotations

import asyncio
import math

import pytest

from offboard.cli import main
from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.outcome import HandOver, Phase, StopCause, StopKind
from offboard.demo import run_demo
from offboard.mavlink.connection import MavConnection
from sitl_mock.vehicle import MockVehicle

TILT_LIMIT = 0.5236


def _assert_good_flight(m: dict, rms_m: float = 0.03) -> None:
    assert m["ok"], m["reason"]
    assert m["settle_time_s"] is not None and m["settle_time_s"] <= 15.0
    assert m["rms_position_error_m"] <= rms_m
    assert abs(m["final_yaw_error_rad"]) <= 0.01
    assert m["max_commanded_tilt_rad"] <= TILT_LIMIT + 1e-9
    assert 0.0 <= m["thrust_norm_min"] and m["thrust_norm_max"] <= 1.0
    assert m["landed"] and m["disarmed"]
    assert m["loop_rate_hz"] == pytest.approx(100.0, rel=0.01)


async def test_px4_full_flight() -> None:
    run = await run_demo("px4")
    m = run.metrics
    _assert_good_flight(m)
    # After "Disarmed by landing" PX4 returns to the mode the user last chose (OFFBOARD), as the real SITL.
    assert m["mode_changes"] == ["AUTO.LOITER", "OFFBOARD", "AUTO.LAND", "OFFBOARD"]
    assert run.result.motors_ready is None  # PX4's motors answer from the arm: the law does not wait for them
    # The response may overshoot the 30° command by a little, never by much.
    assert m["max_tilt_rad"] <= TILT_LIMIT + math.radians(3)


async def test_ardupilot_full_flight() -> None:
    run = await run_demo("ardupilot")
    m = run.metrics
    _assert_good_flight(m)
    assert m["mode_changes"][-2:] == ["GUIDED", "LAND"]
    assert run.result.guid_options == 8
    # quad-x's ArduCopter tune (no rate-target acceleration limit): the 30° command is overshot by
    # little, as on PX4.
    assert m["max_tilt_rad"] <= TILT_LIMIT + math.radians(3)


async def test_ardupilot_default_rate_acceleration_limit_lags_the_law_on_the_paper_quad() -> None:
    # Why quad-x has its own ArduCopter tune: with the SITL quad's 110 000 cdeg/s² the target rate
    # lags the law's reversals and the airframe overshoots the 30° command by far more than 3°.
    run = await run_demo("ardupilot", sets=["mock.ardupilot.params.ATC_ACCEL_R_MAX=110000",
                                            "mock.ardupilot.params.ATC_ACCEL_P_MAX=110000"])
    m = run.metrics
    assert m["max_commanded_tilt_rad"] <= TILT_LIMIT + 1e-9
    assert m["max_tilt_rad"] > TILT_LIMIT + math.radians(5)


async def test_hover_converges_with_20_percent_loss_both_ways() -> None:
    run = await run_demo("px4", sets=["mock.faults.inbound.loss_pct=20", "mock.faults.outbound.loss_pct=20"])
    _assert_good_flight(run.metrics)
    faults = run.mock.counters.faults_inbound
    assert faults.lost > 0.1 * (faults.lost + faults.passed)  # the loss really happened


async def test_hover_converges_with_30_ms_latency_and_20_percent_loss_both_ways() -> None:
    run = await run_demo("px4", sets=["mock.faults.inbound.loss_pct=20", "mock.faults.outbound.loss_pct=20",
                                      "mock.faults.inbound.latency_ms=30", "mock.faults.outbound.latency_ms=30"])
    _assert_good_flight(run.metrics)
    assert run.mock.counters.faults_outbound.delayed > 1000


async def test_telemetry_blackout_hands_over_within_the_staleness_limit() -> None:
    run = await run_demo("px4", sets=["mock.faults.outbound.blackout_s=[[20.0, 24.0]]"])
    res = run.result
    assert res.stop.cause is StopCause.TELEMETRY_STALE and res.stop.kind is StopKind.FAILED
    # Vehicle time of the stop: the last sample before 20 s plus the 0.3 s limit, within a tick.
    assert res.stopped_at_s is not None and 20.0 + 0.3 - 0.02 <= res.stopped_at_s <= 20.0 + 0.3 + 0.05
    assert res.modes[-1] == "AUTO.LOITER"
    assert res.handover == HandOver("AUTO.LOITER", confirmed=True)
    assert not res.ok


async def test_mode_change_by_another_client_stops_commanding() -> None:
    async def gcs_takes_over(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        await mock.clock.sleep_until(15.0)  # simulated time: the flight is in its hover by then
        assert daemon.phase is Phase.FLYING
        async with MavConnection(f"udpout:127.0.0.1:{port}", 245, 190) as gcs:
            gcs.send(gcs.mav.command_long_encode(1, 1, 176, 0, 1, 4, 3, 0, 0, 0, 0))  # AUTO.LOITER
            await asyncio.sleep(0.5)

    run = await run_demo("px4", during=gcs_takes_over, link="udp")  # the GCS speaks UDP to the mock
    res = run.result
    assert res.stop.cause is StopCause.MODE_CHANGED and res.stop.kind is StopKind.EXTERNAL and not res.ok
    assert res.stop.detail == "AUTO.LOITER"
    assert res.modes[-1] == "AUTO.LOITER" and run.mock.mode == "AUTO.LOITER"
    # After the take-over the daemon asked for nothing more: no hand-over.
    assert res.handover == HandOver() and res.phases[-1][1] is Phase.DONE
    assert Phase.HANDOVER not in [p for _, p in res.phases]


async def test_stop_request_mid_flight_hands_over_to_hold() -> None:
    async def interrupt(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        await mock.clock.sleep_until(12.0)  # simulated time: the flight is in its hover by then
        assert daemon.phase is Phase.FLYING
        daemon.stop_request.set()

    run = await run_demo("px4", during=interrupt)
    res = run.result
    assert res.stop.cause is StopCause.SIGNAL and res.stop.kind is StopKind.REQUESTED and res.ok
    assert res.handover == HandOver("AUTO.LOITER", confirmed=True)
    assert run.mock.mode == "AUTO.LOITER" and run.mock.armed  # holding in the air, as asked


async def test_vehicle_restart_mid_flight_is_noticed_and_failed_safe() -> None:
    async def restart(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        await mock.clock.sleep_until(12.0)  # simulated time: the flight is in its hover by then
        assert daemon.phase is Phase.FLYING
        cfg = mock.config
        await mock.stop()
        await asyncio.sleep(0.2)  # the old socket closes on the next loop iterations
        async with MockVehicle(cfg) as again:
            while daemon.phase is not Phase.DONE:  # noqa: ASYNC110 - the daemon exposes no event for this
                await asyncio.sleep(0.01)
            # The new vehicle's first grant (the daemon's next tick, ~12 s) lets it run up to there
            # at once; the daemon is done within a few of its frames.
            assert again.sim_time_s < 12.5

    run = await run_demo("px4", during=restart)
    res = run.result
    assert not res.ok
    # Its clock from 0, disarmed in AUTO.LOITER: the daemon stops the law on whichever it sees first —
    # the disarm (two HEARTBEATs of the new vehicle), stale telemetry, or the confirmed reboot.
    assert res.stop.cause in (StopCause.REBOOTED, StopCause.VEHICLE_SILENT, StopCause.TELEMETRY_STALE,
                              StopCause.DISARMED), res.stop


def test_garbage_connect_url_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--connect", "127.0.0.1:14540"]) == 2
    assert "ambiguous" in capsys.readouterr().err


async def test_demo_recording_replays_bit_for_bit(tmp_path) -> None:
    from offboard.replay.mcap_replay import replay_recording

    path = tmp_path / "flight.mcap"
    run = await run_demo("px4", sets=["mock.faults.outbound.loss_pct=5"], record=path)
    assert run.metrics["ok"]
    same = replay_recording(path)
    assert same["compared_setpoints"] > 2000 and same["state_mismatches"] == 0
    assert same["max_abs_setpoint_diff"] == 0.0
    changed = replay_recording(path, sets=["controller.gains.x.c=2.0"])
    assert changed["max_abs_setpoint_diff"] > 1e-3


def test_demo_command_writes_metrics_recording_and_figures(tmp_path, capsys) -> None:
    import json

    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("settle_time_s", "rms_position_error_m", "final_yaw_error_rad", "loop_rate_hz", "latency_p99_ms",
                "mode_changes", "landed", "disarmed", "u1_mean_last_period_n", "max_tilt_rad",
                "ndo_max_abs_error_after_5s", "delta_hat_final"):
        assert key in m, key
    assert m["landed"] and m["disarmed"] and m["rms_position_error_m"] <= 0.03
    assert (out / "flight.mcap").stat().st_size > 100_000
    assert (out / "fig1_position.png").exists()
    assert "RMS hover error" in capsys.readouterr().out


async def test_geofence_breach_hands_over_to_hold() -> None:
    run = await run_demo("px4", sets=["offboard.daemon.geofence.max_enu_m=[100.0, 100.0, 6.0]"])
    res = run.result
    assert res.stop.cause is StopCause.GEOFENCE and not res.ok
    assert res.handover == HandOver("AUTO.LOITER", confirmed=True)
    z = run.result.record.rows["z_m"]
    assert max(z) < 7.5  # stopped on the way up to 10 m, soon after crossing 6 m


@pytest.mark.parametrize("rate_hz", [250.0, 500.0])
async def test_fast_loop_rates(rate_hz: float) -> None:
    run = await run_demo("px4", sets=[f"offboard.daemon.rate_hz={rate_hz}", "mission=hover-3m"])
    m = run.metrics
    assert m["ok"] and m["landed"] and m["disarmed"]
    assert m["loop_rate_hz"] == pytest.approx(rate_hz, rel=0.01)
    assert m["rms_position_error_m"] <= 0.03
    assert m["max_commanded_tilt_rad"] <= TILT_LIMIT + 1e-9


async def test_takeoff_that_does_not_climb_in_time_is_handed_over() -> None:
    run = await run_demo("px4", sets=["offboard.daemon.takeoff_timeout_s=0.5"])
    res = run.result
    assert res.stop.cause is StopCause.TAKEOFF_TIMEOUT and not res.ok
    assert res.stop.detail == "1.5 m within 0.5 s"
    assert res.handover == HandOver("AUTO.LOITER", confirmed=True)


async def test_pid_baseline_flies_the_paper_heading_turn_within_its_body_rate_limits() -> None:
    # The PID clamps body rates (not only Euler rates), so the 1.47 rad heading turn of the paper's
    # hover point never produces a setpoint the daemon must refuse.
    run = await run_demo("px4", sets=["offboard.controller.variant=pid"])
    m = run.metrics
    assert m["ok"], m["reason"]
    rows = run.result.record.rows
    assert max(abs(r) for r in rows["r_rad_s"]) <= 3.49 + 1e-9
