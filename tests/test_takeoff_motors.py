"""The take-off waits for the motors (``daemon.takeoff_waits_for_motors``, offboard/daemon/spool.py).

ArduCopter arms with its motors off: ARMING_DELAY_SEC (2 s) of motor interlock, then MOT_SPOOL_TIME (0.5 s)
of spool-up (the real SITL's DataFlash log: NOT_LANDED 2.51 s after ARMED). The mock's ArduPilot personality
does the same (config/mock/ardupilot.yaml: ``arming_delay_s`` 2.0, MOT_SPOOL_TIME 0.5) and, like ArduCopter,
reports EXTENDED_SYS_STATE IN_AIR once the spool-up is done.

References the flights are judged against (the demo's vehicle: quad-x, 2 kg, T_max = 3 m g, the ``curve``
thrust map; take-off 1.5 m; the prefilter's ω_n = 1.5 rad/s):

* the prefilter's climb rate for the 1.5 m take-off step: its peak h ω_n / e = 0.83 m/s (a critically damped
  second-order step response peaks in rate at t = 1/ω_n) — what the law is asked to climb at;
* the thrust the law asks when it starts from rest on the ground: m (g + ω_n² h), the prefilter's initial
  acceleration (1.34 m g); before the vehicle moves its z observer reads the ground's reaction, which can
  add at most as much again: m (g + 2 ω_n² h) = 1.69 m g is the bound on the ground — where the law that does
  not wait commands full thrust (3 m g) for the 1.5 s the motors are off, its observer at −(T_max/m − g) = −2 g;
* the observer's estimate before lift-off: the ground's reaction to the law's excess demand, |d̂_z| ≤ ω_n² h.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from offboard.control.thrust_model import ThrustModel
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.legs import SourceLeg, TakeoffLeg
from offboard.daemon.mission import Hover, Mission, MissionRunner
from offboard.daemon.outcome import Phase, StopCause
from offboard.daemon.output import LawOutput
from offboard.daemon.spool import MotorPlan, ReadyCause
from offboard.daemon.state import StateAssembler
from offboard.daemon.supervisor import FlightSupervisor
from offboard.demo import DemoRun, run_demo
from offboard.mavlink.codec import MavCodec
from offboard.recording import McapRecording
from offboard.replay.mcap_replay import replay_recording

SETTINGS = load_daemon_settings()
PERIOD_S = 0.01
GUIDED = 4
MAV = MavCodec(1, 1).mav
ON_GROUND, IN_AIR = 1, 2
#: The demo's take-off: 1.5 m, shaped by the prefilter (the exact-telemetry tuning keeps the defaults' prefilter).
TAKEOFF_M = SETTINGS.daemon.takeoff_altitude_m
OMEGA_N = SETTINGS.controller.prefilter.omega_n_rad_s
PREFILTER_PEAK_RATE_M_S = TAKEOFF_M * OMEGA_N / math.e
MODEL = SETTINGS.controller.model
THRUST = ThrustModel.from_vehicle(SETTINGS.controller.thrust_model, MODEL)
GROUND_THRUST_BOUND = THRUST.normalize(MODEL.mass_kg * (MODEL.gravity_m_s2 + 2 * OMEGA_N**2 * TAKEOFF_M))
HOVER_THRUST = THRUST.normalize(MODEL.weight_n)


# --- the supervisor, without sockets ----------------------------------------------------------------

class ArduCopter:
    """An ArduCopter armed in GUIDED as the state assembler sees it: HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED and
    EXTENDED_SYS_STATE (landed_state)."""

    def __init__(self, landed_state: int = ON_GROUND) -> None:
        self.asm = StateAssembler(kind="ardupilot", loop_rate_hz=1 / PERIOD_S)
        self.k = 1000  # ticks of PERIOD_S: vehicle time k / 100 s, exact where it matters (10.0, 12.5)
        self.t_s = 10.0
        for _ in range(2):
            self.asm.update(MAV.heartbeat_encode(2, 3, 128 | 1, GUIDED, 4), self.t_s)
        self.landed(landed_state)
        self.sample()

    def landed(self, state: int) -> None:
        self.asm.update(MAV.extended_sys_state_encode(0, state), self.t_s)

    def sample(self) -> None:
        self.k += 1
        self.t_s = self.k / 100
        ms = round(self.t_s * 1e3)
        self.asm.update(MAV.attitude_encode(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), self.t_s)
        self.asm.update(MAV.local_position_ned_encode(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), self.t_s)


def _armed(v: ArduCopter, plan: MotorPlan | None) -> FlightSupervisor:
    mission = Mission("m", [Hover(kind="hover", hold_s=5.0, position_enu_m=(0.0, 0.0, 1.5), yaw_enu_rad=0.0)])
    output = LawOutput(SETTINGS.controller)
    sup = FlightSupervisor(SETTINGS.daemon, v.asm, output, [TakeoffLeg(1.5, 30.0), SourceLeg(MissionRunner(mission))],
                           spool_setpoint=output.spool_setpoint(SETTINGS.daemon.takeoff_spool_thrust_of_weight))
    sup.connected("ardupilot")
    sup.enter(Phase.ARMING)
    sup.motor_plan = plan
    sup.start_offboard()
    return sup


def _tick(sup: FlightSupervisor, v: ArduCopter) -> None:
    v.sample()
    sup.tick(v.t_s)


def test_the_law_starts_afresh_once_the_arming_delay_and_the_spool_time_have_passed() -> None:
    v = ArduCopter()
    plan = MotorPlan(armed_at_s=10.0, arming_delay_s=2.0, spool_time_s=0.5, spool_time_read=True)
    sup = _armed(v, plan)
    assert sup.waiting_for_motors and sup.phase is Phase.FLYING
    spool = sup.spool_setpoint
    assert spool is not None and spool.body_rates_frd_rad_s == (0.0, 0.0, 0.0)
    assert 0.0 < spool.thrust_norm < HOVER_THRUST  # positive (ArduCopter spools), below the weight
    while v.k + 1 < 1250:  # the ticks before 12.5 s = the arm + 2 s + 0.5 s
        _tick(sup, v)
        assert sup.setpoint == spool and not sup.law_reset and sup.pending is None
    assert sup.record.rows == {} and sup.leg is None  # no law step, no leg started: nothing integrated
    _tick(sup, v)
    assert sup.law_reset and not sup.waiting_for_motors
    ready = sup.motors_ready
    assert ready is not None and ready.cause is ReadyCause.SPOOL_TIME and ready.started_s == 12.5
    assert ready.waited_s == 2.5
    # The law's first step is its first: the take-off starts here, from rest (its observers at zero).
    assert isinstance(sup.leg, TakeoffLeg) and len(sup.record.rows["t_s"]) == 1
    assert sup.record.rows["d_hat_z"] == [0.0] and sup.setpoint.thrust_norm > HOVER_THRUST
    _tick(sup, v)
    assert not sup.law_reset  # only the tick that ended the wait


def test_the_vehicle_reporting_it_left_the_ground_ends_the_wait_early() -> None:
    v = ArduCopter()
    sup = _armed(v, MotorPlan(armed_at_s=v.t_s, arming_delay_s=2.0, spool_time_s=0.5, spool_time_read=False))
    for _ in range(50):
        _tick(sup, v)
    assert sup.waiting_for_motors
    v.landed(IN_AIR)  # ArduCopter clears land_complete as its spool-up ends
    _tick(sup, v)
    ready = sup.motors_ready
    assert ready is not None and ready.cause is ReadyCause.REPORTED and ready.waited_s < 1.0
    assert sup.law_reset and len(sup.record.rows["t_s"]) == 1


def test_a_vehicle_that_does_not_report_being_on_the_ground_is_flown_at_once() -> None:
    # In the air (or no EXTENDED_SYS_STATE at all): the spool thrust would drop a flying vehicle.
    for state in (IN_AIR, 0):
        v = ArduCopter(landed_state=state)
        sup = _armed(v, MotorPlan(armed_at_s=v.t_s, arming_delay_s=2.0, spool_time_s=0.5, spool_time_read=True))
        _tick(sup, v)
        assert not sup.waiting_for_motors and sup.motors_ready is None
        assert len(sup.record.rows["t_s"]) == 1


def test_without_a_plan_the_law_flies_from_the_first_tick() -> None:
    v = ArduCopter()
    sup = _armed(v, None)  # PX4, or takeoff_waits_for_motors false: the sequencer makes no plan
    _tick(sup, v)
    assert sup.motors_ready is None and len(sup.record.rows["t_s"]) == 1


def test_stale_telemetry_while_the_motors_spool_stops_and_keeps_the_spool_setpoint() -> None:
    v = ArduCopter()
    sup = _armed(v, MotorPlan(armed_at_s=v.t_s, arming_delay_s=2.0, spool_time_s=0.5, spool_time_read=True))
    _tick(sup, v)
    sup.tick(v.t_s + 1.0)  # no telemetry for 1 s
    assert sup.pending is not None and sup.pending.cause is StopCause.TELEMETRY_STALE
    assert sup.setpoint == sup.spool_setpoint
    plan = sup.law_stopped(sup.pending)
    assert plan is not None and plan.phase is Phase.HANDOVER
    _tick(sup, v)  # while the hand-over is negotiated: still no law
    assert sup.setpoint == sup.spool_setpoint and sup.record.rows == {} and sup.motors_ready is None


# --- the mock's ArduPilot personality, in lockstep --------------------------------------------------

def _armed_at_s(run: DemoRun) -> float:
    """When the mock armed (its own event, simulated time)."""
    return next(e.t_s for e in run.mock.events_of("arming") if e.detail.startswith("armed"))


def _setpoints(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t_s, thrust_norm) of every setpoint the daemon sent (the recording's ``/setpoint``)."""
    t, thrust = [], []
    for m in McapRecording(path).messages(["/setpoint"]):
        t.append(m.data["t_s"])
        thrust.append(m.data["thrust_norm"])
    return np.asarray(t), np.asarray(thrust)


