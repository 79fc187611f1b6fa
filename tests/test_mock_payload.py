"""Payload mass change in flight (issue 6): :meth:`Multirotor.set_payload`, the mock config's ``payload``
schedule, the vehicle loop applying it on the lockstep clock, and its trace in truth and recording.

Expected values come from Newton's law with the payload at rest relative to the body (so v and ω are
continuous and only m and J change): at the old hover thrust T = m0 g, the new mass m1 sinks with
a_z = g − T/m1 = g (1 − m0/m1) (NED, down positive); every force term scales with 1/m, so a twin
vehicle without payload predicts the loaded one's acceleration exactly.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from mcap_checks import validate_recording

from offboard.conf import ConfigError
from offboard.hil.scenario import HIL_DIR, load_scenario
from offboard.recording import McapRecording, Recorder
from sitl_mock.config import load_mock_config
from sitl_mock.multirotor import Multirotor, MultirotorState, load_vehicle
from sitl_mock.testing import Gcs, LockstepController, mock_config
from sitl_mock.vehicle import MockVehicle

#: The numbers below are the paper quadrotor's (2 kg, thrust/weight 3, hover 0.5), not the
#: personality's default SITL airframe (tests/test_mock_sitl_vehicles.py covers those).
VEHICLE = "quad-x"

NO_DRAG = "airframe.drag_coeff_frd_n_per_m_s=[0, 0, 0]"
ALT = (0.0, 0.0, -10.0)  # NED m
G = 9.81  # config/vehicles/quad-x.yaml gravity_m_s2
M0 = 2.0  # quad-x mass_kg
J0 = (6.114e-3, 6.114e-3, 1.223e-2)  # quad-x ixx, iyy, izz


def hovering(*sets: str) -> Multirotor:
    m = Multirotor(load_vehicle("quad-x", sets))
    m.reset(m.hover_state(ALT))
    return m


def flying_state() -> MultirotorState:
    """Moving, tilted, turning: a state in which continuity means something."""
    c, s = math.cos(0.15), math.sin(0.15)  # 0.3 rad about an oblique axis
    n = math.sqrt(1 + 0.25 + 0.04)
    return MultirotorState(pos_ned_m=ALT, vel_ned_m_s=(1.0, -0.5, 0.3),
                           q_ned_frd=(c, s / n, 0.5 * s / n, 0.2 * s / n),
                           omega_frd_rad_s=(0.2, -0.1, 0.05), rotor_rad_s=(400.0, 390.0, 410.0, 405.0))


# ---------------------------------------------------------------------------------------- physics
def test_plus_30_pct_at_the_old_hover_thrust_sinks_at_g_times_1_minus_m0_over_m1() -> None:
    m = hovering(NO_DRAG)
    m.step(0.5, (0.0, 0.0, 0.0))  # hover_throttle: exactly the weight of 2 kg
    assert m.accel_ned_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    m.set_payload(0.3 * M0)
    assert m.mass_kg == pytest.approx(1.3 * M0, rel=1e-15) and m.payload_kg == pytest.approx(0.6, rel=1e-15)
    a_expected = G * (1.0 - 1.0 / 1.3)  # 2.2638 m/s², down
    n = 500
    for _ in range(n):
        m.step(0.5, (0.0, 0.0, 0.0))
        assert m.accel_ned_m_s2 == pytest.approx((0.0, 0.0, a_expected), rel=1e-12, abs=1e-12)
    t = n * 0.001
    assert m.vel_ned_m_s == pytest.approx((0.0, 0.0, a_expected * t), rel=1e-10, abs=1e-12)
    assert m.pos_ned_m == pytest.approx((0.0, 0.0, ALT[2] + 0.5 * a_expected * t * t), rel=1e-10, abs=1e-12)
    assert m.omega_frd_rad_s == (0.0, 0.0, 0.0)  # a centred payload exerts no torque


def test_the_hover_throttle_of_the_airframe_no_longer_holds_a_heavier_vehicle_but_its_hover_speed_does() -> None:
    m = hovering(NO_DRAG)
    m.set_payload(0.6)
    # The thrust curve is the motors': hover rotor speed is now √(m1 g / 4b); hover_state uses it.
    assert m.hover_rotor_rad_s == pytest.approx(math.sqrt(2.6 * G / (4 * 3.16e-5)), rel=1e-12)
    assert m.max_rotor_rad_s == pytest.approx(math.sqrt(58.86 / 4 / 3.16e-5), rel=1e-12)  # unchanged


def test_velocity_rates_and_everything_else_are_continuous_across_the_change() -> None:
    m = Multirotor(load_vehicle("quad-x"))  # with drag
    m.reset(flying_state())
    for _ in range(50):
        m.step(0.55, (0.3, -0.2, 0.1))
    before = m.state
    t_before = m.t_s
    m.set_payload(0.6)
    assert m.state == before and m.t_s == t_before  # nothing jumps: the payload moved with the body
    v0 = m.vel_ned_m_s
    m.step(0.55, (0.3, -0.2, 0.1))
    a = m.accel_ned_m_s2
    # One step changes v by a·dt only (|a| is a few m/s²): continuous, no impulse.
    assert m.vel_ned_m_s == pytest.approx(tuple(v + ai * 0.001 for v, ai in zip(v0, a, strict=True)), abs=1e-12)


def test_every_force_scales_with_one_over_the_new_mass_drag_included() -> None:
    """Twins from one state, one loaded: thrust, drag and the rate loop are mass-independent inputs,
    so (a − g ẑ) of the loaded twin is the light twin's × m0/m1, to rounding."""
    light, heavy = Multirotor(load_vehicle("quad-x")), Multirotor(load_vehicle("quad-x"))
    for m in (light, heavy):
        m.reset(flying_state())
    heavy.set_payload(0.6, inertia_kg_m2=J0)  # inertia kept: the rotational paths stay identical
    for k in range(20):
        light.step(0.6, (0.2, 0.1, -0.1), (2.0, -1.0, 0.0))
        heavy.step(0.6, (0.2, 0.1, -0.1), (2.0, -1.0, 0.0))
        if k == 0:  # same state at the step start: the accelerations compare exactly
            al, ah = light.accel_ned_m_s2, heavy.accel_ned_m_s2
            assert (ah[0], ah[1], ah[2] - G) == pytest.approx(
                (al[0] * M0 / 2.6, al[1] * M0 / 2.6, (al[2] - G) * M0 / 2.6), rel=1e-12)
            assert heavy.omega_frd_rad_s == light.omega_frd_rad_s


