"""What a flight comes to, as types: its phases, why the law stopped, the hand-over, the result.

A flight goes through :class:`Phase` in order (``connect`` → ``starting`` → ``preroll`` → ``arming`` →
``flying`` → ``landing`` or ``handover`` → ``done``; an error may end it from any of them). It ends on a
:class:`Stop`: a :class:`StopCause` (which also says its :class:`StopKind`: completed, requested, external
or failed) and a detail (what varies: an age, a position, a mode, an error's message). The English text
of a stop (:attr:`Stop.text`) is the one the event log and the recordings have always said, rendered
from the cause's template; :func:`parse_stop` reads it back (a recording holds only the text).

:class:`DaemonResult` is what :meth:`offboard.daemon.daemon.OffboardDaemon.run` returns (and what
:func:`offboard.hil.judge.read_flight` rebuilds from a recording): the stop, the :class:`HandOver`,
the phases with their times, the loop's and the link's statistics (:class:`LoopSummary`,
:class:`LinkCounters`), the link's notices and clock jumps, and the per-step :class:`FlightRecord`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from offboard.daemon.spool import MotorsReady


class Phase(StrEnum):
    """Where the flight is (the value is what the recordings' ``/daemon/tick`` messages say)."""

    CONNECT = "connect"  #: waiting for the vehicle's HEARTBEAT
    STARTING = "starting"  #: connected: streams asked for, waiting for a complete estimate
    PREROLL = "preroll"  #: idle setpoints stream so the autopilot sees a live stream
    ARMING = "arming"  #: offboard mode and arming asked for
    FLYING = "flying"  #: the law flies the legs
    LANDING = "landing"  #: the autopilot's land mode asked for (the law holds until it is confirmed)
    HANDOVER = "handover"  #: Hold (or Land) asked for after a stop (the law holds until it is confirmed)
    DONE = "done"


class StopKind(StrEnum):
    COMPLETED = "completed"  #: the flight did what it was given (the mission is complete)
    REQUESTED = "requested"  #: asked to stop: a signal, or the API's land / hand-over
    EXTERNAL = "external"  #: someone else took the vehicle (a mode change, a disarm): no hand-over
    FAILED = "failed"  #: a safety limit or an error


class StopCause(StrEnum):
    """Why the law stopped (or the flight could not be flown). Its :attr:`kind` and the :attr:`template`
    of its text (``{detail}``: the variable part; a stop may add ``; note``) are in :data:`STOP_CAUSES`."""

    MISSION_COMPLETE = "mission_complete"
    SIGNAL = "signal"
    LAND_REQUESTED = "land_requested"
    HANDOVER_REQUESTED = "handover_requested"
    DISARMED = "disarmed"
    MODE_CHANGED = "mode_changed"
    TELEMETRY_STALE = "telemetry_stale"
    GEOFENCE = "geofence"
    CONTROLLER = "controller"
    REBOOTED = "rebooted"
    TAKEOFF_TIMEOUT = "takeoff_timeout"
    #: The autopilot refused its own take-off (ArduCopter's NAV_TAKEOFF, for its own position control).
    TAKEOFF_REFUSED = "takeoff_refused"
    #: A leg's reference could not be made from where the flight got to (a mission segment that cannot be
    #: planned from its real start, e.g. it would leave the geofence).
    REFERENCE_FAILED = "reference_failed"
    NO_STATE = "no_state"
    VEHICLE_SILENT = "vehicle_silent"
    NO_ESTIMATE = "no_estimate"
    MODE_REFUSED = "mode_refused"
    NOT_ARMED = "not_armed"
    ARMING_REFUSED = "arming_refused"
    GUID_OPTIONS_UNSET = "guid_options_unset"
    GUID_OPTIONS_REJECTED = "guid_options_rejected"
    UNKNOWN_AUTOPILOT = "unknown_autopilot"
    LOOP_ENDED = "loop_ended"
    #: A command or parameter the vehicle never answered (the link's CommandTimeout message).
    COMMAND_UNANSWERED = "command_unanswered"
    #: A recording that ends before the flight did (offboard hil judge).
    RECORDING_ENDED = "recording_ended"
    #: Any other text (a recording of another version): kept as it was.
    OTHER = "other"

    @property
    def kind(self) -> StopKind:
        return STOP_CAUSES[self][0]

    @property
    def template(self) -> str:
        return STOP_CAUSES[self][1]


_C, _K = StopCause, StopKind
#: Each cause's kind and text template (docs/daemon.md has this table).
STOP_CAUSES: dict[StopCause, tuple[StopKind, str]] = {
    _C.MISSION_COMPLETE: (_K.COMPLETED, "mission complete"),
    _C.SIGNAL: (_K.REQUESTED, "stop requested (signal)"),
    _C.LAND_REQUESTED: (_K.REQUESTED, "land requested ({detail})"),
    _C.HANDOVER_REQUESTED: (_K.REQUESTED, "hand-over requested ({detail})"),
    _C.DISARMED: (_K.EXTERNAL, "the vehicle disarmed (failsafe or another client)"),
    _C.MODE_CHANGED: (_K.EXTERNAL, "mode changed to {detail} by someone else"),
    _C.TELEMETRY_STALE: (_K.FAILED, "telemetry stale ({detail})"),
    _C.GEOFENCE: (_K.FAILED, "geofence breached at {detail}"),
    _C.CONTROLLER: (_K.FAILED, "controller: {detail}"),
    _C.REBOOTED: (_K.FAILED, "vehicle rebooted (timestamps went back)"),
    _C.TAKEOFF_TIMEOUT: (_K.FAILED, "take-off did not reach {detail}"),
    _C.TAKEOFF_REFUSED: (_K.FAILED, "the autopilot refused the take-off ({detail})"),
    _C.REFERENCE_FAILED: (_K.FAILED, "no reference to fly: {detail}"),
    _C.NO_STATE: (_K.FAILED, "no state"),
    _C.VEHICLE_SILENT: (_K.FAILED, "the vehicle stopped answering ({detail})"),
    _C.NO_ESTIMATE: (_K.FAILED, "no attitude + position estimate within {detail}"),
    _C.MODE_REFUSED: (_K.FAILED, "the vehicle did not enter {detail}"),
    _C.NOT_ARMED: (_K.FAILED, "not armed in {detail}"),
    _C.ARMING_REFUSED: (_K.FAILED, "arming refused for {detail}"),
    _C.GUID_OPTIONS_UNSET: (_K.FAILED, "GUID_OPTIONS could not be set: {detail}"),
    _C.GUID_OPTIONS_REJECTED: (_K.FAILED, "GUID_OPTIONS read back as {detail}: bit 3 (thrust as thrust) not set"),
    _C.UNKNOWN_AUTOPILOT: (_K.FAILED, "unknown autopilot type {detail} in HEARTBEAT; use --autopilot"),
    _C.LOOP_ENDED: (_K.FAILED, "the control loop ended unexpectedly"),
    _C.COMMAND_UNANSWERED: (_K.FAILED, "{detail}"),
    _C.RECORDING_ENDED: (_K.FAILED, "recording ended"),
    _C.OTHER: (_K.FAILED, "{detail}"),
}


#: Texts of COMMAND_UNANSWERED (offboard/daemon/link.py's CommandTimeout messages).
_UNANSWERED = re.compile(r".+: no (COMMAND_ACK from system .+ after \d+ tries|PARAM_VALUE echo|PARAM_VALUE)")


def _pattern(template: str) -> re.Pattern[str]:
    head, _, tail = template.partition("{detail}")
    body = re.escape(head) + ("(?P<detail>.*?)" + re.escape(tail) if _ else "")
    return re.compile(body + "(?:; (?P<note>.*))?")


_PATTERNS = [(c, _pattern(c.template)) for c in StopCause if c.template != "{detail}"]


@dataclass(frozen=True, slots=True)
class Stop:
    """Why the law stopped: a cause and what varies (``detail``; ``note``: an addition after ``; ``)."""

    cause: StopCause
    detail: str = ""
    note: str = ""

    @property
    def kind(self) -> StopKind:
        return self.cause.kind

    @property
    def text(self) -> str:
        """The event log's text of this stop (``law stopped: <text>``), as it has always read."""
        text = self.cause.template.replace("{detail}", self.detail)
        return f"{text}; {self.note}" if self.note else text

    def __str__(self) -> str:
        return self.text


def parse_stop(text: str) -> Stop:
    """The :class:`Stop` whose :attr:`~Stop.text` is *text* (what a recording holds). Always round-trips:
    ``parse_stop(s.text).text == s.text``; a text no template matches is :attr:`StopCause.OTHER`."""
    for cause, pattern in _PATTERNS:
        m = pattern.fullmatch(text)
        if m is not None:
            return Stop(cause, m.groupdict().get("detail") or "", m.group("note") or "")
    if _UNANSWERED.fullmatch(text):
        return Stop(StopCause.COMMAND_UNANSWERED, text)
    return Stop(StopCause.OTHER, text)


@dataclass(frozen=True, slots=True)
class HandOver:
    """What the daemon asked the autopilot for once the law stopped, and what it saw."""

    #: The mode asked for last (the fallback Land if Hold was not confirmed); None: none was asked
    #: (someone else took the vehicle, or the flight ended before the law flew).
    mode: str | None = None
    confirmed: bool = False
    #: Hold was not confirmed, so Land was asked for.
    fell_back: bool = False
    #: After a confirmed land mode: the disarm was seen (False: it timed out); None: not waited for.
    disarmed: bool | None = None


@dataclass(frozen=True, slots=True)
class ClockJump:
    """The vehicle's clock adopted on a new time base (offboard/daemon/state.py): back (a reboot) or ahead."""

    t_s: float  #: event time (vehicle time, never before the previous event)
    back: bool
    from_s: float
    to_s: float
    samples: int  #: samples on the new base that corroborated it, over span_s of its clock
    span_s: float
    by_heartbeat: bool  #: a HEARTBEAT (else a SYSTEM_TIME) came on the new clock


class NoticeKind(StrEnum):
    """What the link's diagnostics logged once (each is also counted in :class:`LinkCounters`)."""

    OTHER_SYSTEM = "other system"  #: frames of another system id (detail: its id)
    OTHER_COMPONENT = "other component"  #: frames of the target system's other components (detail: its id)
    BAD_FRAMES = "bad frames"  #: detail: the first reason
    OTHER_ADDRESS = "other address"  #: UDP datagrams from another address than the vehicle's
    UNKNOWN_IDS = "unknown ids"  #: detail: the first unknown message id
    OFF_BASE = "off base"  #: telemetry off the vehicle's time base (a late duplicate, or a reboot's start)


@dataclass(frozen=True, slots=True)
class LinkNotice:
    t_s: float
    kind: NoticeKind
    detail: str = ""


@dataclass(frozen=True, slots=True)
class LoopSummary:
    """The control loop's statistics (wall-clock ones are None in lockstep or where nothing was measured)."""

    ticks: int = 0
    loop_rate_hz: float | None = None
    jitter_ms: float | None = None
    #: Per setpoint sent while flying: the age of the newest telemetry it used.
    latency_p50_ms: float | None = None
    latency_p99_ms: float | None = None
    #: Per complete new sample: its arrival → the send of the first setpoint made from it.
    sample_latency_p50_ms: float | None = None
    sample_latency_p99_ms: float | None = None
    telemetry_steps: int = 0
    timer_steps: int = 0
    lateness_p99_ms: float | None = None
    lateness_max_ms: float | None = None
    late_setpoints: int | None = None
    step_on_telemetry: bool = False
    phase_locked: float | None = None  #: fraction of the timer loop's ticks that were phase-locked
    phase_shift_ms: float | None = None


@dataclass(frozen=True, slots=True)
class LinkCounters:
    """What the inbound path dropped and why, and how long its queues got (docs/links.md)."""

    other_system: int = 0
    filtered_by_system: dict[int, int] = field(default_factory=dict)
    codec_bad: dict[str, int] = field(default_factory=dict)
    unknown_message_id: dict[int, int] = field(default_factory=dict)
    other_address_chunks: int = 0
    other_address_vehicle_frames: int = 0
    dropped_in: int = 0
    queue_peak: int = 0
    queue_max: int = 0
    kernel_drops: int | None = None
    subscription_dropped: int = 0
    telemetry_out_of_order: int = 0
    telemetry_duplicates: int = 0
    telemetry_redundant: int = 0
    telemetry_off_base: int = 0
    telemetry_time_bases_dropped: int = 0
    heartbeats_unconfirmed: int = 0
    telemetry_non_finite: dict[str, int] = field(default_factory=dict)
    #: COMMAND_LONG results per command ("NAME:RESULT" → count).
    commands: dict[str, int] = field(default_factory=dict)

    def counts(self) -> dict[str, Any]:
        """Every counter but the commands, by name (the ``link counters`` event's JSON)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "commands"}


@dataclass
class FlightRecord:
    """What the loop did, at the loop rate (columns as :data:`offboard.simulate.COLUMNS` where they exist)."""

    rows: dict[str, list[float]] = field(default_factory=dict)

    def add(self, **values: float) -> None:
        for k, v in values.items():
            self.rows.setdefault(k, []).append(v)


@dataclass
class DaemonResult:
    """A flight's outcome (see the module docstring)."""

    autopilot: str
    stop: Stop
    handover: HandOver
    modes: list[str]
    events: list[tuple[float, str]]
    offboard_start_s: float | None
    landed: bool
    disarmed: bool
    loop: LoopSummary
    record: FlightRecord
    #: None when not known (a flight rebuilt from a recording).
    link_stats: LinkCounters | None = None
    #: Vehicle time of the law's stop (its event), s; None if it never stopped (an error before it flew).
    stopped_at_s: float | None = None
    #: Each phase entered, with its (event) time.
    phases: list[tuple[float, Phase]] = field(default_factory=list)
    target_system: int | None = None
    clock_jumps: list[ClockJump] = field(default_factory=list)
    notices: list[LinkNotice] = field(default_factory=list)
    #: ArduPilot: GUID_OPTIONS as read back after setting bit 3.
    guid_options: int | None = None
    #: How the law waited for the motors before it flew (offboard/daemon/spool.py); None: it did not wait.
    motors_ready: MotorsReady | None = None

    @property
    def law_start_s(self) -> float | None:
        """When the law first flew (its observers started): once the motors were ready if it waited for them,
        else at the switch into offboard; None if it never got there."""
        return self.motors_ready.started_s if self.motors_ready is not None else self.offboard_start_s

    @property
    def ok(self) -> bool:
        """The flight ended as planned: completed or stopped on request, and the hand-over confirmed."""
        return self.stop.kind in (StopKind.COMPLETED, StopKind.REQUESTED) and self.handover.confirmed

    @property
    def reason(self) -> str:
        """The stop for people: its text, and that the hand-over was not confirmed where it was not."""
        h = self.handover
        if h.mode is not None and not h.confirmed:
            return f"{self.stop.text}; and the hand-over to {h.mode} was not confirmed"
        return self.stop.text