def _takeoff(run: DemoRun, path: Path) -> dict[str, float]:
    """The take-off as flown: the thrust sent from the arm to lift-off, the observer then, the climb rate."""
    res = run.result
    rows = {k: np.asarray(v, dtype=float) for k, v in res.record.rows.items()}
    # Lift-off: the first law step climbing at over 1 cm/s (the demo's telemetry is the mock's truth).
    lift = int(np.argmax(rows["vz_m_s"] > 0.01))
    t_lift = rows["t_s"][lift]
    assert res.offboard_start_s is not None
    t_sp, thrust = _setpoints(path)
    on_ground = (t_sp >= res.offboard_start_s) & (t_sp < t_lift)
    takeoff = rows["takeoff"] > 0
    return {"t_lift_s": t_lift, "ground_thrust_max": float(thrust[on_ground].max()),
            "ground_s": float(t_lift - res.offboard_start_s),
            "d_hat_z_min": float(rows["d_hat_z"][:lift + 1].min()),
            "d_hat_xy_max": float(np.abs(np.r_[rows["d_hat_x"][:lift + 1], rows["d_hat_y"][:lift + 1]]).max()),
            "delta_hat_max": float(max(np.abs(rows[f"delta_hat_{c}"][:lift + 1]).max() for c in "xyz")),
            "climb_peak_m_s": float(rows["vz_m_s"][takeoff].max())}


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[bool, tuple[DemoRun, Path]]:
    import asyncio

    out = tmp_path_factory.mktemp("takeoff")
    runs = {}
    for wait in (True, False):
        path = out / f"wait-{wait}.mcap"
        sets = [f"offboard.daemon.takeoff_waits_for_motors={str(wait).lower()}"]
        runs[wait] = (asyncio.run(run_demo("ardupilot", sets=sets, record=path)), path)
    return runs