@pytest.mark.parametrize("inertia, scale", [(None, (1.3, 1.3, 1.3)), ((2 * J0[0], J0[1], 4 * J0[2]), (2.0, 1.0, 4.0))],
                         ids=["scaled-with-mass", "given"])
def test_angular_acceleration_scales_with_one_over_the_inertia(inertia: Any, scale: tuple[float, ...]) -> None:
    # From rest (ω = 0: no gyroscopic term) the first step's torque is the same for both twins,
    # so ω after one step is τ dt / J: the loaded one's is the light one's / scale, per axis.
    light, heavy = hovering(), hovering()
    heavy.set_payload(0.6, inertia)
    assert heavy.inertia_kg_m2 == pytest.approx(tuple(j * s for j, s in zip(J0, scale, strict=True)), rel=1e-12)
    light.step(0.5, (1.0, 1.0, 1.0))
    heavy.step(0.5, (1.0, 1.0, 1.0))
    wl, wh = light.omega_frd_rad_s, heavy.omega_frd_rad_s
    assert all(abs(w) > 1e-4 for w in wl)
    assert wh == pytest.approx(tuple(w / s for w, s in zip(wl, scale, strict=True)), rel=1e-12)


def test_dropping_the_payload_restores_the_airframe_exactly() -> None:
    m = hovering(NO_DRAG)
    m.set_payload(0.6)
    m.set_payload(0.0)
    assert (m.mass_kg, m.inertia_kg_m2) == (M0, J0)
    m.step(0.5, (0.0, 0.0, 0.0))
    assert m.accel_ned_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    m.set_payload(-0.5)  # lighter than the vehicle file: climbs at g (1 − m0/m1) < 0
    m.step(0.5, (0.0, 0.0, 0.0))
    assert m.accel_ned_m_s2[2] == pytest.approx(G * (1 - M0 / 1.5), rel=1e-12)


@pytest.mark.parametrize("payload, inertia, match", [
    (-2.0, None, "must stay > 0"), (-3.0, None, "must stay > 0"), (math.nan, None, "must stay > 0"),
    (0.5, (1e-3, 0.0, 1e-3), "inertia"), (0.5, (1e-3, math.inf, 1e-3), "inertia")])
