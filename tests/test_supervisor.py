"""The flight supervisor without sockets (offboard/daemon/supervisor.py): fed a vehicle's state and tick
times, phase by phase; it answers setpoints, the reason the law must stop, and the hand-over to ask for.

The vehicle's state comes through the same StateAssembler the daemon feeds (MAVLink messages built by
the codec, no link). Outcomes are asserted as types; the stop texts are checked against the texts the
daemon's event log and recordings have always held (offboard/daemon/outcome.py's templates)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from offboard.control.types import Reference
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.legs import HoldLeg, SourceLeg, TakeoffLeg
from offboard.daemon.mission import Hover, Mission, MissionRunner
from offboard.daemon.outcome import (
    STOP_CAUSES,
    DaemonResult,
    FlightRecord,
    HandOver,
    LoopSummary,
    Phase,
    Stop,
    StopCause,
    StopKind,
    parse_stop,
)
from offboard.daemon.output import LawOutput, OutputStep
from offboard.daemon.setpoint import IDLE, RateSetpoint
from offboard.daemon.state import StateAssembler
from offboard.daemon.supervisor import AfterLastLeg, FlightSupervisor
from offboard.mavlink.codec import MavCodec

SETTINGS = load_daemon_settings()
PERIOD_S = 0.01
OFFBOARD, LOITER = 6 << 16, (4 << 16) | (3 << 24)  # PX4 custom modes
MAV = MavCodec(1, 1).mav


class Vehicle:
    """A PX4 as the daemon's state assembler sees it: HEARTBEATs, ATTITUDE and LOCAL_POSITION_NED."""

    def __init__(self) -> None:
        self.asm = StateAssembler(loop_rate_hz=1 / PERIOD_S)
        self.t_s = 1.0
        self.z_up_m = 0.0
        self.heartbeat(OFFBOARD, armed=True)

    def heartbeat(self, custom_mode: int, armed: bool) -> None:
        for _ in range(2):  # a change is taken from two HEARTBEATs in a row
            self.asm.update(MAV.heartbeat_encode(2, 12, (128 if armed else 0) | 1, custom_mode, 4), self.t_s)

    def sample(self, t_s: float | None = None, rx_s: float | None = None) -> None:
        """Attitude and position at vehicle time *t_s* (received at *rx_s*, default the same)."""
        self.t_s = t_s if t_s is not None else self.t_s + PERIOD_S
        ms = round(self.t_s * 1e3)
        rx = self.t_s if rx_s is None else rx_s
        self.asm.update(MAV.attitude_encode(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), rx)
        self.asm.update(MAV.local_position_ned_encode(ms, 0.0, 0.0, -self.z_up_m, 0.0, 0.0, 0.0), rx)


def _mission(hold_s: float = 0.05, z_up_m: float = 1.5) -> Mission:
    return Mission("test", [Hover(kind="hover", hold_s=hold_s, position_enu_m=(0.0, 0.0, z_up_m), yaw_enu_rad=0.0,
                                  acceptance_m=0.5)])


def _flying(legs: Any = None, **kw: Any) -> tuple[FlightSupervisor, Vehicle]:
    """A supervisor connected to a PX4 armed in OFFBOARD, in the flying phase (no tick yet)."""
    v = Vehicle()
    v.sample()
    if legs is None:
        legs = [TakeoffLeg(1.5, 30.0), SourceLeg(MissionRunner(_mission()))]
    sup = FlightSupervisor(SETTINGS.daemon, v.asm, LawOutput(SETTINGS.controller), legs, **kw)
    sup.connected("px4")
    sup.enter(Phase.ARMING)
    sup.start_offboard()
    return sup, v


def _tick(sup: FlightSupervisor, v: Vehicle, n: int = 1) -> None:
    for _ in range(n):
        v.sample()
        sup.tick(v.t_s)  # lockstep-like: ages by vehicle time


# --- stops: causes, kinds, the texts the recordings hold -------------------------------------------

