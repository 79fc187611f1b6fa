"""Vehicle state assembled from MAVLink telemetry, with the vehicle's timestamps and field ages.

Pure (no I/O): :meth:`StateAssembler.update` takes a decoded message and its receive time.
Sources, all NED/FRD on the wire, converted to the law's ENU/FLU in :mod:`offboard.frames`:

* ATTITUDE (time_boot_ms, roll/pitch/yaw, body rates FRD) or ATTITUDE_QUATERNION (q FRD→NED);
* LOCAL_POSITION_NED (time_boot_ms, position and velocity NED) or ODOMETRY (time_usec,
  frame LOCAL_NED / LOCAL_FRD with pose in that frame; velocity in the body frame is rotated);
* HEARTBEAT (mode, armed), EXTENDED_SYS_STATE (landed_state), SYSTEM_TIME (lockstep marker).

A HEARTBEAT carries no time, so a late copy of an old one (from before offboard control: the old
mode, disarmed) cannot be told by its stamp: a change of mode or arming is taken only when two
HEARTBEATs in a row show it, or at once when it is the one the caller is waiting for
(:attr:`StateAssembler.expected`, set while a requested mode change or the disarm after a landing is
awaited; a mode of None there means any mode); a single
disagreeing HEARTBEAT is counted in ``stats.heartbeats_unconfirmed`` and otherwise ignored.

A message with a non-finite field is dropped and counted, never half-used. A sample is used only
if it is *newer* than the one held of its kind (attitude, position): one not newer is dropped
without changing the state or its receive time (so a late duplicate cannot make old data look
fresh to the staleness check) and counted — in ``stats.stale_order`` if older than the held one of
the same message type (reordered), in ``stats.duplicates`` if it has the same timestamp
(duplicated), in ``stats.redundant`` if another message type already carried that sample (ATTITUDE
and ATTITUDE_QUATERNION, LOCAL_POSITION_NED and ODOMETRY of one estimate: normal traffic).

**Time base.** A sample stamped more than ``reboot_jump_s`` (1 s) away from the newest vehicle time
— behind it (a late duplicate of any age, or a rebooted vehicle) or ahead of it (a stamp from
elsewhere, e.g. a copy from before a reboot) — is not used: it is counted in ``stats.off_base`` and
taken as a *candidate* new time base (:class:`TimeBase`). (Ahead by L seconds after the caller's
loop saw no sample for at least L/2 of ticks is telemetry back after a gap: used at once.) The
candidate is dropped (``stats.time_bases_dropped``) as soon as a sample on the current base is used
— the vehicle's own clock goes on, so what came was stale — or when a sample fits neither. It is
adopted only when it **persists**: at least :data:`REBOOT_MIN_SAMPLES` samples consistent with it
(each within ``reboot_jump_s`` of its newest) spanning ``reboot_confirm_s`` (0.25 s) of its own
clock, over at least that long of the caller's loop (``tick()``: ``ceil(reboot_confirm_s ×
loop_rate_hz)`` control ticks, so a burst of old datagrams dumped at once cannot pass), with no
sample of the current base in between, **and corroborated** by a HEARTBEAT received since its first
sample (the vehicle talks, and only on the new base) or by a SYSTEM_TIME on the new base whose boot
instant (``time_unix_usec`` − ``time_boot_ms``) moved forward (when both carry a Unix time; an
unchanged one is an old frame's copy and does not count). A candidate behind the current base is
then a **reboot** (:attr:`StateAssembler.reboots`): the state from before it is forgotten, never
mixed across it; one ahead is a forward jump (:attr:`StateAssembler.forward_jumps`): the time base
moves on. With telemetry at 100 Hz and a
HEARTBEAT every second a reboot is declared 0.25-1.0 s (plus a tick) after its first sample.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from typing import Any

from offboard import frames
from offboard.control.types import VehicleState
from offboard.daemon.autopilot import MAV_MODE_FLAG_SAFETY_ARMED, AutopilotKind, mode_name

MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_LOCAL_FRD = 20
MAV_FRAME_BODY_FRD = 12
MAV_LANDED_STATE_ON_GROUND = 1
#: A candidate time base must span this much of its own clock (and of the caller's loop) to be adopted, s.
REBOOT_CONFIRM_S = 0.25
#: … and hold at least this many samples.
REBOOT_MIN_SAMPLES = 5


@dataclass
class Sample:
    """The newest value of one kind of telemetry: vehicle time (s) and receive time (s)."""

    vehicle_time_s: float = -math.inf
    rx_time_s: float = -math.inf
    #: The message type that carried it.
    kind: str = ""
    #: Samples accepted so far (since the start or the last reboot).
    count: int = 0


@dataclass
class AssemblerStats:
    used: collections.Counter[str] = field(default_factory=collections.Counter)
    non_finite: collections.Counter[str] = field(default_factory=collections.Counter)
    stale_order: int = 0  # older than what we already have from the same message type (reordered)
    duplicates: int = 0  # the same timestamp as what we already have from the same message type
    redundant: int = 0  # not newer than the sample another message type already carried
    off_base: int = 0  # more than reboot_jump_s from the current time base (see the module docstring)
    time_bases_dropped: int = 0  # candidate time bases given up without being adopted
    heartbeats_unconfirmed: int = 0  # a change of mode / arming not (yet) shown by the next HEARTBEAT


@dataclass
class TimeBase:
    """Samples whose stamps are on another clock than the current one: a candidate new time base."""

    first_s: float  #: earliest and newest stamp seen on it, s (its own clock)
    newest_s: float
    #: The vehicle time of the current base when it started, s.
    from_s: float
    samples: int = 1
    ticks: int = 0  #: control ticks of the caller since it started
    heartbeat: bool = False  #: a HEARTBEAT came since its first sample
    system_time: bool = False  #: a SYSTEM_TIME on it came, with its boot instant moved on if known
    boot_epoch_s: float | None = None  #: its boot instant in Unix time, if a SYSTEM_TIME told

    @property
    def behind(self) -> bool:
        return self.newest_s < self.from_s

    @property
    def span_s(self) -> float:
        return self.newest_s - self.first_s


def _finite(*values: float) -> bool:
    # One isfinite on the sum decides nearly always (NaN or ±inf anywhere makes it non-finite); a
    # sum that overflowed is checked value by value.
    return math.isfinite(sum(values)) or all(math.isfinite(v) for v in values)


class StateAssembler:
    def __init__(self, kind: AutopilotKind = "px4", reboot_jump_s: float = 1.0,
                 reboot_confirm_s: float = REBOOT_CONFIRM_S, loop_rate_hz: float | None = None) -> None:
        self.kind: AutopilotKind = kind
        self.reboot_jump_s = reboot_jump_s
        self.reboot_confirm_s = reboot_confirm_s
        #: Control ticks (:meth:`tick`) a candidate time base must last; 0 without a loop.
        self.confirm_ticks = math.ceil(reboot_confirm_s * loop_rate_hz - 1e-9) if loop_rate_hz else 0
        self._loop_rate_hz = loop_rate_hz
        self._ticks_since_sample = 0  # control ticks since a sample was last used
        #: The candidate new time base, if samples off the current one came (module docstring).
        self.candidate: TimeBase | None = None
        self._boot_epoch_s: float | None = None  # the current base's boot instant (Unix), from SYSTEM_TIME
        self._off_base_system_time: tuple[float, float | None] | None = None  # the newest one off it
        #: (mode name, armed) the caller waits for: a HEARTBEAT showing it is taken at once.
        self.expected: tuple[str | None, bool] | None = None
        self._hb_unconfirmed: tuple[int, bool] | None = None  # a change one HEARTBEAT showed
        self.stats = AssemblerStats()
        self.attitude = Sample()
        self.position = Sample()
        self.heartbeat = Sample()
        self._euler: tuple[float, float, float] | None = None  # ENU/FLU ZYX
        self._rates_flu: tuple[float, float, float] | None = None
        self._pos: tuple[float, float, float] | None = None
        self._vel: tuple[float, float, float] | None = None
        self.mode = "UNKNOWN"
        self.custom_mode: int | None = None
        self.armed = False
        self.system_status = 0
        self.landed_state = 0
        self.marker_time_s = -math.inf
        self.vehicle_time_s = -math.inf
        self.reboots = 0
        #: (vehicle time before, after) of the newest jump back taken as a reboot.
        self.last_reboot_jump_s: tuple[float, float] | None = None
        #: Time bases adopted ahead of the current one, and the newest such jump (before, after).
        self.forward_jumps = 0
        self.last_forward_jump_s: tuple[float, float] | None = None
        #: The adopted time base that confirmed the newest reboot or forward jump.
        self.last_time_base: TimeBase | None = None

    # -- timestamps ---------------------------------------------------------------------------
    def _stamp(self, which: str, t_s: float, rx_s: float, kind: str) -> bool:
        """Accept a sample of *which* ('attitude' / 'position') stamped *t_s*; False if it is not
        used (not newer than the one held, or off the current time base: module docstring)."""
        now = self.vehicle_time_s
        sample: Sample = getattr(self, which)
        if math.isfinite(now) and abs(t_s - now) > self.reboot_jump_s and not self._after_silence(t_s - now):
            self.stats.off_base += 1
            if not self._on_candidate(t_s):
                return False
            self._adopt()  # it persisted: this sample is the first one used on the new base
            sample = getattr(self, which)
        elif t_s <= sample.vehicle_time_s:
            if kind != sample.kind:
                self.stats.redundant += 1
            elif t_s < sample.vehicle_time_s:
                self.stats.stale_order += 1
            else:
                self.stats.duplicates += 1
            return False
        elif self.candidate is not None:  # the current base goes on: what came off it was stale
            self.candidate = None
            self.stats.time_bases_dropped += 1
        sample.vehicle_time_s = t_s
        sample.rx_time_s = rx_s
        sample.kind = kind
        sample.count += 1
        self._ticks_since_sample = 0
        self.vehicle_time_s = max(self.vehicle_time_s, t_s)
        return True

    def _after_silence(self, leap_s: float) -> bool:
        """A leap ahead that the caller's loop saw a silence for (at least half the leap of ticks
        without a sample used): telemetry back after a gap, not a stamp from elsewhere. Without a
        loop (``loop_rate_hz`` None: the open-loop log replays) every leap ahead counts as one."""
        if leap_s <= 0:
            return False
        if self._loop_rate_hz is None:
            return True
        return self._ticks_since_sample >= 0.5 * leap_s * self._loop_rate_hz

    def _on_candidate(self, t_s: float) -> bool:
        """Fold an off-base stamp into the candidate time base; True once it may be adopted."""
        c = self.candidate
        jump = self.reboot_jump_s
        if c is None or not c.newest_s - jump <= t_s <= c.newest_s + jump:
            if c is not None:
                self.stats.time_bases_dropped += 1
            self.candidate = c = TimeBase(t_s, t_s, self.vehicle_time_s)
            st = self._off_base_system_time  # a SYSTEM_TIME on this clock may have come first
            if st is not None and abs(st[0] - t_s) <= jump:
                c.system_time, c.boot_epoch_s = True, st[1]
        else:
            c.samples += 1
            c.first_s, c.newest_s = min(c.first_s, t_s), max(c.newest_s, t_s)
        return self._persisted(c)

    def _persisted(self, c: TimeBase) -> bool:
        return (c.samples >= REBOOT_MIN_SAMPLES and c.span_s >= self.reboot_confirm_s - 1e-9
                and c.ticks >= self.confirm_ticks and (c.heartbeat or c.system_time))

    def tick(self) -> bool:
        """One control tick of the caller (the daemon's loop; the replay at each recorded tick): a
        candidate time base must last :attr:`confirm_ticks` of them. True if it was adopted now."""
        self._ticks_since_sample += 1
        c = self.candidate
        if c is None:
            return False
        c.ticks += 1
        if not self._persisted(c):
            return False
        self._adopt()
        return True

    def _adopt(self) -> None:
        c = self.candidate
        assert c is not None
        self.candidate = None
        self.last_time_base = c
        if c.behind:
            self.reboots += 1
            self.last_reboot_jump_s = (c.from_s, c.first_s)
            self._forget()  # after a reboot nothing from before it can be trusted
            self.vehicle_time_s = c.newest_s
        else:
            self.forward_jumps += 1
            self.last_forward_jump_s = (c.from_s, c.first_s)
            self.vehicle_time_s = c.newest_s  # the held samples stay (older); new ones replace them
        self._boot_epoch_s = c.boot_epoch_s

    def _forget(self) -> None:
        """After a reboot nothing from before it can be trusted."""
        self.attitude = Sample()
        self.position = Sample()
        self._euler = self._rates_flu = self._pos = self._vel = None
        self.vehicle_time_s = -math.inf
        self.marker_time_s = -math.inf

    # -- messages -----------------------------------------------------------------------------
    def update(self, msg: Any, rx_time_s: float) -> str | None:
        """Fold *msg* in; returns which part changed ('attitude', 'position', 'heartbeat', ...)."""
        kind = msg.get_type()
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is None:
            return None
        changed: str | None = handler(msg, rx_time_s)
        if changed:
            self.stats.used[kind] += 1
        return changed

    def _reject(self, kind: str) -> None:
        self.stats.non_finite[kind] += 1

    def _on_attitude(self, m: Any, rx: float) -> str | None:
        if not _finite(m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed):
            self._reject("ATTITUDE")
            return None
        if not self._stamp("attitude", m.time_boot_ms * 1e-3, rx, "ATTITUDE"):
            return None
        self._euler = frames.euler_ned_frd_to_enu_flu(m.roll, m.pitch, m.yaw)
        self._rates_flu = frames.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed))
        return "attitude"

    def _on_attitude_quaternion(self, m: Any, rx: float) -> str | None:
        q = (m.q1, m.q2, m.q3, m.q4)
        if not _finite(*q, m.rollspeed, m.pitchspeed, m.yawspeed):
            self._reject("ATTITUDE_QUATERNION")
            return None
        try:
            q = frames.quat_normalize(q)
        except ValueError:
            self._reject("ATTITUDE_QUATERNION")
            return None
        if not self._stamp("attitude", m.time_boot_ms * 1e-3, rx, "ATTITUDE_QUATERNION"):
            return None
        self._euler = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(q))
        self._rates_flu = frames.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed))
        return "attitude"

    def _on_local_position_ned(self, m: Any, rx: float) -> str | None:
        if not _finite(m.x, m.y, m.z, m.vx, m.vy, m.vz):
            self._reject("LOCAL_POSITION_NED")
            return None
        if not self._stamp("position", m.time_boot_ms * 1e-3, rx, "LOCAL_POSITION_NED"):
            return None
        self._pos = frames.ned_to_enu((m.x, m.y, m.z))
        self._vel = frames.ned_to_enu((m.vx, m.vy, m.vz))
        return "position"

    def _on_odometry(self, m: Any, rx: float) -> str | None:
        if m.frame_id not in (MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_FRD):
            return None
        q = tuple(m.q)
        if not _finite(m.x, m.y, m.z, m.vx, m.vy, m.vz, *q):
            self._reject("ODOMETRY")
            return None
        if not self._stamp("position", m.time_usec * 1e-6, rx, "ODOMETRY"):
            return None
        self._pos = frames.ned_to_enu((m.x, m.y, m.z))
        vel = (m.vx, m.vy, m.vz)
        if m.child_frame_id == MAV_FRAME_BODY_FRD:
            try:
                vel = frames.rotate(frames.quat_normalize(q), vel)  # body FRD → NED
            except ValueError:
                self._reject("ODOMETRY")
                return None
        self._vel = frames.ned_to_enu(vel)
        return "position"

    def _on_heartbeat(self, m: Any, rx: float) -> str | None:
        custom, armed = int(m.custom_mode), bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        name = mode_name(self.kind, custom)
        state = (custom, armed)
        if (self.custom_mode is None or state == (self.custom_mode, self.armed) or state == self._hb_unconfirmed
                or (self.expected is not None and self.expected[1] == armed
                    and self.expected[0] in (None, name))):
            self.custom_mode, self.mode, self.armed = custom, name, armed
            self._hb_unconfirmed = None
        else:  # one HEARTBEAT shows a change: the next must agree (a late copy of an old one would not)
            self._hb_unconfirmed = state
            self.stats.heartbeats_unconfirmed += 1
        self.system_status = int(m.system_status)
        self.heartbeat.rx_time_s = rx
        if self.candidate is not None:
            self.candidate.heartbeat = True
        return "heartbeat"

    def _on_extended_sys_state(self, m: Any, rx: float) -> str | None:
        self.landed_state = int(m.landed_state)
        return "landed"

    def _on_system_time(self, m: Any, rx: float) -> str | None:
        t = m.time_boot_ms * 1e-3
        if t + self.reboot_jump_s < self.marker_time_s:
            self.marker_time_s = t
        self.marker_time_s = max(self.marker_time_s, t)
        # The boot instant in Unix time (0: the vehicle has no clock), to tell a reboot from old copies.
        epoch = m.time_unix_usec * 1e-6 - t if m.time_unix_usec > 0 else None
        c, jump, old = self.candidate, self.reboot_jump_s, self._boot_epoch_s
        moved = epoch is None or old is None or epoch > old + jump  # else: a copy of an old frame
        if abs(t - self.vehicle_time_s) <= jump or not math.isfinite(self.vehicle_time_s):
            if epoch is not None:
                self._boot_epoch_s = epoch  # the current base's
        elif c is not None and c.first_s - jump <= t <= c.newest_s + jump:
            if moved:
                c.system_time, c.boot_epoch_s = True, epoch
        elif moved:
            self._off_base_system_time = (t, epoch)
        return "marker"

    # -- outputs ------------------------------------------------------------------------------
    @property
    def landed(self) -> bool:
        return self.landed_state == MAV_LANDED_STATE_ON_GROUND

    @property
    def complete(self) -> bool:
        return self._euler is not None and self._pos is not None

    @property
    def state_time_s(self) -> float:
        """Vehicle time of the state: the older of the attitude and position samples."""
        return min(self.attitude.vehicle_time_s, self.position.vehicle_time_s)

    def ages_s(self, rx_now_s: float) -> dict[str, float]:
        """Receive-time age of each part, seconds (inf if never received)."""
        return {"attitude": rx_now_s - self.attitude.rx_time_s, "position": rx_now_s - self.position.rx_time_s,
                "heartbeat": rx_now_s - self.heartbeat.rx_time_s}

    def state(self) -> VehicleState | None:
        if self._euler is None or self._pos is None or self._vel is None or self._rates_flu is None:
            return None
        roll, pitch, _ = self._euler
        rates = frames.body_rates_to_euler_rates(roll, pitch, *self._rates_flu)
        return VehicleState(self._pos, self._vel, self._euler, rates)  # position, velocity, Euler angles, rates