def test_impossible_payloads_raise_and_change_nothing(payload: float, inertia: Any, match: str) -> None:
    m = hovering()
    with pytest.raises(ValueError, match=match):
        m.set_payload(payload, inertia)
    assert (m.mass_kg, m.inertia_kg_m2) == (M0, J0)


# ---------------------------------------------------------------------------------------- config
def payload_cfg(events: Any, source: str = "scenario.yaml") -> Any:
    return load_mock_config("px4", VEHICLE, overrides=[({"payload": events}, source)])


def test_the_schedule_accepts_kilograms_and_percent_and_adds_up() -> None:
    cfg = payload_cfg([{"t_s": 25.0, "add_mass_pct": 30.0}, {"t_s": 40.0, "add_mass_kg": -0.6},
                       {"t_s": 41.0, "add_mass_kg": 0.1, "inertia_kg_m2": [7e-3, 7e-3, 1.3e-2]}])
    sched = cfg.payload_schedule()
    assert [t for t, _, _ in sched] == [25_000_000, 40_000_000, 41_000_000]
    assert [p for _, p, _ in sched] == pytest.approx([0.6, 0.0, 0.1], abs=1e-15)
    assert sched[2][2].inertia_kg_m2 == (7e-3, 7e-3, 1.3e-2)
    assert load_mock_config("px4").payload == []  # config/mock/defaults.yaml: none


def test_an_event_between_physics_steps_applies_at_the_next_step_boundary() -> None:
    cfg = payload_cfg([{"t_s": 1.0005, "add_mass_kg": 0.5}])  # physics_dt_s = 1 ms
    assert cfg.payload_schedule()[0][0] == 1_001_000