def test_every_cause_has_a_kind_and_its_text_round_trips() -> None:
    assert set(STOP_CAUSES) == set(StopCause)
    for cause in StopCause:
        for detail, note in (("x", ""), ("1.5 m within 30 s", "and more; even more")):
            stop = Stop(cause, detail if "{detail}" in cause.template else "", note)
            back = parse_stop(stop.text)
            assert back.text == stop.text, cause
            if cause not in (StopCause.COMMAND_UNANSWERED, StopCause.OTHER):
                assert back.cause is cause and back.kind is cause.kind, (cause, back)


def test_stop_texts_are_those_the_event_log_always_had() -> None:
    # What the daemon logged before the redesign (recordings hold them; docs quote them).
    assert Stop(StopCause.MISSION_COMPLETE).text == "mission complete"
    assert Stop(StopCause.SIGNAL).text == "stop requested (signal)"
    assert Stop(StopCause.DISARMED).text == "the vehicle disarmed (failsafe or another client)"
    assert Stop(StopCause.MODE_CHANGED, "AUTO.LOITER").text == "mode changed to AUTO.LOITER by someone else"
    assert Stop(StopCause.REBOOTED).text == "vehicle rebooted (timestamps went back)"
    stale = Stop(StopCause.TELEMETRY_STALE, "300 ms", "the vehicle's clock went back to 0.000 s (from 14.990 s): "
                 "a reboot, if it persists")
    assert stale.text == ("telemetry stale (300 ms); the vehicle's clock went back to 0.000 s (from 14.990 s): a "
                          "reboot, if it persists")
    assert parse_stop(stale.text) == stale
    assert parse_stop("geofence breached at (0.0, 0.0, 6.01)") == Stop(StopCause.GEOFENCE, "(0.0, 0.0, 6.01)")
    assert parse_stop("take-off did not reach 1.5 m within 0.5 s").cause is StopCause.TAKEOFF_TIMEOUT
    assert parse_stop("SET_MODE: no COMMAND_ACK from system 1 after 4 tries").cause is StopCause.COMMAND_UNANSWERED
    assert parse_stop("something a later version says") == Stop(StopCause.OTHER, "something a later version says")
    kinds = {c.kind for c in StopCause}
    assert kinds == set(StopKind)


def _result(stop: Stop, handover: HandOver) -> DaemonResult:
    return DaemonResult("px4", stop, handover, [], [], None, False, False, LoopSummary(), FlightRecord())


def test_a_flight_is_ok_when_completed_or_requested_and_handed_over() -> None:
    done = _result(Stop(StopCause.MISSION_COMPLETE), HandOver("AUTO.LAND", confirmed=True))
    assert done.ok and done.reason == "mission complete"
    signal = _result(Stop(StopCause.SIGNAL), HandOver("AUTO.LOITER", confirmed=False))
    assert not signal.ok
    assert signal.reason == "stop requested (signal); and the hand-over to AUTO.LOITER was not confirmed"
    assert not _result(Stop(StopCause.GEOFENCE, "(0, 0, 7)"), HandOver("AUTO.LOITER", confirmed=True)).ok
    assert not _result(Stop(StopCause.MODE_CHANGED, "POSCTL"), HandOver()).ok


# --- before offboard control -------------------------------------------------------------------

def test_before_offboard_control_it_streams_idle_setpoints() -> None:
    v = Vehicle()
    v.sample()
    sup = FlightSupervisor(SETTINGS.daemon, v.asm, LawOutput(SETTINGS.controller))
    for phase in (Phase.CONNECT, Phase.STARTING, Phase.PREROLL, Phase.ARMING):
        sup.enter(phase)
        sup.tick(v.t_s)
        assert sup.setpoint == IDLE and sup.streaming and sup.pending is None
    assert [p for _, p in sup.phases] == [Phase.CONNECT, Phase.STARTING, Phase.PREROLL, Phase.ARMING]
    assert sup.record.rows == {}  # the law never stepped


# --- legs ----------------------------------------------------------------------------------------

def test_the_take_off_hands_over_to_the_mission_within_the_same_tick() -> None:
    sup, v = _flying()
    _tick(sup, v)
    assert isinstance(sup.leg, TakeoffLeg) and sup.record.rows["takeoff"] == [1.0]
    assert sup.record.rows["target_z"] == [1.5]  # 1.5 m above the start
    assert sup.setpoint.thrust_norm > 0.5  # climbing
    v.z_up_m = 1.2 + 1e-9  # 80 % of the climb
    n = len(sup.events.entries)
    _tick(sup, v)
    t = v.t_s
    assert sup.events.entries[n:n + 2] == [(t, "take-off complete; mission started"), (t, "segment 0 (hover) started")]
    assert isinstance(sup.leg, SourceLeg) and sup.record.rows["takeoff"][-1] == 0.0
    assert sup.record.rows["t_s"][-1] == t and sup.pending is None


