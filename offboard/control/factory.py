"""Build the controller named by ``ControllerConfig.variant``."""

from __future__ import annotations

from typing import Protocol

from offboard.control.config import ControllerConfig
from offboard.control.ndo_sbc import NdoSbcController, OutputMode
from offboard.control.pid import CascadedPid
from offboard.control.types import ControlOutput, Reference, VehicleState


class Controller(Protocol):
    """What the simulator, the daemon and the replayer drive."""

    output: OutputMode

    def step(self, t_s: float, state: VehicleState, ref: Reference,
             state_time_s: float | None = None) -> ControlOutput: ...

    def reset(self) -> None: ...


def make_controller(cfg: ControllerConfig, output: OutputMode = "torque") -> Controller:
    if cfg.variant == "pid":
        return CascadedPid(cfg, output)
    return NdoSbcController(cfg, output)
