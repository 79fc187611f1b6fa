"""What PX4 and ArduPilot personalities share: parameters, setpoint parsing, ACKs, STATUSTEXT,
telemetry building, and the internal flight tasks (hold, descend/land, takeoff, return).

A personality (:mod:`sitl_mock.px4`, :mod:`sitl_mock.ardupilot`) is driven by
:class:`sitl_mock.vehicle.MockVehicle` through the :class:`~sitl_mock.personality.Personality`
contract (it sees the vehicle only as a :class:`~sitl_mock.personality.VehiclePort`), all calls at a
well-defined simulated time:

* :meth:`Autopilot.handle` — one inbound message, at the current simulated time, in arrival order;
* :meth:`Autopilot.control` — thrust + body-rate setpoint for the next physics step;
* :meth:`Autopilot.update` — after each physics step: timers, failsafes, land detection;
* :meth:`Autopilot.stream_frame` — the frame of a stream that is due on a link.

Setpoints are validated here once for both personalities: a non-finite used field, thrust outside
[0, 1], an unknown frame or an unsupported type_mask makes the message ignored and counted in
``counters.ignored_setpoints`` (by reason) — it then does not keep an offboard stream alive either.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from offboard.mavlink.dialect import mavlink
from sitl_mock import telemetry as tm
from sitl_mock.guidance import IDLE, ZERO3, Command, Guidance, Quat, Vec3, level_quat, yaw_ned_of
from sitl_mock.personality import LinkPort as Link
from sitl_mock.personality import SimulatorParams, VehiclePort

Msg = Any  #: a pymavlink message object

# SET_ATTITUDE_TARGET type_mask bits (common.xml ATTITUDE_TARGET_TYPEMASK).
ROLL_RATE_IGNORE = 1
PITCH_RATE_IGNORE = 2
YAW_RATE_IGNORE = 4
THRUST_BODY_SET = 32
THROTTLE_IGNORE = 64
ATTITUDE_IGNORE = 128
_RATES_IGNORE = ROLL_RATE_IGNORE | PITCH_RATE_IGNORE | YAW_RATE_IGNORE
# SET_POSITION_TARGET_LOCAL_NED type_mask bits (POSITION_TARGET_TYPEMASK).
POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
FORCE_SET = 1 << 9
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE_PT = 1 << 11


@dataclass(frozen=True, slots=True)
class AttitudeSetpoint:
    """A validated SET_ATTITUDE_TARGET: body rates (FRD rad/s) or an attitude, and thrust 0..1."""

    rates_frd_rad_s: Vec3
    #: Attitude FRD→NED (normalized), or None for pure rate control (ATTITUDE_IGNORE).
    q_ned_frd: Quat | None
    #: Normalized thrust, or None when the throttle-ignore bit was set.
    thrust: float | None
    type_mask: int


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    """A validated SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED)."""

    #: Position NED m; None on axes that follow the vehicle (velocity control).
    pos_ned_m: tuple[float | None, float | None, float | None]
    vel_ned_m_s: Vec3
    yaw_ned_rad: float | None
    yaw_rate_ned_rad_s: float
    #: Acceleration feed-forward NED m/s² (zero when the type_mask ignores it).
    acc_ned_m_s2: Vec3 = ZERO3


Setpoint = AttitudeSetpoint | PositionSetpoint


@dataclass
class ParamSpec:
    name: str
    #: MAV_PARAM_TYPE of the parameter.
    mav_type: int
    value: float | int
    on_set: Callable[[float | int], None] | None = None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def float_bits_of_int(value: int) -> float:
    """PX4's bytewise encoding: the int32's bit pattern carried in the float field."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]  # type: ignore[no-any-return]


def int_of_float_bits(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]  # type: ignore[no-any-return]