def test_the_last_leg_done_ends_the_flight_in_mission_mode() -> None:
    sup, v = _flying(legs=[SourceLeg(MissionRunner(_mission(hold_s=0.05)))])
    v.z_up_m = 1.5
    ended: list[tuple[str, bool]] = []
    sup.on_leg_end.append(lambda leg, completed: ended.append((leg.name, completed)))
    _tick(sup, v, 4)
    assert sup.pending is None
    _tick(sup, v, 4)  # reached, held 0.05 s: done
    assert sup.pending == Stop(StopCause.MISSION_COMPLETE) and sup.legs_finished
    assert ended == [("mission", True)]
    plan = sup.law_stopped(sup.pending)
    assert plan is not None and plan.phase is Phase.LANDING and plan.mode == "AUTO.LAND" and plan.fallback is None
    assert sup.phase is Phase.LANDING and sup.stop == Stop(StopCause.MISSION_COMPLETE)
    assert sup.events.entries[-1] == (sup.stopped_at_s, "law stopped: mission complete")


def test_a_segment_that_cannot_be_planned_fails_the_flight_instead_of_completing_it() -> None:
    # Given a waypoints segment that, from where the vehicle really is, would cross the geofence
    from offboard.daemon.mission import Waypoints
    from offboard.trajectory.limits import Limits

    tight = dataclasses.replace(Limits.from_settings(SETTINGS), geofence_min_enu_m=(-1.0, -1.0, -1.0),
                                geofence_max_enu_m=(6.0, 6.0, 10.0))
    seg = Waypoints(kind="waypoints", speed_m_s=3.0, points_enu_m=[(5.9, 0.0, 1.5), (5.9, 5.9, 1.5)])
    sup, v = _flying(legs=[SourceLeg(MissionRunner(Mission("m", [seg]), limits=tight))])
    v.z_up_m = 1.5
    # When it is asked for its reference
    _tick(sup, v)
    # Then the law stops as failed (no "mission complete", no landing as planned): a hand-over
    assert sup.pending is not None and sup.pending.cause is StopCause.REFERENCE_FAILED
    assert sup.pending.kind is StopKind.FAILED and "geofence" in sup.pending.detail
    plan = sup.law_stopped(sup.pending)
    assert plan is not None and plan.phase is Phase.HANDOVER


def test_holding_after_the_last_leg_until_a_leg_is_added() -> None:
    """API mode: the legs done, the supervisor holds the last one's end at rest; a leg added while
    flying is flown from the next tick, and its end is told."""
    sup, v = _flying(legs=[SourceLeg(MissionRunner(_mission(hold_s=0.0)))], after_last_leg=AfterLastLeg.HOLD)
    v.z_up_m = 1.5
    ended: list[tuple[Any, bool]] = []
    sup.on_leg_end.append(lambda leg, completed: ended.append((leg, completed)))
    _tick(sup, v, 30)
    assert sup.legs_finished and sup.pending is None and len(ended) == 1
    assert sup.record.rows["target_z"][-1] == 1.5
    second = SourceLeg(MissionRunner(_mission(hold_s=0.0, z_up_m=2.0)), name="goto")
    sup.add_leg(second)
    assert not sup.legs_finished
    _tick(sup, v)
    assert sup.leg is second and sup.record.rows["target_z"][-1] == 2.0
    v.z_up_m = 2.0
    _tick(sup, v, 2)
    assert ended[-1] == (second, True) and sup.legs_finished and sup.pending is None


