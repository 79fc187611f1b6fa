"""The output stage: from the reference the supervisor flies to the setpoint that is sent.

One protocol, :class:`OutputStage`, so the supervisor does not care what turns a reference into a
setpoint: :class:`LawOutput` (the NDO-SBC law or the PID → collective thrust + body rates →
SET_ATTITUDE_TARGET, :mod:`offboard.daemon.setpoint`) or :class:`AutopilotOutput` (the autopilot's own
position control, ``controller.variant: autopilot``: the reference itself → SET_POSITION_TARGET_LOCAL_NED,
:mod:`offboard.daemon.position_target`); :func:`make_output` picks the one of the settings. A stage never
returns a setpoint that must not be sent: it raises ``ValueError`` (``UnsafeSetpoint``,
``NonFiniteInputError``) and the supervisor stops the law instead (``controller: …``), keeping the
previous setpoint. Everything around it — the sequencing, the supervisor's checks (stale telemetry,
geofence, someone else's mode change), the hand-over, the recording — is the same for both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from offboard.control import make_controller, make_velocity_filter
from offboard.control.config import AUTOPILOT_VARIANT, ControllerConfig
from offboard.control.thrust_model import ThrustModel
from offboard.control.types import ControlOutput, Reference, Vec3, VehicleState
from offboard.control.velocity_filter import VelocityConsistencyFilter
from offboard.daemon import position_target as pt
from offboard.daemon.autopilot import AutopilotKind
from offboard.daemon.config import DaemonSettings
from offboard.daemon.lawstep import LawInputs
from offboard.daemon.position_target import PositionTarget
from offboard.daemon.setpoint import IDLE, RateSetpoint, encode, rate_setpoint
from offboard.trajectory.limits import Limits

#: What an output stage sends.
Setpoint = RateSetpoint | PositionTarget

class FlightSink(Protocol):
    """Where a flight's records go (:class:`offboard.recording.writer.Recorder` is one)."""

    def event(self, t_s: float, kind: str, text: str) -> None: ...

    def state(self, t_s: float, st: VehicleState) -> None: ...

    def control(self, t_s: float, out: ControlOutput, ref: Reference) -> None: ...

    def reference(self, t_s: float, ref: Reference) -> None: ...

    def setpoint(self, t_s: float, thrust_norm: float, body_rates_frd_rad_s: Vec3, time_boot_ms: int) -> None: ...

    def position_target(self, t_s: float, time_boot_ms: int, coordinate_frame: int, type_mask: int, pos_ned_m: Vec3,
                        vel_ned_m_s: Vec3, acc_ned_m_s2: Vec3, yaw_ned_rad: float,
                        yaw_rate_ned_rad_s: float) -> None: ...


@dataclass(frozen=True, slots=True)
class OutputStep:
    """One step of an output stage: the setpoint to send and, for a law, its output (signals)."""

    setpoint: Setpoint
    output: ControlOutput | None = None


class OutputStage(Protocol):
    """Turns (law inputs, reference) into a setpoint (module docstring)."""

    #: Applied to the state before each step (:func:`offboard.daemon.lawstep.law_inputs`), if any.
    velocity_filter: VelocityConsistencyFilter | None
    #: Send a setpoint at most this often, s of vehicle time (0: at every tick of the loop).
    send_period_s: float

    @property
    def idle(self) -> Setpoint | None:
        """Streamed before offboard control and whenever there is nothing else to send; None: nothing is
        sent then (ArduCopter's GUIDED needs no stream, and a target would cancel its NAV_TAKEOFF)."""

    @property
    def needs_guid_thrust(self) -> bool:
        """ArduPilot: GUID_OPTIONS bit 3 must be set (SET_ATTITUDE_TARGET's thrust read as thrust)."""

    @property
    def needs_autopilot_takeoff(self) -> bool:
        """The vehicle leaves the ground only on the autopilot's own take-off (ArduCopter's GUIDED does not on
        position targets: MAV_CMD_NAV_TAKEOFF after arming, and the stream from its lift-off)."""

    def configure(self, kind: AutopilotKind) -> None:
        """The autopilot is known (before the first step)."""

    def reset(self) -> None:
        """Offboard control starts: forget everything from before."""

    def step(self, inputs: LawInputs, ref: Reference) -> OutputStep:
        """The setpoint for *ref* at these inputs; ValueError if there is none that may be sent."""

    def record(self, sink: FlightSink, t_law_s: float, state: VehicleState, ref: Reference,
               step: OutputStep) -> None:
        """Write the step to a recording (the state it used and what it computed)."""

    def row(self, t_s: float, state: VehicleState, ref: Reference, step: OutputStep, *, flying: bool,
            takeoff: bool) -> dict[str, float]:
        """The step's row of the :class:`~offboard.daemon.outcome.FlightRecord`."""

    def encode(self, mav: Any, sp: Setpoint, target_system: int, target_component: int, time_boot_ms: int) -> Any:
        """The MAVLink message that sends *sp*."""

    def record_setpoint(self, sink: FlightSink, t_s: float, sp: Setpoint, time_boot_ms: int) -> None:
        """Write a sent setpoint to a recording."""


