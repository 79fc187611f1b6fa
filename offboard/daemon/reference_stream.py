"""A live reference stream: SET_POSITION_TARGET_LOCAL_NED from another program, flown by the law.

Any MAVLink program (a planner in another process or language) sends SET_POSITION_TARGET_LOCAL_NED
(84) to the daemon's ``--reference`` link; this module turns each message into a reference and is
the :class:`~offboard.trajectory.source.ReferenceSource` the law flies. Sans-IO: the daemon feeds it
messages with the vehicle time they arrived at and asks it for the reference at each tick.

What a message may say (``type_mask``, MAVLink's POSITION_TARGET_TYPEMASK; a set bit = ignore):

* position x, y, z (bits 0-2) — **required**, all three (the law tracks a position);
* velocity vx, vy, vz (bits 3-5) — optional, all three or none (fed forward);
* acceleration afx, afy, afz (bits 6-8) — optional, all three or none, as acceleration (bit 9,
  FORCE_SET, clear; a force is refused);
* yaw (bit 10) and yaw_rate (bit 11) — optional. NED heading from north, clockwise, rad, and its
  rate, rad/s. Without yaw the last yaw is held (the vehicle's own at the start); with a yaw rate
  but no yaw the held yaw turns at that rate.

Frame: ``coordinate_frame`` MAV_FRAME_LOCAL_NED (1) only, the autopilot's LOCAL_POSITION_NED frame:
the same origin as the telemetry the law flies on. Everything is converted to the law's ENU/FLU
in :mod:`offboard.frames`.

What is refused (counted per :class:`Refusal`, never flown): another frame, a type_mask outside
the above, a non-finite used field, a message addressed to another system or component, a
position outside the geofence, a velocity or acceleration over the vehicle's limits.

Timing: a target is taken to hold from the vehicle time it arrived at. Between messages the
reference moves on with the target's own velocity and acceleration (r + ṙ τ + ½ r̈ τ², ṙ + r̈ τ),
for at most ``extrapolate_s``; after that it stays where the extrapolation ended, still with its
velocity until ``timeout_s``. A stream that stops (no target accepted for ``timeout_s``) is held:
the reference becomes the last *received* position at rest, with its yaw — not an extrapolation
of a planner that may have died mid-manoeuvre. A jump in the stream (or the first target, far from
the vehicle) is not flown as a step: the law's reference prefilter (``controller.prefilter``,
critically damped, ω_n 1.5 rad/s by default) shapes it, as it shapes a mission's hover steps.
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass
from typing import Any

from offboard import frames
from offboard.control.types import ZERO3, Reference, Vec3, VehicleState
from offboard.trajectory.limits import CHECK_TOLERANCE, Limits

MSG_SET_POSITION_TARGET_LOCAL_NED = 84
MAV_FRAME_LOCAL_NED = 1

#: POSITION_TARGET_TYPEMASK (a set bit means "ignore").
POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
FORCE_SET = 1 << 9
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
KNOWN_BITS = POS_IGNORE | VEL_IGNORE | ACC_IGNORE | FORCE_SET | YAW_IGNORE | YAW_RATE_IGNORE


class Refusal(enum.Enum):
    """Why a SET_POSITION_TARGET_LOCAL_NED was not flown."""

    NOT_FOR_US = "addressed to another system or component"
    FRAME = "coordinate_frame other than MAV_FRAME_LOCAL_NED"
    TYPE_MASK = "type_mask without a position, with a partial group, or a force"
    NON_FINITE = "a used field is NaN or infinite"
    GEOFENCE = "position outside the geofence"
    LIMITS = "velocity or acceleration over the vehicle's limits"


@dataclass(frozen=True, slots=True)
class StreamedTarget:
    """One accepted target, in NED as it came (None: not given)."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3 | None
    acc_ned_m_s2: Vec3 | None
    yaw_ned_rad: float | None
    yaw_rate_ned_rad_s: float | None
    #: The sender's time_boot_ms (its own clock; logged, not used for timing).
    time_boot_ms: int