def test_the_take_off_waits_for_the_mocks_arming_delay_and_spool_up(flights) -> None:
    run, _ = flights[True]
    res = run.result
    assert res.ok and res.stop.cause is StopCause.MISSION_COMPLETE
    ready = res.motors_ready
    assert ready is not None and ready.cause is ReadyCause.SPOOL_TIME
    assert ready.plan.spool_time_read and ready.plan.spool_time_s == 0.5  # the mock's MOT_SPOOL_TIME, read
    mock = run.mock_config.ardupilot
    assert mock is not None
    # From the mock's own arm (the ACK comes a frame later): its arming delay + spool time, never before.
    armed_s = _armed_at_s(run)
    spool_s = mock.arming_delay_s + mock.params.MOT_SPOOL_TIME
    assert spool_s <= ready.started_s - armed_s <= spool_s + 0.03


def test_with_the_wait_nothing_winds_up_on_the_ground_and_the_climb_is_the_prefilters(flights) -> None:
    run, path = flights[True]
    ready = run.result.motors_ready
    assert ready is not None
    f = _takeoff(run, path)
    # Until the law starts, the spool thrust: below the weight (nothing lifts unflown) …
    t_sp, thrust = _setpoints(path)
    waiting = (t_sp >= run.result.offboard_start_s) & (t_sp < ready.started_s)
    assert waiting.sum() >= 150 and np.all(thrust[waiting] == ready.spool_thrust_norm)
    assert ready.spool_thrust_norm < HOVER_THRUST
    # … then the law's take-off demand until the vehicle leaves the ground, within a tenth of a second (the
    # motors' 30 ms lag, a frame of the link, the thrust rising through the weight).
    assert f["ground_thrust_max"] <= GROUND_THRUST_BOUND
    assert f["t_lift_s"] - ready.started_s <= 0.1
    # Its observer and adaptive bounds read only the ground's brief reaction.
    assert -OMEGA_N**2 * TAKEOFF_M <= f["d_hat_z_min"] <= 0.0
    assert f["d_hat_xy_max"] <= 0.1 and f["delta_hat_max"] <= 0.1
    # The climb is the prefilter's (0.83 m/s), not an overshoot.
    assert f["climb_peak_m_s"] == pytest.approx(PREFILTER_PEAK_RATE_M_S, rel=0.15)


