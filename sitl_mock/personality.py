"""The contract between the mock vehicle and an autopilot personality, and the personality registry.

Dependencies run one way: :mod:`sitl_mock.vehicle` and the personalities (:mod:`sitl_mock.autopilot`,
:mod:`sitl_mock.px4`, :mod:`sitl_mock.ardupilot`) both import this module, never each other.

* :class:`VehiclePort` / :class:`LinkPort` — what a personality may use of the vehicle and of one of
  its MAVLink links (the vehicle's :class:`~sitl_mock.vehicle.MockVehicle` and ``Link`` satisfy them);
* :class:`Personality` — what the vehicle calls on a personality, each call at a well-defined
  simulated time (see :mod:`sitl_mock.autopilot`);
* :func:`register` / :func:`create` — personalities by name (``config.personality``). The built-in
  ones register when their module is first imported, which :func:`create` does on demand.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

from offboard.mavlink.connection import MavConnection
from sitl_mock.config import MockConfig
from sitl_mock.estimator import Estimator
from sitl_mock.multirotor import Multirotor
from sitl_mock.telemetry import StreamTable

Vec3 = tuple[float, float, float]
Command = tuple[float, Vec3]  #: (normalized thrust 0..1, body-rate setpoint FRD rad/s)
Msg = Any  #: a pymavlink message object


@dataclass
class Counters:
    """What the mock refused or lost, for tests (see :attr:`MockVehicle.counters`)."""

    ignored_setpoints: dict[str, int] = field(default_factory=dict)
    #: COMMAND_ACK results sent, by MAV_RESULT name.
    commands_by_result: dict[str, int] = field(default_factory=dict)
    #: Commands addressed to another system/component (no ACK, as PX4's newest receiver).
    commands_not_for_us: int = 0
    lockstep_stalls: int = 0

    def ignore(self, reason: str) -> None:
        self.ignored_setpoints[reason] = self.ignored_setpoints.get(reason, 0) + 1


class LinkPort(Protocol):
    """One MAVLink link of the vehicle, as a personality uses it."""

    conn: MavConnection
    #: The link's pymavlink encoder (``*_encode`` builders).
    mav: Any
    #: The link's telemetry schedule (SET_MESSAGE_INTERVAL applies per link).
    streams: StreamTable
    #: Frame packers of the frequent streams: message id → packer(*fields) → frame bytes.
    packers: dict[int, Callable[..., bytes]]

    def send(self, msg: Msg) -> None: ...

    def send_frame(self, frame: bytes) -> None: ...


class VehiclePort(Protocol):
    """The vehicle, as a personality uses it."""

    config: MockConfig
    physics: Multirotor
    #: What the autopilot believes (telemetry and its own control read ``estimator.output``).
    estimator: Estimator
    #: Tallies the personality keeps (refused setpoints, ACK results …).
    stats: Counters
    dt_us: int

    @property
    def t_us(self) -> int: ...

    @property
    def links(self) -> Sequence[LinkPort]: ...

    @property
    def lockstep_engaged(self) -> bool: ...

    def record(self, kind: str, detail: str) -> None: ...


class SimulatorParams(Protocol):
    """A personality's simulator parameters (:mod:`sitl_mock.sim_params`), as the vehicle steps them."""

    #: While False the vehicle skips :meth:`step` (nothing the model holds moves the vehicle).
    active: bool

    def step(self, t_us: int) -> Vec3:
        """Before the physics step starting at *t_us*: the air velocity it adds, NED m/s."""


class Personality(Protocol):
    """What the vehicle calls on its autopilot personality."""

    armed: bool
    #: The simulator's own parameters (SIH_*, SIM_*), or None.
    sim: SimulatorParams | None

    @property
    def mode_name(self) -> str: ...

    def handle(self, link: Any, msg: Msg) -> None:
        """One inbound message, at the current simulated time, in arrival order."""

    def control(self, t_us: int) -> Command:
        """Thrust + body-rate setpoint for the next physics step."""

    def update(self, t_us: int) -> None:
        """After each physics step: timers, failsafes, land detection."""

    def stream_frame(self, link: Any, msg_id: int, t_us: int) -> bytes | None:
        """The frame of the stream *msg_id* due on *link* at *t_us*, or None."""


Factory = Callable[[VehiclePort], Personality]
_REGISTRY: dict[str, Factory] = {}
#: Built-in personalities: name → the module that registers it (imported on first use).
_BUILTIN = {"px4": "sitl_mock.px4", "ardupilot": "sitl_mock.ardupilot"}
F = TypeVar("F", bound=Factory)


def register(name: str) -> Callable[[F], F]:
    """Class decorator: make *name* (``config.personality``) build this personality."""
    def deco(factory: F) -> F:
        _REGISTRY[name] = factory
        return factory
    return deco


def create(name: str, vehicle: VehiclePort) -> Personality:
    """The personality *name* flying *vehicle*; KeyError naming the known ones otherwise."""
    if name not in _REGISTRY and name in _BUILTIN:
        importlib.import_module(_BUILTIN[name])
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown personality {name!r}; known: {sorted({*_REGISTRY, *_BUILTIN})}") from None
    return factory(vehicle)