def over_limits(vel_enu: Vec3 | None, acc_enu: Vec3 | None, limits: Limits) -> bool:
    """A velocity or acceleration (ENU) past what a reference may ask for (:class:`Limits`: horizontal
    and vertical apart, the horizontal acceleration also bounded by the tilt limit)."""
    slack = 1.0 + CHECK_TOLERANCE
    if vel_enu is not None:
        vx, vy, vz = vel_enu
        if math.hypot(vx, vy) > limits.max_speed_xy_m_s * slack or \
                vz > limits.max_speed_up_m_s * slack or -vz > limits.max_speed_down_m_s * slack:
            return True
    if acc_enu is not None:
        ax, ay, az = acc_enu
        if math.hypot(ax, ay) > limits.acc_xy_m_s2 * slack or \
                az > limits.max_acc_up_m_s2 * slack or -az > limits.max_acc_down_m_s2 * slack:
            return True
    return False


def decode_target(msg: Any, limits: Limits, our_system: int | None = None,
                  our_component: int | None = None) -> StreamedTarget | Refusal:
    """A SET_POSITION_TARGET_LOCAL_NED as a :class:`StreamedTarget`, or why it is refused."""
    ts, tc = int(msg.target_system), int(msg.target_component)
    if (our_system is not None and ts not in (0, our_system)) or \
            (our_component is not None and tc not in (0, our_component)):
        return Refusal.NOT_FOR_US
    if int(msg.coordinate_frame) != MAV_FRAME_LOCAL_NED:
        return Refusal.FRAME
    mask = int(msg.type_mask)
    if mask & POS_IGNORE or (mask & VEL_IGNORE) not in (0, VEL_IGNORE) or \
            (mask & ACC_IGNORE) not in (0, ACC_IGNORE) or mask & FORCE_SET:
        return Refusal.TYPE_MASK
    pos = (float(msg.x), float(msg.y), float(msg.z))
    vel = None if mask & VEL_IGNORE else (float(msg.vx), float(msg.vy), float(msg.vz))
    acc = None if mask & ACC_IGNORE else (float(msg.afx), float(msg.afy), float(msg.afz))
    yaw = None if mask & YAW_IGNORE else float(msg.yaw)
    yaw_rate = None if mask & YAW_RATE_IGNORE else float(msg.yaw_rate)
    used = [*pos, *(vel or ()), *(acc or ()), *(() if yaw is None else (yaw,)),
            *(() if yaw_rate is None else (yaw_rate,))]
    if not all(math.isfinite(v) for v in used):
        return Refusal.NON_FINITE
    if not limits.inside(frames.ned_to_enu(pos)):
        return Refusal.GEOFENCE
    if over_limits(None if vel is None else frames.ned_to_enu(vel), None if acc is None else frames.ned_to_enu(acc),
                    limits):
        return Refusal.LIMITS
    return StreamedTarget(pos, vel, acc, yaw, yaw_rate, int(msg.time_boot_ms))