@pytest.mark.parametrize("events, match", [
    ([{"t_s": 1.0, "mass_kg": 0.6}], r"scenario\.yaml: payload\[0\]\.mass_kg: unknown key 'mass_kg'"),
    ([{"t_s": 1.0}], r"scenario\.yaml: payload\[0\]: give exactly one of add_mass_kg and add_mass_pct"),
    ([{"t_s": 1.0, "add_mass_kg": 0.6, "add_mass_pct": 30}], "exactly one of"),
    ([{"add_mass_kg": 0.6}], r"payload\[0\]: missing key 't_s'"),
    ([{"t_s": -1.0, "add_mass_kg": 0.6}], r"payload\[0\]\.t_s: must be >= 0"),
    ([{"t_s": 1.0, "add_mass_kg": -2.0}], r"scenario\.yaml: payload\[0\]: the mass after this event would be 0 kg"),
    ([{"t_s": 1.0, "add_mass_pct": 50}, {"t_s": 2.0, "add_mass_pct": -160}],
     r"scenario\.yaml: payload\[1\]: the mass after this event would be -0\.2 kg"),
    ([{"t_s": 2.0, "add_mass_kg": 0.1}, {"t_s": 2.0, "add_mass_kg": 0.1}], r"payload\[1\]\.t_s: .* not after"),
    ([{"t_s": 1.0, "add_mass_kg": 0.1, "inertia_kg_m2": [1e-3, -1e-3, 1e-3]}],
     r"payload\[0\]\.inertia_kg_m2\[1\]: must be > 0"),
    ({"t_s": 1.0, "add_mass_kg": 0.1}, r"payload: expected a list"),
])
def test_bad_schedules_are_config_errors_naming_the_key_and_file(events: Any, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        payload_cfg(events)


def test_the_hil_scenario_takes_off_nominal_and_adds_30_pct_mid_hover() -> None:
    sc = load_scenario(HIL_DIR / "payload-30pct.yaml")  # validates the mock section too
    assert "plant" not in sc.mock  # the nominal 2 kg at take-off
    cfg = load_mock_config("px4", overrides=[(sc.mock, sc.path)])
    assert cfg.plant.mass_kg == M0
    ((t_us, payload_kg, _),) = cfg.payload_schedule()
    assert payload_kg == pytest.approx(0.3 * M0, rel=1e-12)
    assert t_us == 30_500_000  # inside both personalities' settled hold (see the scenario's comment)


# ---------------------------------------------------------------------------------------- vehicle
LOCKSTEP = ["time.lockstep=true", "time.hold_until_first_grant=true", "time.lockstep_timeout_wall_s=5"]
T_EVENT_MS = 302  # not a multiple of the 4 ms frame: applied inside a frame, at its own step


async def test_the_vehicle_applies_the_event_at_its_step_in_lockstep_and_records_it(tmp_path: Path) -> None:
    payload = f"payload=[{{t_s: {T_EVENT_MS / 1000}, add_mass_pct: 30}}]"
    cfg, p_vehicle, p_client = mock_config("px4", [*LOCKSTEP, payload], vehicle=VEHICLE)
    at_event: dict[str, Any] = {}
    frames: dict[int, tuple[float, tuple[float, float, float]]] = {}
    path = tmp_path / "mock.mcap"
    with Recorder(path) as rec:
        async with Gcs(f"udpin:127.0.0.1:{p_client}", ("127.0.0.1", p_vehicle)) as gcs:
            veh: MockVehicle

            def on_event(ev: Any) -> None:
                if ev.kind == "payload":
                    at_event.update(t_us=veh.t_us, physics_t_s=veh.physics.t_s, mass_kg=veh.physics.mass_kg,
                                    detail=ev.detail, t_s=ev.t_s)

            def script(t_ms: int, frame: list[Any]) -> tuple[tuple[float, float, float], float]:
                if t_ms in (20, 60, 100):
                    gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))  # arm
                if t_ms in (140, 180, 220):
                    gcs.send(gcs.mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))  # OFFBOARD
                frames[t_ms] = (veh.physics.mass_kg, veh.physics.accel_ned_m_s2)
                return (0.0, 0.0, 0.0), 0.65  # climbing by ~160 ms

            async with MockVehicle(cfg, on_event=on_event, recorder=rec) as veh:
                await LockstepController(gcs, 4, script).run(400)
                assert veh.mode == "OFFBOARD" and veh.truth.pos_ned_m[2] < -0.05  # airborne at the change
                assert veh.truth.mass_kg == pytest.approx(2.6, rel=1e-12)
                events = veh.events_of("payload")
    # Exactly once, between the physics step ending at 302 ms and the next one.
    assert len(events) == 1
    assert at_event["t_us"] == T_EVENT_MS * 1000 and at_event["t_s"] == T_EVENT_MS / 1000
    assert at_event["physics_t_s"] == pytest.approx(T_EVENT_MS / 1000, abs=1e-12)  # 302 steps done
    assert at_event["mass_kg"] == pytest.approx(2.6, rel=1e-12)
    assert at_event["detail"] == "+0.60 kg at 0.302 s (mass 2.600 kg)"
    assert frames[300][0] == M0 and frames[304][0] == pytest.approx(2.6, rel=1e-12)
    # Same thrust (0.65, rotors long settled), so (a_z − g) shrinks by m0/m1 across the change.
    (_, a_before), (_, a_after) = frames[300], frames[304]
    assert (a_after[2] - G) / (a_before[2] - G) == pytest.approx(M0 / 2.6, rel=2e-3)
    # The recording: the event, and mass_kg on /truth/disturbance switching on the 20 ms grid.
    validate_recording(path)
    by: dict[str, list[Any]] = {}
    for msg in McapRecording(path).messages():
        by.setdefault(msg.topic, []).append(msg.data)
    assert [(e["t_s"], e["text"]) for e in by["/events"] if e["kind"] == "payload"] == [
        (0.302, "+0.60 kg at 0.302 s (mass 2.600 kg)")]
    mass = {round(r["t_s"] * 1000): r["mass_kg"] for r in by["/truth/disturbance"]}
    assert mass[0] == mass[300] == M0 and mass[320] == mass[400] == pytest.approx(2.6, rel=1e-12)


async def test_an_event_at_t_0_applies_before_the_first_step() -> None:
    cfg, _, _ = mock_config("px4", [*LOCKSTEP, "payload=[{t_s: 0.0, add_mass_kg: 0.4}]"], vehicle=VEHICLE)
    async with MockVehicle(cfg) as veh:
        assert veh.physics.mass_kg == pytest.approx(2.4, rel=1e-12) and veh.physics.t_s == 0.0
        assert [(e.t_s, e.detail) for e in veh.events_of("payload")] == [(0.0, "+0.40 kg at 0.000 s (mass 2.400 kg)")]
