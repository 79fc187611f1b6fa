"""What a command of the Python API raises, as types (every one an :class:`OffboardError`).

* :class:`PhaseError` — the command does not fit where the flight is (a ``goto`` before the take-off, a
  second take-off): nothing was asked of the vehicle.
* :class:`FlightEnded` — the daemon stopped the law (a pilot's mode change, stale telemetry, the
  geofence, …) or the flight is over: :attr:`FlightEnded.stop` is the daemon's typed
  :class:`~offboard.daemon.outcome.Stop`, :attr:`FlightEnded.result` its whole
  :class:`~offboard.daemon.outcome.DaemonResult` (the hand-over and whether it was confirmed).
* :class:`CommandInterrupted` — a newer command (or a land) took over before this one finished.
* :class:`NotArrived` — the reference reached the target but the vehicle did not settle there within
  ``api.arrival_timeout_s``; it goes on holding the target.
* :class:`ConnectionFailed` — no vehicle answered (or the link could not be opened).
"""

from __future__ import annotations

from enum import StrEnum
from typing import TYPE_CHECKING

from offboard.daemon.outcome import Phase, Stop

if TYPE_CHECKING:
    from offboard.api.commands import LegResult
    from offboard.daemon.outcome import DaemonResult


class Stage(StrEnum):
    """Where the API's flight is (finer than the daemon's :class:`~offboard.daemon.outcome.Phase` in
    ``flying``, which holds both the take-off and the commands)."""

    GROUND = "ground"  #: connected; nothing asked of the vehicle yet (``takeoff`` starts the sequence)
    TAKING_OFF = "taking off"  #: offboard mode, arming and the climb, until hovering at the take-off point
    AIRBORNE = "airborne"  #: hovering or flying a command: ``goto``, ``follow``, ``hold``, ``land`` accepted
    LANDING = "landing"  #: the land was asked for
    ENDED = "ended"  #: the law stopped: no command is taken any more


class OffboardError(Exception):
    """The base of every error of :mod:`offboard.api`."""


class PhaseError(OffboardError):
    """*command* was given at :attr:`stage` (the daemon at :attr:`phase`), where it cannot be flown."""

    def __init__(self, command: str, stage: Stage, phase: Phase, needs: str) -> None:
        super().__init__(f"{command}: not possible while {stage} (daemon phase {phase}): {needs}")
        self.command = command
        self.stage = stage
        self.phase = phase


class FlightEnded(OffboardError):
    """The law stopped for :attr:`stop`; :attr:`result` is the flight's outcome once the daemon finished (the
    hand-over confirmed or not), None if it could not finish."""

    def __init__(self, stop: Stop, result: DaemonResult | None) -> None:
        super().__init__(f"the flight ended: {result.reason if result is not None else stop.text}")
        self.stop = stop
        self.result = result


class CommandInterrupted(OffboardError):
    """The command was superseded by :attr:`by` (the newer command's name) before it finished."""

    def __init__(self, command: str, by: str) -> None:
        super().__init__(f"{command}: interrupted by {by}")
        self.command = command
        self.by = by


class NotArrived(OffboardError):
    """The reference reached the target but the vehicle was not within the acceptance at rest in time;
    :attr:`leg` has the times and the remaining :attr:`~offboard.api.commands.LegResult.error_m`."""

    def __init__(self, leg: LegResult) -> None:
        super().__init__(f"{leg.kind}: not at rest within the acceptance of the target "
                         f"({leg.error_m:.3f} m away at {leg.t_end_s:.3f} s)")
        self.leg = leg


class ConnectionFailed(OffboardError):
    """No vehicle could be reached on the URL (its message says why)."""