def test_replacing_the_legs_abandons_the_current_one() -> None:
    sup, v = _flying(after_last_leg=AfterLastLeg.HOLD)
    ended: list[tuple[str, bool]] = []
    sup.on_leg_end.append(lambda leg, completed: ended.append((leg.name, completed)))
    _tick(sup, v)
    assert isinstance(sup.leg, TakeoffLeg)
    target = Reference(pos_enu_m=(3.0, 0.0, 1.0), yaw_rad=0.0)

    class Point:  # a ReferenceSource: a live stream's newest target, say
        def __init__(self) -> None:
            self.log: list[tuple[float, str]] = []
            self.done = False

        def reference(self, t_s: float, state: Any) -> Reference:
            return target

    sup.replace_legs(SourceLeg(Point(), name="stream", event_kind="daemon"))
    assert ended == [("take-off", False), ("mission", False)]
    _tick(sup, v)
    assert sup.leg is not None and sup.leg.name == "stream" and sup.record.rows["target_x"][-1] == 3.0


def test_with_no_leg_it_holds_where_the_vehicle_is() -> None:
    sup, v = _flying(legs=[], after_last_leg=AfterLastLeg.HOLD)
    v.z_up_m = 0.7
    _tick(sup, v, 3)
    assert isinstance(sup.leg, HoldLeg) and sup.pending is None
    assert sup.record.rows["target_z"] == [0.7, 0.7, 0.7]


# --- the stops of a tick -------------------------------------------------------------------------

def test_someone_elses_mode_change_stops_the_stream_at_once_and_asks_nothing() -> None:
    sup, v = _flying()
    _tick(sup, v)
    v.heartbeat(LOITER, armed=True)
    _tick(sup, v)
    assert sup.pending == Stop(StopCause.MODE_CHANGED, "AUTO.LOITER") and sup.external and not sup.streaming
    assert sup.law_stopped(sup.pending) is None and sup.phase is Phase.DONE


def test_a_disarm_by_someone_else_is_external() -> None:
    sup, v = _flying()
    _tick(sup, v)
    v.heartbeat(OFFBOARD, armed=False)
    _tick(sup, v)
    assert sup.pending is not None and sup.pending.cause is StopCause.DISARMED
    assert sup.pending.kind is StopKind.EXTERNAL and not sup.streaming


def test_stale_telemetry_by_vehicle_time_and_by_receive_time() -> None:
    sup, v = _flying()
    _tick(sup, v)
    sup.tick(v.t_s + 0.29)  # lockstep: the tick's time minus the state's
    assert sup.pending is None
    sp = sup.setpoint
    sup.tick(v.t_s + 0.31)
    assert sup.pending == Stop(StopCause.TELEMETRY_STALE, "310 ms") and sup.setpoint == sp  # the last one kept
    sup2, v2 = _flying()
    v2.sample(rx_s=100.0)
    sup2.tick(v2.t_s, rx_now_s=100.2)  # a real link: ages on the receive clock
    assert sup2.pending is None
    sup2.tick(v2.t_s, rx_now_s=100.4)
    assert sup2.pending == Stop(StopCause.TELEMETRY_STALE, "400 ms")


def test_the_geofence() -> None:
    sup, v = _flying()
    v.z_up_m = SETTINGS.daemon.geofence.max_enu_m[2] + 0.5
    _tick(sup, v)
    assert sup.pending is not None and sup.pending.cause is StopCause.GEOFENCE
    assert sup.pending.detail == "(0.0, 0.0, 50.5)"


def test_a_reboot_stops_the_law() -> None:
    sup, v = _flying()
    _tick(sup, v)
    v.asm.reboots = 1
    _tick(sup, v)
    assert sup.pending == Stop(StopCause.REBOOTED)


def test_an_output_stage_that_refuses_stops_the_law_and_keeps_the_last_setpoint() -> None:
    class Refusing(LawOutput):
        refuse = False

        def step(self, inputs: Any, ref: Reference) -> OutputStep:
            if self.refuse:
                raise ValueError("thrust nan outside [0, 1]")
            return super().step(inputs, ref)

    v = Vehicle()
    v.sample()
    out = Refusing(SETTINGS.controller)
    sup = FlightSupervisor(SETTINGS.daemon, v.asm, out, [HoldLeg()], after_last_leg=AfterLastLeg.HOLD)
    sup.connected("px4")
    sup.enter(Phase.ARMING)
    sup.start_offboard()
    _tick(sup, v)
    sp = sup.setpoint
    out.refuse = True
    _tick(sup, v)
    assert sup.pending == Stop(StopCause.CONTROLLER, "thrust nan outside [0, 1]") and sup.setpoint is sp