def test_without_the_wait_the_law_winds_up_against_motors_that_are_off(flights) -> None:
    # What the setting is for: the old behaviour, as on the real ArduCopter SITL's recordings.
    run, path = flights[False]
    assert run.result.ok and run.result.motors_ready is None
    f = _takeoff(run, path)
    assert f["ground_thrust_max"] == 1.0 and f["ground_s"] >= 1.0  # full thrust on the ground for over 1 s
    assert f["d_hat_z_min"] < -1.5 * MODEL.gravity_m_s2  # towards −(T_max/m − g) = −2 g
    assert f["climb_peak_m_s"] > 2.0 * PREFILTER_PEAK_RATE_M_S  # climbs out at 2.4 m/s


def test_the_observers_error_counts_from_the_laws_start(flights) -> None:
    # The metrics' "d̂ error after 5 s" is the observer's convergence: from when it started, not the switch.
    waited, _ = flights[True]
    not_waited, _ = flights[False]
    assert waited.result.motors_ready is not None
    assert waited.result.law_start_s == waited.result.motors_ready.started_s > waited.result.offboard_start_s
    assert not_waited.result.law_start_s == not_waited.result.offboard_start_s
    # The demo's paper-hover criterion (config/scenarios/hil/paper-hover.yaml): d̂ error RMS ≤ 0.06 m/s².
    from offboard.metrics import disturbance_estimate_metrics

    rows = {k: np.asarray(v, dtype=float) for k, v in waited.result.record.rows.items()}
    err = disturbance_estimate_metrics(rows, {c: rows[f"d_{c}"] for c in "xyz"}, waited.result.law_start_s)
    assert max(err["disturbance_estimate_rms_error"]) <= 0.06


def test_a_waited_flight_replays_bit_for_bit(flights) -> None:
    _, path = flights[True]
    same = replay_recording(path)
    assert same["compared_setpoints"] > 3000 and same["state_mismatches"] == 0
    assert same["max_abs_setpoint_diff"] == 0.0


async def test_the_wait_ends_on_the_vehicles_report_when_its_motors_are_faster_than_believed() -> None:
    # The daemon believes a 4 s arming delay; the mock's is 2 s: its EXTENDED_SYS_STATE (5 Hz) says IN_AIR
    # once the spool-up ends, 2.5 s after the arm, and the law starts then.
    run = await run_demo("ardupilot", sets=["mission=hover-3m", "offboard.daemon.ardupilot_arming_delay_s=4.0"])
    res = run.result
    ready = res.motors_ready
    assert res.ok and ready is not None and ready.cause is ReadyCause.REPORTED
    armed_s = _armed_at_s(run)
    assert 2.5 <= ready.started_s - armed_s <= 2.5 + 0.2 + 0.03  # within one EXTENDED_SYS_STATE period


async def test_the_spool_time_is_the_vehicles_mot_spool_time() -> None:
    run = await run_demo("ardupilot", sets=["mission=hover-3m", "mock.ardupilot.params.MOT_SPOOL_TIME=1.0"])
    ready = run.result.motors_ready
    assert run.result.ok and ready is not None
    assert ready.plan.spool_time_read and ready.plan.spool_time_s == 1.0
    # 3 s after the mock's arm, by the spool time or the vehicle's report (both say so at the same frame
    # here: the 5 Hz EXTENDED_SYS_STATE falls on the whole second the spool-up ends at).
    assert 3.0 <= ready.started_s - _armed_at_s(run) <= 3.0 + 0.03