class Autopilot:
    """Base of the personalities; see the module docstring."""

    #: HEARTBEAT.autopilot of this personality.
    AUTOPILOT: ClassVar[int]
    #: Do bytewise int parameter encoding (PX4) instead of value casts (ArduPilot).
    PARAM_BYTEWISE: ClassVar[bool]
    #: The simulator's own parameters (:mod:`sitl_mock.sim_params`), set by the personality.
    sim: SimulatorParams | None = None

    def __init__(self, veh: VehiclePort, hover_throttle: float) -> None:
        self.veh = veh
        self.cfg = veh.config
        self.phys = veh.physics
        #: The estimate (:mod:`sitl_mock.estimator`; the physics itself when ideal): what telemetry
        #: reports and what the autopilot's own Hold / Land / Takeoff control flies on, as on a real
        #: autopilot. Touchdown (``phys.landed``) stays the physics' land detector.
        self.estimator = veh.estimator
        self.nav = veh.estimator.output
        self.counters = veh.stats
        self.guidance = Guidance(self.cfg.position_control, hover_throttle)
        self.armed = False
        self.params: dict[str, ParamSpec] = {}
        self.setpoint: Setpoint | None = None
        #: Simulated time of the newest valid setpoint, µs (None: never).
        self.setpoint_t_us: int | None = None
        self._was_landed = True
        #: Internal flight target of the current mode (hold point etc.), set by enter_task().
        self._task: str = "idle"
        self._hold_ned: Vec3 = (0.0, 0.0, 0.0)
        self._hold_yaw = 0.0
        self._takeoff_z = 0.0
        self._climb_z = 0.0
        self._task_t0_us = 0
        self._rates_sp: Vec3 = ZERO3

    # ------------------------------------------------------------------ personality interface
    @property
    def mode_name(self) -> str:
        raise NotImplementedError

    def handle(self, link: Link, msg: Msg) -> None:
        raise NotImplementedError

    def control(self, t_us: int) -> Command:
        raise NotImplementedError

    def update(self, t_us: int) -> None:
        raise NotImplementedError

    def heartbeat(self, mav: mavlink.MAVLink) -> Msg:
        raise NotImplementedError

    def sensor_health(self) -> int:
        return tm.SENSORS_PRESENT | (tm.SENSOR_PREARM if self.armable() else 0)

    def armable(self) -> bool:
        return True

    def landed_state(self) -> int:
        raise NotImplementedError

    def may_send(self, msg_id: int) -> bool:
        """False for a stream that exists but has nothing to say yet (ArduPilot before its EKF)."""
        return True

    # ------------------------------------------------------------------ telemetry
    def stream_frame(self, link: Link, msg_id: int, t_us: int) -> bytes | None:
        """The frame of the stream *msg_id* due at *t_us* (what :meth:`build` + encoding give),
        or None. The frequent streams are packed straight from their field values
        (``tm.FAST_STREAMS``): no message object per sample."""
        if msg_id in tm.FAST_STREAMS:
            if not self.may_send(msg_id):
                return None
            nav, est = self.nav, self.estimator
            if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
                args = tm.attitude_args(est.attitude_stamp_us(t_us), nav)
            elif msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
                args = tm.local_position_ned_args(est.position_stamp_us(t_us), nav)
            elif msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
                args = tm.attitude_quaternion_args(est.attitude_stamp_us(t_us), nav)
            elif msg_id == mavlink.MAVLINK_MSG_ID_ODOMETRY:
                args = tm.odometry_args(est.position_stamp_us(t_us), nav)
            elif msg_id == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU:
                args = tm.highres_imu_args(t_us, self.phys, self.cfg.home)  # the sensors, not the estimate
            else:
                args = tm.global_position_int_args(est.position_stamp_us(t_us), nav, self.cfg.home)
            return link.packers[msg_id](*args)
        msg = self.build(link, msg_id, t_us)
        return None if msg is None else link.conn.codec.encode(msg)

    def build(self, link: Link, msg_id: int, t_us: int) -> Msg | None:
        """The message *msg_id* at simulated time *t_us*, or None if this personality cannot send it."""
        mav = link.mav
        nav, est, cfg = self.nav, self.estimator, self.cfg
        if not self.may_send(msg_id):
            return None
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat(mav)
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            return tm.attitude(mav, est.attitude_stamp_us(t_us), nav)
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            return tm.attitude_quaternion(mav, est.attitude_stamp_us(t_us), nav)
        if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return tm.local_position_ned(mav, est.position_stamp_us(t_us), nav)
        if msg_id == mavlink.MAVLINK_MSG_ID_ODOMETRY:
            return tm.odometry(mav, est.position_stamp_us(t_us), nav)
        if msg_id == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU:
            return tm.highres_imu(mav, t_us, self.phys, cfg.home)
        if msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return tm.global_position_int(mav, est.position_stamp_us(t_us), nav, cfg.home)
        if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            return tm.sys_status(mav, cfg.battery, self.sensor_health())
        if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, self.landed_state())
        if msg_id == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
            return tm.battery_status(mav, cfg.battery)
        if msg_id == mavlink.MAVLINK_MSG_ID_TIMESYNC:
            return tm.timesync_request(mav, t_us)
        if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
            # The lockstep end-of-frame marker is a SYSTEM_TIME: no second one from the stream.
            return None if self.veh.lockstep_engaged else tm.system_time(mav, t_us, cfg.time.epoch_unix_us)
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return tm.home_position(mav, t_us, cfg.home)
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET:
            return tm.attitude_target(mav, t_us, self._rates_sp)
        if msg_id == mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            if not self.position_control_active():
                return None  # PX4 sends it only while its position controller runs (none in rate offboard)
            return tm.position_target_local_ned(mav, t_us, self.position_target(), ZERO3)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            section = cfg.px4 if cfg.personality == "px4" else cfg.ardupilot
            assert section is not None
            return tm.autopilot_version(mav, self.AUTOPILOT, section.flight_sw_version, cfg.link.system_id)
        return None

    def position_control_active(self) -> bool:
        """The internal position controller flies the vehicle (armed, in a task other than rate or
        attitude offboard control)."""
        if not self.armed or self._task in ("idle", "angle"):
            return False
        return self._task != "setpoint" or isinstance(self.setpoint, PositionSetpoint)

    def position_target(self) -> tuple[float | None, float | None, float | None]:
        if self._task in ("hold", "takeoff"):
            return self._hold_ned
        return (None, None, None)

    # ------------------------------------------------------------------ replies
    def ack(self, link: Link, msg: Msg, command: int, result: int, progress: int = 0) -> None:
        """COMMAND_ACK from our sysid/compid addressed back to the sender (PX4 ``answer_command``,
        ArduPilot ``mavlink_msg_command_ack_send(..., msg.sysid, msg.compid)``)."""
        link.send(link.mav.command_ack_encode(command, result, progress, 0, msg.get_srcSystem(),
                                              msg.get_srcComponent()))
        name = mavlink.enums["MAV_RESULT"][result].name if result in mavlink.enums["MAV_RESULT"] else str(result)
        by = self.counters.commands_by_result
        by[name] = by.get(name, 0) + 1

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT on every link (a single chunk: texts here are ≤ 50 characters)."""
        for link in self.veh.links:
            link.send(link.mav.statustext_encode(severity, text.encode()[:50], 0, 0))
        self.veh.record("statustext", text)

    # ------------------------------------------------------------------ setpoints
    def parse_attitude_target(self, msg: Msg) -> AttitudeSetpoint | None:
        """Validate SET_ATTITUDE_TARGET (common.xml; PX4 ``handle_message_set_attitude_target``)."""
        mask = int(msg.type_mask)
        rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
        thrust: float | None = None
        if not mask & THROTTLE_IGNORE:
            thrust = float(msg.thrust)
            if not math.isfinite(thrust):
                self.counters.ignore("non-finite thrust")
                return None
        q: Quat | None = None
        if not mask & ATTITUDE_IGNORE:
            qv = tuple(float(c) for c in msg.q)
            n = math.sqrt(sum(c * c for c in qv)) if _finite(*qv) else math.nan
            if not math.isfinite(n) or n < 1e-6:
                self.counters.ignore("invalid quaternion")
                return None
            q = (qv[0] / n, qv[1] / n, qv[2] / n, qv[3] / n)
        if mask & _RATES_IGNORE:  # rates the mask ignores are neither checked nor flown
            rates = (0.0 if mask & ROLL_RATE_IGNORE else rates[0], 0.0 if mask & PITCH_RATE_IGNORE else rates[1],
                     0.0 if mask & YAW_RATE_IGNORE else rates[2])
        isfinite = math.isfinite
        if not (isfinite(rates[0]) and isfinite(rates[1]) and isfinite(rates[2])):
            self.counters.ignore("non-finite rates")
            return None
        return AttitudeSetpoint(rates, q, thrust, mask)

    def parse_position_target(self, msg: Msg) -> PositionSetpoint | None:
        """Validate SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED: a position and / or a velocity
        (each group all three axes or none), with an optional acceleration feed-forward (all three or
        none; MAVSDK's position-velocity-acceleration setpoint uses all of them). A force
        (FORCE_SET with the acceleration used) is refused, as PX4 (``mavlink_receiver.cpp``: "force not
        supported") and ArduCopter (``GCS_MAVLink_Copter.cpp``: GUIDED reset) refuse it; acceleration-only
        targets are not supported by the mock."""
        if int(msg.coordinate_frame) != mavlink.MAV_FRAME_LOCAL_NED:
            self.counters.ignore("unsupported frame")
            return None
        mask = int(msg.type_mask)
        pos_used = (mask & POS_IGNORE) == 0
        vel_used = (mask & VEL_IGNORE) == 0
        acc_used = (mask & ACC_IGNORE) == 0
        if (mask & POS_IGNORE) not in (0, POS_IGNORE) or (mask & VEL_IGNORE) not in (0, VEL_IGNORE) \
                or (mask & ACC_IGNORE) not in (0, ACC_IGNORE) or not (pos_used or vel_used) \
                or (acc_used and mask & FORCE_SET):
            self.counters.ignore("unsupported type_mask")
            return None
        pos = (float(msg.x), float(msg.y), float(msg.z))
        vel = (float(msg.vx), float(msg.vy), float(msg.vz))
        acc = (float(msg.afx), float(msg.afy), float(msg.afz))
        yaw = None if mask & YAW_IGNORE else float(msg.yaw)
        yaw_rate = 0.0 if mask & YAW_RATE_IGNORE_PT else float(msg.yaw_rate)
        check = [*(pos if pos_used else ()), *(vel if vel_used else ()), *(acc if acc_used else ()),
                 *(() if yaw is None else (yaw,)), yaw_rate]
        if not _finite(*check):
            self.counters.ignore("non-finite position target")
            return None
        return PositionSetpoint(pos if pos_used else (None, None, None), vel if vel_used else ZERO3, yaw, yaw_rate,
                                acc if acc_used else ZERO3)

    def fly_setpoint(self, t_us: int, sp: Setpoint, thrust_default: float = 0.0) -> Command:
        """Fly an offboard setpoint: rates + thrust straight to the rate loop, an attitude through
        the attitude P loop, a position/velocity through the internal position controller."""
        if isinstance(sp, PositionSetpoint):
            return self.guidance.track(t_us, self.nav, sp.pos_ned_m, sp.vel_ned_m_s, sp.yaw_ned_rad,
                                       sp.yaw_rate_ned_rad_s, sp.acc_ned_m_s2)
        thrust = thrust_default if sp.thrust is None else sp.thrust
        if sp.q_ned_frd is None:
            return thrust, sp.rates_frd_rad_s
        return thrust, self.guidance.attitude_rates(self.nav.q_ned_frd, sp.q_ned_frd, sp.rates_frd_rad_s)

    # ------------------------------------------------------------------ internal flight tasks
    def enter_task(self, task: str, t_us: int) -> None:
        """Start an internal task: ``idle``, ``hold``, ``descend`` (xy held), ``sink`` (level, xy
        free), ``takeoff``, ``return``, ``setpoint`` (offboard) or ``climb`` (ArduPilot climb-rate)."""
        self._task = task
        self._task_t0_us = t_us
        self.guidance.reset()
        self._hold_ned = self.nav.pos_ned_m
        self._hold_yaw = yaw_ned_of(self.nav.q_ned_frd)
        self._climb_z = self._hold_ned[2]

    def fly_task(self, t_us: int, descend_m_s: float = 0.0, takeoff_alt_m: float = 0.0,
                 takeoff_speed_m_s: float = 1.0, return_alt_m: float = 0.0) -> Command:
        """The command of the current internal task (see :meth:`enter_task`)."""
        task, phys, nav = self._task, self.phys, self.nav
        if task == "idle":
            return IDLE
        if task in ("hold", "descend", "sink", "return") and phys.landed:
            return IDLE  # on the ground: motors at idle, the land detector keeps it landed
        if task == "hold":
            return self.guidance.track(t_us, nav, self._hold_ned, ZERO3, self._hold_yaw)
        if task == "descend":
            x, y, _ = self._hold_ned
            return self.guidance.track(t_us, nav, (x, y, None), (0.0, 0.0, descend_m_s), self._hold_yaw)
        if task == "sink":
            # Level attitude, no position hold (PX4 ALTCTL / ArduCopter ALT_HOLD with centred sticks).
            zref = self._hold_ned[2] + descend_m_s * (t_us - self._task_t0_us) * 1e-6
            thrust = self.guidance.climb_thrust(t_us, nav, zref, descend_m_s)
            return thrust, self.guidance.attitude_rates(nav.q_ned_frd, level_quat(self._hold_yaw))
        if task == "takeoff":
            x, y, z0 = self._hold_ned
            target = -takeoff_alt_m  # NED z of the takeoff altitude above home
            elapsed = (t_us - self._task_t0_us) * 1e-6
            zref = max(target, z0 - takeoff_speed_m_s * elapsed)
            vref = -takeoff_speed_m_s if zref > target else 0.0
            return self.guidance.track(t_us, nav, (x, y, zref), (0.0, 0.0, vref), self._hold_yaw)
        if task == "return":
            return self._fly_return(t_us, descend_m_s, return_alt_m)
        return IDLE

    def _fly_return(self, t_us: int, land_speed_m_s: float, return_alt_m: float) -> Command:
        """RTL: climb to the return altitude, fly home at it, then descend (PX4 AUTO.RTL /
        ArduCopter RTL, without the loiter phases)."""
        nav = self.nav
        x, y, z = nav.pos_ned_m
        alt_z = min(-return_alt_m, self._hold_ned[2])
        radius = self.cfg.position_control.arrive_radius_m
        if math.hypot(x, y) > 4 * radius:
            if z > alt_z + 4 * radius:  # climb first, in place
                return self.guidance.track(t_us, nav, (self._hold_ned[0], self._hold_ned[1], alt_z), ZERO3,
                                           self._hold_yaw)
            self._hold_ned = (0.0, 0.0, alt_z)
            return self.guidance.track(t_us, nav, (0.0, 0.0, alt_z), ZERO3, self._hold_yaw)
        return self.guidance.track(t_us, nav, (0.0, 0.0, None), (0.0, 0.0, land_speed_m_s), self._hold_yaw)

    def takeoff_reached(self, takeoff_alt_m: float) -> bool:
        return self.nav.pos_ned_m[2] <= -takeoff_alt_m + self.cfg.position_control.arrive_radius_m

    # ------------------------------------------------------------------ parameters
    def add_param(self, name: str, mav_type: int, value: float | int,
                  on_set: Callable[[float | int], None] | None = None) -> None:
        self.params[name] = ParamSpec(name, mav_type, value, on_set)

    def param(self, name: str) -> float | int:
        return self.params[name].value

    def _param_value_msg(self, link: Link, spec: ParamSpec) -> Msg:
        names = list(self.params)
        if spec.mav_type == mavlink.MAV_PARAM_TYPE_REAL32:
            wire = float(spec.value)
        elif self.PARAM_BYTEWISE:
            wire = float_bits_of_int(int(spec.value))
        else:
            wire = float(spec.value)
        return link.mav.param_value_encode(spec.name.encode(), wire, spec.mav_type, len(names), names.index(spec.name))

    def handle_param(self, link: Link, msg: Msg) -> bool:
        """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET; True if *msg* was one of them.

        PX4 (``mavlink_parameters.cpp``): unknown names, bad indices and type mismatches get no reply;
        a successful set is echoed with PARAM_VALUE. ArduPilot (``GCS_Param.cpp``): values are cast
        to float on the wire with the parameter's real type; a set is cast to that type.
        """
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return False
        if not self.addressed_to_us(msg.target_system, msg.target_component):
            return True
        if kind == "PARAM_REQUEST_LIST":
            self.param_list_prefix(link)
            for spec in self.params.values():
                link.send(self._param_value_msg(link, spec))
            return True
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                names = list(self.params)
                spec = self.params[names[msg.param_index]] if msg.param_index < len(names) else None
            else:
                spec = self.params.get(name)
            if spec is not None:
                link.send(self._param_value_msg(link, spec))
            return True
        spec = self.params.get(name)
        if spec is None:
            return True
        value = self.decode_param_set(spec, float(msg.param_value), int(msg.param_type))
        if value is None:
            return True
        spec.value = value
        if spec.on_set is not None:
            spec.on_set(value)
        link.send(self._param_value_msg(link, spec))
        return True

    def param_list_prefix(self, link: Link) -> None:
        """Anything sent before the parameters in a PARAM_REQUEST_LIST answer (PX4: _HASH_CHECK)."""

    def decode_param_set(self, spec: ParamSpec, wire: float, wire_type: int) -> float | int | None:
        raise NotImplementedError

    def addressed_to_us(self, target_system: int, target_component: int) -> bool:
        link = self.cfg.link
        return target_system in (0, link.system_id) and target_component in (0, link.component_id)

    # ------------------------------------------------------------------ arming bookkeeping
    def set_armed(self, armed: bool, reason: str) -> None:
        if armed == self.armed:
            return
        self.armed = armed
        self.veh.record("arming", f"{'armed' if armed else 'disarmed'} ({reason})")
        if not armed:
            self.phys.reset_rate_integral()