def test_a_pluggable_output_stage_flies_the_reference_itself() -> None:
    """The supervisor does not care what turns the reference into a setpoint: a stage that sends the
    reference (the autopilot's own position control, issue 19) gets the same checks and records."""
    seen: list[Reference] = []

    class Passthrough(LawOutput):
        def step(self, inputs: Any, ref: Reference) -> OutputStep:
            seen.append(ref)
            return dataclasses.replace(super().step(inputs, ref), setpoint=RateSetpoint(0.5, (0.0, 0.0, 0.0)))

    v = Vehicle()
    v.sample()
    sup = FlightSupervisor(SETTINGS.daemon, v.asm, Passthrough(SETTINGS.controller), [TakeoffLeg(1.5, 30.0)],
                           after_last_leg=AfterLastLeg.HOLD)
    sup.connected("px4")
    sup.enter(Phase.ARMING)
    sup.start_offboard()
    _tick(sup, v, 3)
    assert [r.pos_enu_m[2] for r in seen] == [1.5, 1.5, 1.5] and sup.setpoint == RateSetpoint(0.5, (0.0, 0.0, 0.0))


# --- requests and hand-overs ---------------------------------------------------------------------

def test_a_signal_hands_over_to_hold_with_land_as_the_fallback() -> None:
    sup, v = _flying()
    _tick(sup, v)
    sup.request(Stop(StopCause.SIGNAL))
    sp = sup.setpoint
    _tick(sup, v)
    assert sup.pending == Stop(StopCause.SIGNAL) and sup.setpoint == sp  # the law no longer steps
    plan = sup.law_stopped(sup.pending)
    assert plan is not None and (plan.phase, plan.mode, plan.fallback) == (Phase.HANDOVER, "AUTO.LOITER", "AUTO.LAND")
    # While the mode change is negotiated the law holds; its stops are no longer taken.
    rows = len(sup.record.rows["t_s"])
    _tick(sup, v)
    assert len(sup.record.rows["t_s"]) == rows + 1 and sup.record.rows["flying"][-1] == 0.0
    sup.tick(v.t_s + 1.0)  # stale: the setpoint is kept, nothing else happens
    assert sup.pending == Stop(StopCause.SIGNAL) and sup.streaming
    sup.handed_over(HandOver("AUTO.LOITER", confirmed=True))
    assert not sup.streaming and sup.events.entries[-1][1] == "hand-over to AUTO.LOITER confirmed"
    sup.finish()
    assert [p for _, p in sup.phases][-3:] == [Phase.FLYING, Phase.HANDOVER, Phase.DONE]


def test_a_land_request_lands_and_handover_land_has_no_fallback() -> None:
    sup, v = _flying()
    _tick(sup, v)
    with pytest.raises(ValueError, match="not a request"):
        sup.request(Stop(StopCause.GEOFENCE, "(0, 0, 0)"))
    sup.request(Stop(StopCause.LAND_REQUESTED, "api"))
    sup.request(Stop(StopCause.SIGNAL))  # the first request counts
    _tick(sup, v)
    assert sup.pending is not None and sup.pending.text == "land requested (api)"
    plan = sup.law_stopped(sup.pending)
    assert plan is not None and (plan.phase, plan.mode) == (Phase.LANDING, "AUTO.LAND")
    cfg = dataclasses.replace(SETTINGS.daemon, handover="land")
    v2 = Vehicle()
    v2.sample()
    sup2 = FlightSupervisor(cfg, v2.asm, LawOutput(SETTINGS.controller))
    sup2.connected("ardupilot")
    plan2 = sup2.law_stopped(Stop(StopCause.HANDOVER_REQUESTED, "api"))
    assert plan2 is not None and (plan2.mode, plan2.fallback) == ("LAND", None)


def test_event_times_never_go_back() -> None:
    sup, v = _flying()
    _tick(sup, v)
    t = sup.events.entries[-1][0]
    sup.events.add_at(t - 5.0, "a line stamped before the previous one")
    assert sup.events.entries[-1][0] == t
    assert all(math.isfinite(e[0]) for e in sup.events.entries)