class StreamSource:
    """The reference the law flies from a live stream (a ReferenceSource that is never done by
    itself: :meth:`finish` ends it, e.g. when the daemon is told to land).

    Fed by :meth:`offer` (a decoded message and the vehicle time it arrived at); asked by
    :meth:`reference` at every tick. Before the first target, and whenever the stream has stopped,
    it holds: first the vehicle's position and yaw when it started, later the last received target.
    """

    def __init__(self, limits: Limits, *, timeout_s: float = 0.5, extrapolate_s: float = 0.1,
                 our_system: int | None = None, our_component: int | None = None) -> None:
        if not (timeout_s > 0 and 0 <= extrapolate_s <= timeout_s):
            raise ValueError("reference stream: need timeout_s > 0 and 0 <= extrapolate_s <= timeout_s")
        self.limits = limits
        self.timeout_s = timeout_s
        self.extrapolate_s = extrapolate_s
        self.our_system = our_system
        self.our_component = our_component
        self.log: list[tuple[float, str]] = []
        self.accepted = 0
        self.refused: collections.Counter[Refusal] = collections.Counter()
        self._target: StreamedTarget | None = None
        self._t_rx_s = -math.inf
        self._yaw_enu_rad: float | None = None  # the yaw held (last given, or the vehicle's at the start)
        self._yaw_t_s = 0.0
        self._live = False
        self._done = False
        self._hold: Reference | None = None

    @property
    def done(self) -> bool:
        return self._done

    @property
    def live(self) -> bool:
        """A target arrived within ``timeout_s`` of the newest tick."""
        return self._live

    def finish(self) -> None:
        """Nothing more is flown from the stream: from now on the current hold point is kept."""
        self._done = True

    def offer(self, msg: Any, t_s: float) -> Refusal | None:
        """Take a SET_POSITION_TARGET_LOCAL_NED that arrived at vehicle time *t_s*; the reason if refused."""
        got = decode_target(msg, self.limits, self.our_system, self.our_component)
        if isinstance(got, Refusal):
            if not self.refused:
                self.log.append((t_s, f"reference stream: refusing a target ({got.value}); counted per reason"))
            self.refused[got] += 1
            return got
        if self._done:
            return None
        self.accepted += 1
        if got.yaw_ned_rad is not None:
            self._yaw_enu_rad = frames.euler_ned_frd_to_enu_flu(0.0, 0.0, got.yaw_ned_rad)[2]
            self._yaw_t_s = t_s
        elif self._yaw_enu_rad is not None:
            if self._target is not None:
                self._yaw_enu_rad = self._held_yaw(t_s)  # turned so far by the previous target's yaw rate
            self._yaw_t_s = t_s
        self._target = got
        self._t_rx_s = t_s
        return None

    def _held_yaw(self, t_s: float) -> float:
        """The yaw held now: the last one given, turned by the newest yaw rate if no yaw came with it."""
        assert self._yaw_enu_rad is not None
        tg = self._target
        if tg is None or tg.yaw_ned_rad is not None or tg.yaw_rate_ned_rad_s is None or not self._live:
            return self._yaw_enu_rad
        return frames.wrap_pi(self._yaw_enu_rad - tg.yaw_rate_ned_rad_s * (t_s - self._yaw_t_s))

    def reference(self, t_s: float, state: VehicleState) -> Reference:
        if self._yaw_enu_rad is None:
            self._yaw_enu_rad = state.euler_rad[2]
            self._yaw_t_s = t_s
        if self._hold is None:
            self._hold = Reference(pos_enu_m=state.pos_enu_m, yaw_rad=self._yaw_enu_rad)
            self.log.append((t_s, "reference stream: holding the start point until a target arrives"))
        tg = self._target
        live = tg is not None and not self._done and t_s - self._t_rx_s <= self.timeout_s
        if live != self._live:
            self._live = live
            if live:
                self.log.append((t_s, "reference stream: flying the targets"))
            elif tg is not None:
                self.log.append((t_s, f"reference stream: no target for {self.timeout_s:g} s; holding the last "
                                      "received position"))
        if not live:
            if tg is not None:
                yaw = self._yaw_enu_rad if self._yaw_enu_rad is not None else self._hold.yaw_rad
                self._hold = Reference(pos_enu_m=frames.ned_to_enu(tg.pos_ned_m), yaw_rad=yaw)
                self._target = None  # the hold point is taken; a new target starts a new stretch
            return self._hold
        assert tg is not None
        tau = min(t_s - self._t_rx_s, self.extrapolate_s)
        p = frames.ned_to_enu(tg.pos_ned_m)
        v = frames.ned_to_enu(tg.vel_ned_m_s) if tg.vel_ned_m_s is not None else ZERO3
        a = frames.ned_to_enu(tg.acc_ned_m_s2) if tg.acc_ned_m_s2 is not None else ZERO3
        pos = (p[0] + v[0] * tau + 0.5 * a[0] * tau * tau, p[1] + v[1] * tau + 0.5 * a[1] * tau * tau,
               p[2] + v[2] * tau + 0.5 * a[2] * tau * tau)
        vel = (v[0] + a[0] * tau, v[1] + a[1] * tau, v[2] + a[2] * tau)
        yaw_rate = -tg.yaw_rate_ned_rad_s if tg.yaw_rate_ned_rad_s is not None else 0.0
        return Reference(pos_enu_m=pos, yaw_rad=self._held_yaw(t_s), vel_enu_m_s=vel, acc_enu_m_s2=a,
                         yaw_rate_rad_s=yaw_rate)