def state_row(t_s: float, st: VehicleState, ref: Reference, *, flying: bool, takeoff: bool) -> dict[str, float]:
    """The columns of a step's row that every stage has: the state (ENU), the reference, the phase flags."""
    return {"t_s": t_s, "x_m": st.pos_enu_m[0], "y_m": st.pos_enu_m[1], "z_m": st.pos_enu_m[2],
            "vx_m_s": st.vel_enu_m_s[0], "vy_m_s": st.vel_enu_m_s[1], "vz_m_s": st.vel_enu_m_s[2],
            "roll_rad": st.euler_rad[0], "pitch_rad": st.euler_rad[1], "yaw_rad": st.euler_rad[2],
            "target_x": ref.pos_enu_m[0], "target_y": ref.pos_enu_m[1], "target_z": ref.pos_enu_m[2],
            "target_yaw": ref.yaw_rad, "flying": 1.0 if flying else 0.0, "takeoff": 1.0 if takeoff else 0.0}


#: The columns only a law of this project has (its thrust and body rates, its internal signals): NaN in the
#: rows of a stage that has none (:class:`AutopilotOutput`), so the record keeps one set of columns.
LAW_COLUMNS: tuple[str, ...] = (
    "u1_n", "thrust_norm", "p_rad_s", "q_rad_s", "r_rad_s", "roll_des_rad", "pitch_des_rad", "thrust_sat",
    "tilt_sat", *(f"{k}_{c}" for c in ("x", "y", "z", "roll", "pitch", "yaw")
                  for k in ("ref", "d_hat", "delta_hat", "e1")))


class LawOutput:
    """The law (``controller.variant``) → thrust + body rates → SET_ATTITUDE_TARGET (offboard/daemon/setpoint.py).

    On ArduPilot with ``ardupilot_angle_boost`` the thrust is sent times cos φ cos θ (ArduCopter's GUIDED
    boosts it back)."""

    send_period_s = 0.0
    needs_guid_thrust = True
    needs_autopilot_takeoff = False

    @property
    def idle(self) -> Setpoint:
        return IDLE

    def __init__(self, cfg: ControllerConfig, *, ardupilot_angle_boost: bool = False) -> None:
        self.controller = make_controller(cfg, output="rates")
        self.velocity_filter = make_velocity_filter(cfg)
        lim = cfg.limits
        self.max_rates: Vec3 = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
        self._ardupilot_angle_boost = ardupilot_angle_boost
        self.undo_angle_boost = False
        self._thrust_model = ThrustModel.from_vehicle(cfg.thrust_model, cfg.model)
        self._weight_n = cfg.model.weight_n

    def spool_setpoint(self, thrust_of_weight: float) -> RateSetpoint:
        """What to stream while the motors spool (offboard/daemon/spool.py): *thrust_of_weight* × m g by the
        law's thrust model, level (zero body rates)."""
        return RateSetpoint(self._thrust_model.normalize(thrust_of_weight * self._weight_n), (0.0, 0.0, 0.0))

    def configure(self, kind: AutopilotKind) -> None:
        self.undo_angle_boost = kind == "ardupilot" and self._ardupilot_angle_boost

    def reset(self) -> None:
        self.controller.reset()
        if self.velocity_filter is not None:
            self.velocity_filter.reset()

    def step(self, inputs: LawInputs, ref: Reference) -> OutputStep:
        st = inputs.state
        out = self.controller.step(inputs.t_law_s, st, ref, state_time_s=inputs.state_time_s)
        return OutputStep(rate_setpoint(out, self.max_rates, st.euler_rad if self.undo_angle_boost else None), out)

    def record(self, sink: FlightSink, t_law_s: float, state: VehicleState, ref: Reference,
               step: OutputStep) -> None:
        assert step.output is not None
        sink.state(t_law_s, state)
        sink.control(t_law_s, step.output, ref)

    def row(self, t_s: float, state: VehicleState, ref: Reference, step: OutputStep, *, flying: bool,
            takeoff: bool) -> dict[str, float]:
        st, out = state, step.output
        assert out is not None
        sg = out.signals
        row = state_row(t_s, st, ref, flying=flying, takeoff=takeoff)
        row.update({"u1_n": out.thrust_n, "thrust_norm": out.thrust_norm, "p_rad_s": out.body_rates_flu_rad_s[0],
                    "q_rad_s": out.body_rates_flu_rad_s[1], "r_rad_s": out.body_rates_flu_rad_s[2],
                    "roll_des_rad": sg.euler_desired_rad[0], "pitch_des_rad": sg.euler_desired_rad[1],
                    "thrust_sat": float(sg.thrust_saturated), "tilt_sat": float(sg.tilt_saturated)})
        for i, c in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
            row[f"ref_{c}"] = sg.ref[i]
            row[f"d_hat_{c}"] = sg.d_hat[i]
            row[f"delta_hat_{c}"] = sg.delta_hat[i]
            row[f"e1_{c}"] = sg.e1[i]
        return row

    def encode(self, mav: Any, sp: Setpoint, target_system: int, target_component: int, time_boot_ms: int) -> Any:
        assert isinstance(sp, RateSetpoint)
        return encode(mav, sp, target_system, target_component, time_boot_ms)

    def record_setpoint(self, sink: FlightSink, t_s: float, sp: Setpoint, time_boot_ms: int) -> None:
        assert isinstance(sp, RateSetpoint)
        sink.setpoint(t_s, sp.thrust_norm, sp.body_rates_frd_rad_s, time_boot_ms)


