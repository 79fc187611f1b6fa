"""Build the controller named by ``ControllerConfig.variant``."""

from __future__ import annotations

from typing import Protocol

from offboard.control.config import AUTOPILOT_VARIANT, ControllerConfig
from offboard.control.ndo_sbc import NdoSbcController, OutputMode
from offboard.control.pid import CascadedPid
from offboard.control.types import ControlOutput, Reference, VehicleState
from offboard.control.velocity_filter import VelocityConsistencyFilter


class Controller(Protocol):
    """What the simulator, the daemon and the replayer drive."""

    output: OutputMode

    def step(self, t_s: float, state: VehicleState, ref: Reference,
             state_time_s: float | None = None) -> ControlOutput: ...

    def reset(self) -> None: ...


class NoLawError(ValueError):
    """``controller.variant: autopilot`` names the autopilot's own position control: there is no law to build."""


def make_controller(cfg: ControllerConfig, output: OutputMode = "torque") -> Controller:
    if cfg.variant == AUTOPILOT_VARIANT:
        raise NoLawError("controller.variant 'autopilot' is the autopilot's own position control, not a law of this "
                         "project: it flies only against an autopilot (offboard run, offboard hil run, offboard demo), "
                         "never in a simulation or a replay of the law")
    if cfg.variant == "pid":
        return CascadedPid(cfg, output)
    return NdoSbcController(cfg, output)


def make_velocity_filter(cfg: ControllerConfig) -> VelocityConsistencyFilter | None:
    """The filter that makes the law's velocity consistent with the estimated position, or None
    (``velocity_filter.enabled: false``). Whoever steps the law with telemetry (daemon, replay)
    applies it through :func:`offboard.daemon.lawstep.law_inputs` and resets it with the law."""
    vf = cfg.velocity_filter
    return VelocityConsistencyFilter(vf.omega_rad_s) if vf.enabled else None
