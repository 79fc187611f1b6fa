"""The take-off waits for the motors (``daemon.takeoff_waits_for_motors``): the law starts when the vehicle
can fly, not at the arm.

**ArduCopter** arms with its motors stopped. ``Copter::motors_output`` keeps the motor interlock off for
ARMING_DELAY_SEC (2 s, ``ArduCopter/config.h``: a build constant, not a parameter); then AP_Motors spools
from ground idle to full range in MOT_SPOOL_TIME (0.5 s), and only for a positive thrust: GUIDED's
``angle_control_run`` holds ``zero_throttle_and_relax_ac`` while ``land_complete`` and the motors are not
THROTTLE_UNLIMITED, then clears ``land_complete`` — EXTENDED_SYS_STATE leaves ON_GROUND. On the real
SITL (``../shared/sitl/ardupilot-hil-session.BIN``, every take-off): MOTORS_INTERLOCK_ENABLED 2.00 s and
NOT_LANDED 2.51 s after ARMED; ``ardupilot-takeoff-hover-robust.mcap``: EXTENDED_SYS_STATE IN_AIR 2.51 s
after the arm's COMMAND_ACK. A law stepped from the arm integrates against a vehicle that cannot answer:
there the robust law's z observer ran to −g, the thrust sat at 1.0 for 1.75 s on the ground, and the
vehicle left it at 2.6 m/s (the prefilter asks 0.83 m/s for the 1.5 m take-off).

So, on ArduPilot, when the vehicle reports ON_GROUND as offboard control starts, the supervisor streams
:attr:`MotorWait.setpoint` (``takeoff_spool_thrust_of_weight`` × m g — positive, or ArduCopter never
spools; below the weight, so nothing lifts unflown — with zero body rates) and steps no law; the law
starts afresh (observers, adaptive bounds, integrators, prefilter from the state then) at the first tick
that finds either (:class:`ReadyCause`):

* the vehicle reporting it is no longer on the ground (EXTENDED_SYS_STATE ``landed_state``), or
* the arm's COMMAND_ACK + ``ardupilot_arming_delay_s`` + MOT_SPOOL_TIME (read with PARAM_REQUEST_READ
  before arming; ``ardupilot_spool_time_s`` if it cannot be read) of vehicle time — the ACK comes after
  the arm, but its vehicle time is the newest telemetry's: early by about a sample (the real SITL: the
  law started 18 ms before NOT_LANDED, and the vehicle climbed 30 ms after it started).

A vehicle that does not report ON_GROUND (in the air, or no EXTENDED_SYS_STATE) is never made to wait:
the spool thrust would drop a flying one.

**PX4** needs nothing of this: its rate controller passes an offboard thrust to the motors from the arm
(COM_SPOOLUP_TIME belongs to its position controller's take-off handling, which thrust + body-rate
offboard bypasses). On the real PX4 SIH the law's take-off left the ground 0.15 s after the switch,
climbing at 1.1 m/s (``px4-sih-hover-2p5-30-robust.mcap``); the law flies it from the arm as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from offboard.daemon.setpoint import RateSetpoint

MAV_LANDED_STATE_UNDEFINED = 0
MAV_LANDED_STATE_ON_GROUND = 1


class ReadyCause(StrEnum):
    """Why the wait for the motors ended."""

    REPORTED = "reported"  #: the vehicle reported it is no longer on the ground (EXTENDED_SYS_STATE)
    SPOOL_TIME = "spool time"  #: the arming delay and the spool time had passed since the arm


@dataclass(frozen=True, slots=True)
class MotorPlan:
    """What the sequencer learnt before offboard control started: when the vehicle armed, how long its motors
    take (vehicle time, s)."""

    armed_at_s: float  #: vehicle time at the arm's COMMAND_ACK (ACCEPTED)
    arming_delay_s: float  #: ArduCopter's ARMING_DELAY_SEC
    spool_time_s: float  #: MOT_SPOOL_TIME
    spool_time_read: bool  #: MOT_SPOOL_TIME as read from the vehicle (False: ``ardupilot_spool_time_s``)

    @property
    def expected_s(self) -> float:
        """When the motors can fly by the arm's time: arm + arming delay + spool time."""
        return self.armed_at_s + self.arming_delay_s + self.spool_time_s


@dataclass(frozen=True, slots=True)
class MotorsReady:
    """The wait's outcome: the law started at vehicle time :attr:`started_s`, for :attr:`cause`."""

    plan: MotorPlan
    started_s: float
    cause: ReadyCause
    #: What was streamed meanwhile (normalized thrust, 0..1).
    spool_thrust_norm: float

    @property
    def waited_s(self) -> float:
        """From the arm to the law's start, s."""
        return self.started_s - self.plan.armed_at_s


class MotorWait:
    """A wait in progress (module docstring): :meth:`ready` at each tick until it answers a cause."""

    def __init__(self, plan: MotorPlan, setpoint: RateSetpoint) -> None:
        self.plan = plan
        self.setpoint = setpoint

    def ready(self, t_s: float, landed_state: int) -> ReadyCause | None:
        """At a tick at vehicle time *t_s* with the vehicle's newest EXTENDED_SYS_STATE *landed_state*: why the
        law may start now, or None."""
        if landed_state not in (MAV_LANDED_STATE_UNDEFINED, MAV_LANDED_STATE_ON_GROUND):
            return ReadyCause.REPORTED
        if t_s >= self.plan.expected_s:
            return ReadyCause.SPOOL_TIME
        return None


__all__ = ["MotorPlan", "MotorWait", "MotorsReady", "ReadyCause"]
