"""Vehicle state assembled from MAVLink telemetry, with the vehicle's timestamps and field ages.

Pure (no I/O): :meth:`StateAssembler.update` takes a decoded message and its receive time.
Sources, all NED/FRD on the wire, converted to the law's ENU/FLU in :mod:`offboard.frames`:

* ATTITUDE (time_boot_ms, roll/pitch/yaw, body rates FRD) or ATTITUDE_QUATERNION (q FRD→NED);
* LOCAL_POSITION_NED (time_boot_ms, position and velocity NED) or ODOMETRY (time_usec,
  frame LOCAL_NED / LOCAL_FRD with pose in that frame; velocity in the body frame is rotated);
* HEARTBEAT (mode, armed), EXTENDED_SYS_STATE (landed_state), SYSTEM_TIME (lockstep marker).

A message with a non-finite field is dropped and counted, never half-used. A timestamp that goes
back by more than ``reboot_jump_s`` is taken as a vehicle reboot (:attr:`StateAssembler.reboots`).
Otherwise a sample is used only if it is *newer* than the one held of its kind (attitude, position):
one not newer is dropped without changing the state or its receive time (so a late duplicate cannot
make old data look fresh to the staleness check) and counted — in ``stats.stale_order`` if older
than the held one of the same message type (reordered), in ``stats.duplicates`` if it has the same
timestamp (duplicated), in ``stats.redundant`` if another message type already carried that sample
(ATTITUDE and ATTITUDE_QUATERNION, LOCAL_POSITION_NED and ODOMETRY of one estimate: normal traffic).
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


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class StateAssembler:
    def __init__(self, kind: AutopilotKind = "px4", reboot_jump_s: float = 1.0) -> None:
        self.kind: AutopilotKind = kind
        self.reboot_jump_s = reboot_jump_s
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

    # -- timestamps ---------------------------------------------------------------------------
    def _stamp(self, sample: Sample, t_s: float, rx_s: float, kind: str) -> bool:
        """Accept a sample stamped *t_s*; False if it is not newer than the one held (reordered or
        duplicated)."""
        if t_s + self.reboot_jump_s < self.vehicle_time_s:
            self.reboots += 1
            self.last_reboot_jump_s = (self.vehicle_time_s, t_s)
            self._forget()
        elif t_s <= sample.vehicle_time_s:
            if kind != sample.kind:
                self.stats.redundant += 1
            elif t_s < sample.vehicle_time_s:
                self.stats.stale_order += 1
            else:
                self.stats.duplicates += 1
            return False
        sample.vehicle_time_s = t_s
        sample.rx_time_s = rx_s
        sample.kind = kind
        sample.count += 1
        self.vehicle_time_s = max(self.vehicle_time_s, t_s)
        return True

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
        if not self._stamp(self.attitude, m.time_boot_ms * 1e-3, rx, "ATTITUDE"):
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
        if not self._stamp(self.attitude, m.time_boot_ms * 1e-3, rx, "ATTITUDE_QUATERNION"):
            return None
        self._euler = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(q))
        self._rates_flu = frames.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed))
        return "attitude"

    def _on_local_position_ned(self, m: Any, rx: float) -> str | None:
        if not _finite(m.x, m.y, m.z, m.vx, m.vy, m.vz):
            self._reject("LOCAL_POSITION_NED")
            return None
        if not self._stamp(self.position, m.time_boot_ms * 1e-3, rx, "LOCAL_POSITION_NED"):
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
        if not self._stamp(self.position, m.time_usec * 1e-6, rx, "ODOMETRY"):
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
        self.custom_mode = int(m.custom_mode)
        self.mode = mode_name(self.kind, self.custom_mode)
        self.armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = int(m.system_status)
        self.heartbeat.rx_time_s = rx
        return "heartbeat"

    def _on_extended_sys_state(self, m: Any, rx: float) -> str | None:
        self.landed_state = int(m.landed_state)
        return "landed"

    def _on_system_time(self, m: Any, rx: float) -> str | None:
        t = m.time_boot_ms * 1e-3
        if t + self.reboot_jump_s < self.marker_time_s:
            self.marker_time_s = t
        self.marker_time_s = max(self.marker_time_s, t)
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
        return VehicleState(pos_enu_m=self._pos, vel_enu_m_s=self._vel, euler_rad=self._euler,
                            euler_rate_rad_s=rates)
