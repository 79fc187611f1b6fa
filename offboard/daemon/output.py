"""The output stage: from the reference the supervisor flies to the setpoint that is sent.

One protocol, :class:`OutputStage`, so the supervisor does not care what turns a reference into a
setpoint: today :class:`LawOutput` (the NDO-SBC law or the PID → collective thrust + body rates →
SET_ATTITUDE_TARGET, :mod:`offboard.daemon.setpoint`); tomorrow e.g. the autopilot's own position
control (the reference → SET_POSITION_TARGET_LOCAL_NED). A stage never returns a setpoint that must
not be sent: it raises ``ValueError`` (``UnsafeSetpoint``, ``NonFiniteInputError``) and the supervisor
stops the law instead (``controller: …``), keeping the previous setpoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from offboard.control import make_controller, make_velocity_filter
from offboard.control.config import ControllerConfig
from offboard.control.thrust_model import ThrustModel
from offboard.control.types import ControlOutput, Reference, Vec3, VehicleState
from offboard.control.velocity_filter import VelocityConsistencyFilter
from offboard.daemon.autopilot import AutopilotKind
from offboard.daemon.lawstep import LawInputs
from offboard.daemon.setpoint import IDLE, RateSetpoint, encode, rate_setpoint

#: What an output stage sends (a union as stages are added).
Setpoint = RateSetpoint


class FlightSink(Protocol):
    """Where a flight's records go (:class:`offboard.recording.writer.Recorder` is one)."""

    def event(self, t_s: float, kind: str, text: str) -> None: ...

    def state(self, t_s: float, st: VehicleState) -> None: ...

    def control(self, t_s: float, out: ControlOutput, ref: Reference) -> None: ...

    def setpoint(self, t_s: float, thrust_norm: float, body_rates_frd_rad_s: Vec3, time_boot_ms: int) -> None: ...


@dataclass(frozen=True, slots=True)
class OutputStep:
    """One step of an output stage: the setpoint to send and, for a law, its output (signals)."""

    setpoint: Setpoint
    output: ControlOutput | None = None


class OutputStage(Protocol):
    """Turns (law inputs, reference) into a setpoint (module docstring)."""

    #: Streamed before offboard control and whenever there is nothing else to send.
    idle: Setpoint
    #: Applied to the state before each step (:func:`offboard.daemon.lawstep.law_inputs`), if any.
    velocity_filter: VelocityConsistencyFilter | None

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


class LawOutput:
    """The law (``controller.variant``) → thrust + body rates → SET_ATTITUDE_TARGET (offboard/daemon/setpoint.py).

    On ArduPilot with ``ardupilot_angle_boost`` the thrust is sent times cos φ cos θ (ArduCopter's GUIDED
    boosts it back)."""

    idle: Setpoint = IDLE

    def __init__(self, cfg: ControllerConfig, *, ardupilot_angle_boost: bool = False) -> None:
        self.controller = make_controller(cfg, output="rates")
        self.velocity_filter = make_velocity_filter(cfg)
        lim = cfg.limits
        self.max_rates: Vec3 = (lim.max_roll_rate_rad_s, lim.max_pitch_rate_rad_s, lim.max_yaw_rate_rad_s)
        self._ardupilot_angle_boost = ardupilot_angle_boost
        self.undo_angle_boost = False
        self._thrust_model = ThrustModel.from_vehicle(cfg.thrust_model, cfg.model)
        self._weight_n = cfg.model.weight_n

    def spool_setpoint(self, thrust_of_weight: float) -> Setpoint:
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
        row = {"t_s": t_s, "x_m": st.pos_enu_m[0], "y_m": st.pos_enu_m[1], "z_m": st.pos_enu_m[2],
               "vx_m_s": st.vel_enu_m_s[0], "vy_m_s": st.vel_enu_m_s[1], "vz_m_s": st.vel_enu_m_s[2],
               "roll_rad": st.euler_rad[0], "pitch_rad": st.euler_rad[1], "yaw_rad": st.euler_rad[2],
               "u1_n": out.thrust_n, "thrust_norm": out.thrust_norm, "p_rad_s": out.body_rates_flu_rad_s[0],
               "q_rad_s": out.body_rates_flu_rad_s[1], "r_rad_s": out.body_rates_flu_rad_s[2],
               "target_x": ref.pos_enu_m[0], "target_y": ref.pos_enu_m[1], "target_z": ref.pos_enu_m[2],
               "target_yaw": ref.yaw_rad, "roll_des_rad": sg.euler_desired_rad[0],
               "pitch_des_rad": sg.euler_desired_rad[1],
               "thrust_sat": float(sg.thrust_saturated), "tilt_sat": float(sg.tilt_saturated),
               "flying": 1.0 if flying else 0.0, "takeoff": 1.0 if takeoff else 0.0}
        for i, c in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
            row[f"ref_{c}"] = sg.ref[i]
            row[f"d_hat_{c}"] = sg.d_hat[i]
            row[f"delta_hat_{c}"] = sg.delta_hat[i]
            row[f"e1_{c}"] = sg.e1[i]
        return row

    def encode(self, mav: Any, sp: Setpoint, target_system: int, target_component: int, time_boot_ms: int) -> Any:
        return encode(mav, sp, target_system, target_component, time_boot_ms)

    def record_setpoint(self, sink: FlightSink, t_s: float, sp: Setpoint, time_boot_ms: int) -> None:
        sink.setpoint(t_s, sp.thrust_norm, sp.body_rates_frd_rad_s, time_boot_ms)