class AutopilotOutput:
    """The autopilot's own position control (``controller.variant: autopilot``): the reference the supervisor
    flies — position, velocity, acceleration and heading, as the law would have been given it — goes out as
    SET_POSITION_TARGET_LOCAL_NED (:mod:`offboard.daemon.position_target`), at most every *send_period_s*
    (``daemon.position_target.rate_hz``, 50 Hz by default: what PX4's offboard and ArduCopter's GUIDED need, and
    what MAVSDK users stream), in PX4's OFFBOARD or ArduCopter's GUIDED; no law of this project runs.

    On ArduPilot nothing is streamed before offboard control (GUIDED needs no stream, and a target on the ground
    would cancel the NAV_TAKEOFF it needs to leave the ground: :attr:`needs_autopilot_takeoff`); GUID_OPTIONS is
    left alone (it only says how SET_ATTITUDE_TARGET's thrust is read)."""

    velocity_filter: VelocityConsistencyFilter | None = None
    needs_guid_thrust = False

    def __init__(self, limits: Limits, send_period_s: float) -> None:
        self.limits = limits
        self.send_period_s = send_period_s
        self.kind: AutopilotKind = "px4"

    @property
    def idle(self) -> Setpoint | None:
        return pt.IDLE if self.kind == "px4" else None

    @property
    def needs_autopilot_takeoff(self) -> bool:
        return self.kind == "ardupilot"

    def configure(self, kind: AutopilotKind) -> None:
        self.kind = kind

    def reset(self) -> None:
        """Nothing to forget: the stage keeps no state between steps."""

    def step(self, inputs: LawInputs, ref: Reference) -> OutputStep:
        return OutputStep(pt.position_target(ref, self.limits))

    def record(self, sink: FlightSink, t_law_s: float, state: VehicleState, ref: Reference,
               step: OutputStep) -> None:
        sink.state(t_law_s, state)
        sink.reference(t_law_s, ref)

    def row(self, t_s: float, state: VehicleState, ref: Reference, step: OutputStep, *, flying: bool,
            takeoff: bool) -> dict[str, float]:
        row = state_row(t_s, state, ref, flying=flying, takeoff=takeoff)
        row.update(dict.fromkeys(LAW_COLUMNS, math.nan))
        return row

    def encode(self, mav: Any, sp: Setpoint, target_system: int, target_component: int, time_boot_ms: int) -> Any:
        assert isinstance(sp, PositionTarget)
        return pt.encode(mav, sp, target_system, target_component, time_boot_ms)

    def record_setpoint(self, sink: FlightSink, t_s: float, sp: Setpoint, time_boot_ms: int) -> None:
        assert isinstance(sp, PositionTarget)
        sink.position_target(t_s, time_boot_ms, sp.coordinate_frame, sp.type_mask, sp.pos_ned_m, sp.vel_ned_m_s,
                             sp.acc_ned_m_s2, sp.yaw_ned_rad, sp.yaw_rate_ned_rad_s)


def make_output(settings: DaemonSettings) -> OutputStage:
    """The output stage of *settings*: the autopilot's own position control for ``controller.variant:
    autopilot``, else the law."""
    if settings.controller.variant == AUTOPILOT_VARIANT:
        return AutopilotOutput(Limits.from_settings(settings), 1.0 / settings.daemon.position_target.rate_hz)
    return LawOutput(settings.controller, ardupilot_angle_boost=settings.daemon.ardupilot_angle_boost)
