"""ArduPilot (ArduCopter) personality.

Sources (ArduPilot): ``ArduCopter/GCS_MAVLink_Copter.cpp`` (``handle_message_set_attitude_target``,
``handle_command_int_packet``, stream groups), ``ArduCopter/mode_guided.cpp`` (``angle_control_run``,
``get_timeout_ms``), ``libraries/GCS_MAVLink/GCS_Common.cpp`` (HEARTBEAT base_mode, DO_SET_MODE,
ARM_DISARM, SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM), ``libraries/GCS_MAVLink/GCS_Param.cpp``; and
the behaviour of a real ArduCopter 4.7.0-dev SITL (``/work/shared/spec/autopilot-mavlink.md``):

* HEARTBEAT: autopilot ARDUPILOTMEGA (3), custom_mode = mode number, base_mode = 0x51 (+0x08 in the
  modes that run the horizontal position controller, armed or not — GUIDED without attitude targets,
  LAND, LOITER …; +0x80 armed); system_status STANDBY on the ground, ACTIVE in the air; boots in
  STABILIZE;
* a fresh link gets only HEARTBEAT and TIMESYNC until streams are requested (SET_MESSAGE_INTERVAL,
  per link, ACCEPTED / FAILED; REQUEST_DATA_STREAM by stream group, no ACK);
* LOCAL_POSITION_NED / GLOBAL_POSITION_INT / HOME_POSITION exist only once the "EKF" is ready
  (``ardupilot.ekf_ready_s`` after boot); before that arming is refused with FAILED and the observed
  STATUSTEXT "Arm: AHRS: waiting for home" (force-arm 2989 skips the checks);
* GUIDED is accepted while disarmed even without a position; armed it needs one;
* SET_ATTITUDE_TARGET is silently ignored outside GUIDED / GUIDED_NOGPS (counted as "not in GUIDED");
  throttle-ignore, a partial rate mask or a non-unit quaternion reset GUIDED to a position hold;
  thrust is a climb rate (0.5 holds, (t − 0.5)·2·WPNAV_SPEED_UP up, (0.5 − t)·2·WPNAV_SPEED_DN down,
  flown by the internal altitude controller) unless GUID_OPTIONS bit 3 (8) makes it thrust;
* GUID_TIMEOUT (min 0.1 s) after the last attitude target: level at the current yaw, zero rates,
  climb rate 0 (hold altitude), back to climb-rate semantics — staying in GUIDED, no failsafe;
* from the ground an attitude target's thrust acts only after ARMING_DELAY_SEC (``arming_delay_s``) and
  MOT_SPOOL_TIME, for a positive thrust; EXTENDED_SYS_STATE leaves ON_GROUND once that spool-up is done
  (``land_complete`` cleared), before the vehicle moves;
* SET_POSITION_TARGET_LOCAL_NED in GUIDED: position, velocity and acceleration (feed-forward) targets
  flown by the internal position controller — never from the ground (``is_disarmed_or_landed``: a
  position target on the ground leaves the motors at ground idle); after GUID_TIMEOUT without a new one,
  the velocity and acceleration targets are zeroed and the position held;
* NAV_TAKEOFF works in GUIDED only, armed; the climb starts ``takeoff_spool_s`` after the ACK and a
  setpoint cancels it (before the lift-off, that leaves the vehicle on the ground); LAND descends at
  LAND_SPEED and disarms on touchdown; DISARM_DELAY disarms a vehicle that sits armed on the ground.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import ClassVar

from offboard.mavlink.dialect import mavlink
from sitl_mock import telemetry as tm
from sitl_mock.ac_attitude import BodyRateInput
from sitl_mock.autopilot import (
    ATTITUDE_IGNORE,
    PITCH_RATE_IGNORE,
    ROLL_RATE_IGNORE,
    THROTTLE_IGNORE,
    YAW_RATE_IGNORE,
    Autopilot,
    Msg,
    ParamSpec,
    PositionSetpoint,
)
from sitl_mock.config import MockConfig
from sitl_mock.guidance import IDLE, ZERO3, Command, Quat, Vec3, level_quat, yaw_ned_of
from sitl_mock.personality import LinkPort as Link
from sitl_mock.personality import VehiclePort, register
from sitl_mock.sim_params import ArduPilotSimParams

R = mavlink

#: ArduCopter flight modes (``ArduCopter/mode.h``) that the mock flies.
MODES: dict[str, int] = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
                         "RTL": 6, "LAND": 9, "POSHOLD": 16, "BRAKE": 17, "GUIDED_NOGPS": 20}
MODE_NAMES = {v: k for k, v in MODES.items()}
_NEEDS_POSITION = frozenset({"GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE", "AUTO"})
_ARMABLE = frozenset({"STABILIZE", "ACRO", "ALT_HOLD", "GUIDED", "LOITER", "POSHOLD", "GUIDED_NOGPS"})
_GUIDED = frozenset({"GUIDED", "GUIDED_NOGPS"})
FORCE_ARM = 2989  #: ARM_DISARM param2 skipping the arming checks
FORCE_DISARM = 21196
#: REQUEST_DATA_STREAM groups (STREAM_*_msgs[] of GCS_MAVLink_Copter.cpp), reduced to what the mock
#: sends; EXTENDED_SYS_STATE is put with EXTENDED_STATUS (an assumption).
STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: ("HIGHRES_IMU",),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "EXTENDED_SYS_STATE"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA2: (),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME", "BATTERY_STATUS"),
}
#: Parameter types (ParametersG2 / Parameters.cpp): GUID_OPTIONS AP_Int32, DISARM_DELAY AP_Int8.
_PARAM_TYPES = {"GUID_OPTIONS": mavlink.MAV_PARAM_TYPE_INT32, "DISARM_DELAY": mavlink.MAV_PARAM_TYPE_INT8,
                "ATC_ANGLE_BOOST": mavlink.MAV_PARAM_TYPE_INT8}
_NEEDS_EKF = frozenset({mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                        mavlink.MAVLINK_MSG_ID_HOME_POSITION})


def _finite(*v: float) -> bool:
    return all(math.isfinite(x) for x in v)


def _rate_yaw_p(cfg: MockConfig) -> float:
    """ATC_RAT_YAW_P: the vehicle's rate loop's yaw P (it bounds the heading error)."""
    af = cfg.plant.airframe
    return af.rate_control.p[2] if af is not None else 0.0


def body_rate_input(cfg: MockConfig) -> BodyRateInput:
    """ArduCopter's body-rate input path with *cfg*'s parameters: ATC_ANG_*_P (``position_control.att_p``),
    ATC_ACCEL_R/P/Y_MAX (``ardupilot.params``, cdeg/s²) and the vehicle's ATC_RAT_YAW_P."""
    assert cfg.ardupilot is not None
    p = cfg.ardupilot.params
    accel = (math.radians(p.ATC_ACCEL_R_MAX / 100.0), math.radians(p.ATC_ACCEL_P_MAX / 100.0),
             math.radians(p.ATC_ACCEL_Y_MAX / 100.0))
    return BodyRateInput(cfg.position_control.att_p, accel, _rate_yaw_p(cfg))


@register("ardupilot")
class ArduPilot(Autopilot):
    AUTOPILOT: ClassVar[int] = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    PARAM_BYTEWISE: ClassVar[bool] = False

    def __init__(self, veh: VehiclePort) -> None:
        acfg = veh.config.ardupilot
        assert acfg is not None
        super().__init__(veh, acfg.params.MOT_THST_HOVER)
        self.acfg = acfg
        for name in acfg.params.__slots__:  # type: ignore[attr-defined]
            self.add_param(name, _PARAM_TYPES.get(name, mavlink.MAV_PARAM_TYPE_REAL32), getattr(acfg.params, name))
        self.params["MOT_THST_HOVER"].on_set = lambda v: self.guidance.set_hover_throttle(float(v))
        #: ArduPilot SITL's own simulation parameters (SIM_WIND_*, SIM_ENGINE_*, SIM_SHOVE_*).
        self.sim = ArduPilotSimParams(self.phys, acfg.sitl, veh.dt_us, veh.record,
                                      lambda name, value: setattr(self.params[name], "value", value))
        for sp in self.sim.params():
            self.add_param(sp.name, sp.mav_type, sp.value, sp.on_set)
        self.mode = "STABILIZE"
        self.ekf_ready = False
        #: GUIDED sub-mode: "pos" (hold / position / velocity target), "angle" (attitude target), "takeoff".
        self.guided_sub = "pos"
        self._angle_q: Quat | None = None
        self._angle_rates: Vec3 = ZERO3
        #: AC_AttitudeControl's body-rate input path (attitude target, shaped rate target) for body-rate
        #: attitude targets (attitude ignored): :mod:`sitl_mock.ac_attitude`.
        self._rate_input = body_rate_input(self.cfg)
        for name in ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX"):
            self.params[name].on_set = lambda v: self._rate_input.set_accel_max(self._accel_max(), self._rate_yaw_p())
        self._angle_value = 0.0  # thrust (use_thrust) or climb rate up, m/s
        self._angle_use_thrust = False
        self._angle_t_us = 0
        self._angle_timed_out = False
        self._z_target = 0.0
        self._takeoff_alt_m = acfg.default_takeoff_alt_m
        self._landed_us = 0
        #: Arming time, µs, and AP_Motors' spool state: 0 ground idle … 1 THROTTLE_UNLIMITED (see _fly_angle).
        self._arm_us = 0
        self._spool = 0.0
        self.enter_task("idle", 0)

    # ------------------------------------------------------------------ state reporting
    @property
    def mode_name(self) -> str:
        return self.mode

    def _pos_control_active(self) -> bool:
        """``pos_control->is_active_xy()``: the modes that run the horizontal position controller,
        armed or not, in the air or on the ground (observed: GUIDED and LAND disarmed 0x59, GUIDED
        armed 0xd9 until attitude targets arrive, then 0xd1)."""
        if self.mode in _GUIDED:
            return self.guided_sub != "angle"
        return self.mode in ("LOITER", "RTL", "BRAKE", "POSHOLD", "LAND")

    def heartbeat(self, mav: mavlink.MAVLink) -> Msg:
        base = (mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if self._pos_control_active():
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_STANDBY if self.phys.landed else mavlink.MAV_STATE_ACTIVE
        return mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, self.AUTOPILOT, base, MODES[self.mode], status, 3)

    def landed_state(self) -> int:
        """GCS_MAVLINK_Copter ``landed_state``: ON_GROUND while ``land_complete`` — which GUIDED's
        ``angle_control_run`` clears once the motors reach full range for a positive thrust, still on the
        ground (real SITL: EXTENDED_SYS_STATE IN_AIR 2.51 s after the arm, as the spool-up ends)."""
        if self.phys.landed and not self._spooled_for_takeoff():
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.mode == "LAND":
            return mavlink.MAV_LANDED_STATE_LANDING
        if self.mode in _GUIDED and self.guided_sub == "takeoff":
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def _spooled_for_takeoff(self) -> bool:
        """Armed in GUIDED with a positive attitude-target thrust and the spool-up done (see :meth:`_fly_angle`)."""
        return (self.armed and self.mode in _GUIDED and self.guided_sub == "angle" and self._angle_value > 0.0
                and self._spool >= 1.0)

    def sensor_health(self) -> int:
        health = tm.SENSORS_PRESENT & ~tm.SENSOR_GPS
        if self.ekf_ready:
            health |= tm.SENSOR_GPS | tm.SENSOR_PREARM
        return health

    def armable(self) -> bool:
        return self.ekf_ready and self.mode in _ARMABLE

    def may_send(self, msg_id: int) -> bool:
        return self.ekf_ready or msg_id not in _NEEDS_EKF

    # ------------------------------------------------------------------ modes
    def _set_mode(self, number: int) -> bool:
        """``set_mode``: False (→ FAILED) for unknown modes and position modes without a position,
        except GUIDED while disarmed (observed)."""
        name = MODE_NAMES.get(number)
        if name is None or name == "AUTO":  # AUTO needs a mission, which never exists here
            return False
        if name in _NEEDS_POSITION and not self.ekf_ready and not (name == "GUIDED" and not self.armed):
            return False
        if name == self.mode:
            return True
        self.mode = name
        self._enter_mode()
        self.veh.record("mode", name)
        return True

    def _enter_mode(self) -> None:
        t = self.veh.t_us
        self.guided_sub = "pos"
        self._angle_q = None
        if self.mode in ("LOITER", "BRAKE", "POSHOLD") or self.mode in _GUIDED:
            self.enter_task("hold", t)
        elif self.mode == "LAND":
            self.enter_task("descend", t)
        elif self.mode == "RTL":
            self.enter_task("return", t)
        else:  # STABILIZE, ACRO, ALT_HOLD with SITL's centred sticks: level, hold altitude
            self.enter_task("sink", t)

    def _guided_reset(self) -> None:
        """``mode_guided.init(true)``: back to a position hold where the vehicle is."""
        self.guided_sub = "pos"
        self._angle_q = None
        self.enter_task("hold", self.veh.t_us)

    # ------------------------------------------------------------------ inbound
    def handle(self, link: Link, msg: Msg) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(link, msg, kind == "COMMAND_INT")
        elif kind == "SET_ATTITUDE_TARGET":
            self._attitude_target(msg)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            if not self.addressed_to_us(msg.target_system, msg.target_component):
                self.counters.ignore("not for us")
            elif self.mode not in _GUIDED:
                self.counters.ignore("not in GUIDED")
            else:
                sp = self.parse_position_target(msg)
                if sp is not None:
                    if self.guided_sub != "pos" or self._task != "setpoint":
                        self.guided_sub = "pos"
                        self.enter_task("setpoint", self.veh.t_us)
                    self.setpoint, self.setpoint_t_us = sp, self.veh.t_us
        elif kind == "SET_MODE":
            if msg.target_system != self.cfg.link.system_id:
                self.counters.commands_not_for_us += 1
                return
            if int(msg.base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = R.MAV_RESULT_ACCEPTED if self._set_mode(int(msg.custom_mode)) else R.MAV_RESULT_FAILED
            else:
                result = R.MAV_RESULT_UNSUPPORTED
            self.ack(link, msg, mavlink.MAVLINK_MSG_ID_SET_MODE, result)
        elif kind == "REQUEST_DATA_STREAM":
            if self.addressed_to_us(msg.target_system, msg.target_component):
                self._request_data_stream(link, int(msg.req_stream_id), int(msg.req_message_rate),
                                          int(msg.start_stop))
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                link.send(link.mav.timesync_encode(self.veh.t_us * 1000, msg.ts1))
        else:
            self.handle_param(link, msg)

    def _request_data_stream(self, link: Link, stream_id: int, rate_hz: int, start_stop: int) -> None:
        """GCS_Common.cpp ``handle_request_data_stream``: start_stop 0 → off, 1 → rate; no ACK."""
        if start_stop not in (0, 1):
            return
        hz = rate_hz if start_stop == 1 else 0
        groups = list(STREAM_GROUPS) if stream_id == mavlink.MAV_DATA_STREAM_ALL else [stream_id]
        for group in groups:
            for name in STREAM_GROUPS.get(group, ()):
                link.streams.set_interval(tm.STREAM_IDS[name], tm.hz_to_us(hz), self.veh.t_us)

    def _attitude_target(self, msg: Msg) -> None:
        """``handle_message_set_attitude_target`` + ``ModeGuided::set_angle``."""
        if not self.addressed_to_us(msg.target_system, msg.target_component):
            self.counters.ignore("not for us")
            return
        if self.mode not in _GUIDED:
            self.counters.ignore("not in GUIDED")  # silently: no ACK, no effect
            return
        mask = int(msg.type_mask)
        if mask & THROTTLE_IGNORE:
            self.counters.ignore("throttle ignore: GUIDED reset")
            self._guided_reset()
            return
        q: Quat | None = None
        if not mask & ATTITUDE_IGNORE:
            qv = tuple(float(c) for c in msg.q)
            if not _finite(*qv) or abs(math.sqrt(sum(c * c for c in qv)) - 1.0) > 1e-3:
                self.counters.ignore("non-unit quaternion: GUIDED reset")
                self._guided_reset()
                return
            q = qv  # type: ignore[assignment]
        rate_bits = mask & (ROLL_RATE_IGNORE | PITCH_RATE_IGNORE | YAW_RATE_IGNORE)
        rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
        if rate_bits == 0:
            if not _finite(*rates):
                self.counters.ignore("non-finite rates")
                return
        elif rate_bits == ROLL_RATE_IGNORE | PITCH_RATE_IGNORE | YAW_RATE_IGNORE:
            rates = ZERO3
        else:
            self.counters.ignore("partial rate mask: GUIDED reset")
            self._guided_reset()
            return
        thrust = float(msg.thrust)
        if not math.isfinite(thrust):
            self.counters.ignore("non-finite thrust")
            return
        use_thrust = bool(int(self.param("GUID_OPTIONS")) & 8)
        if use_thrust:
            value = max(-1.0, min(1.0, thrust))
        else:
            t = max(0.0, min(1.0, thrust))
            if t > 0.5:
                value = (t - 0.5) * 2.0 * float(self.param("WPNAV_SPEED_UP")) / 100.0
            elif t < 0.5:
                value = -(0.5 - t) * 2.0 * float(self.param("WPNAV_SPEED_DN")) / 100.0
            else:
                value = 0.0
        if self.guided_sub != "angle" or self._task != "angle":
            self.guided_sub = "angle"
            self.enter_task("angle", self.veh.t_us)
            self._z_target = self.nav.pos_ned_m[2]
            # AC_AttitudeControl starts its targets from where the vehicle is (by its estimate).
            self._rate_input.reset(self.nav.q_ned_frd, self.nav.omega_frd_rad_s)
        if self._angle_use_thrust and not use_thrust:
            self._z_target = self.nav.pos_ned_m[2]
        self._angle_q, self._angle_rates, self._angle_value = q, rates, value
        self._angle_use_thrust = use_thrust
        self._angle_t_us = self.veh.t_us
        self._angle_timed_out = False
        self.setpoint_t_us = self.veh.t_us

    def _command(self, link: Link, msg: Msg, is_int: bool) -> None:
        cmd = int(msg.command)
        if not self.addressed_to_us(msg.target_system, msg.target_component):
            self.counters.commands_not_for_us += 1
            return
        p = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)]
        p += [float(msg.x), float(msg.y), float(msg.z)] if is_int else [float(msg.param5), float(msg.param6),
                                                                          float(msg.param7)]
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(p[0], p[1])
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if math.isfinite(p[0]) and int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and math.isfinite(p[1]):
                result = R.MAV_RESULT_ACCEPTED if self._set_mode(int(p[1])) else R.MAV_RESULT_FAILED
            else:
                result = R.MAV_RESULT_UNSUPPORTED
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_message_interval(link, p)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(p[0]) if math.isfinite(p[0]) else -1
            out = self.build(link, msg_id, self.veh.t_us) if msg_id >= 0 else None
            if out is not None:
                link.send(out)
            result = R.MAV_RESULT_ACCEPTED if out is not None else R.MAV_RESULT_FAILED
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            link.send(self.build(link, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, self.veh.t_us))
            result = R.MAV_RESULT_ACCEPTED
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            result = self._takeoff(p[6])
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            result = R.MAV_RESULT_ACCEPTED if self._set_mode(MODES["LAND"]) else R.MAV_RESULT_FAILED
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = R.MAV_RESULT_ACCEPTED if self._set_mode(MODES["RTL"]) else R.MAV_RESULT_FAILED
        elif cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            result = R.MAV_RESULT_ACCEPTED if self._set_mode(MODES["LOITER"]) else R.MAV_RESULT_FAILED
        else:
            result = R.MAV_RESULT_UNSUPPORTED
        self.ack(link, msg, cmd, result)

    def _arm_disarm(self, p1: float, p2: float) -> int:
        """GCS_Common.cpp ``handle_command_component_arm_disarm``."""
        if p1 == 1.0:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if p2 != FORCE_ARM:
                if not self.ekf_ready:
                    self.statustext("Arm: AHRS: waiting for home", mavlink.MAV_SEVERITY_CRITICAL)
                    return R.MAV_RESULT_FAILED
                if self.mode not in _ARMABLE:
                    self.statustext("Arm: Mode not armable", mavlink.MAV_SEVERITY_CRITICAL)
                    return R.MAV_RESULT_FAILED
            self.set_armed(True, "mavlink")
            self._arm_us, self._spool = self.veh.t_us, 0.0
            self._landed_us = 0
            self._was_landed = self.phys.landed
            self._enter_mode()
            return R.MAV_RESULT_ACCEPTED
        if p1 == 0.0:
            if not self.armed:
                return R.MAV_RESULT_ACCEPTED
            if not self.phys.landed and p2 != FORCE_DISARM:
                return R.MAV_RESULT_FAILED
            self.set_armed(False, "mavlink")
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def _set_message_interval(self, link: Link, p: list[float]) -> int:
        """GCS_Common.cpp ``set_message_interval``: −1 stop, 0 default (FAILED without one),
        clamped to [1 ms, 60 s]; unknown ids FAILED."""
        msg_id = int(p[0]) if math.isfinite(p[0]) else -1
        if not link.streams.known(msg_id) or not math.isfinite(p[1]):
            return R.MAV_RESULT_FAILED
        interval = p[1]
        t = self.veh.t_us
        if interval < 0:
            link.streams.set_interval(msg_id, 0, t)
        elif interval == 0:
            default = link.streams.default_us(msg_id)
            if not default:
                return R.MAV_RESULT_FAILED
            link.streams.set_interval(msg_id, default, t)
        else:
            link.streams.set_interval(msg_id, round(min(max(interval, 1000.0), 60e6)), t)
        return R.MAV_RESULT_ACCEPTED

    def _takeoff(self, alt_m: float) -> int:
        """NAV_TAKEOFF (``do_user_takeoff_U_m``): GUIDED only, armed, on the ground."""
        if self.mode not in _GUIDED or not self.armed or not self.phys.landed:
            return R.MAV_RESULT_FAILED
        self._takeoff_alt_m = alt_m if math.isfinite(alt_m) and alt_m > 0 else self.acfg.default_takeoff_alt_m
        self.guided_sub = "takeoff"
        self.enter_task("idle", self.veh.t_us)
        return R.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ parameters
    def decode_param_set(self, spec: ParamSpec, wire: float, wire_type: int) -> float | int | None:
        """ArduPilot casts the value to the parameter's own type, whatever type the request names."""
        if not math.isfinite(wire):
            return None
        if spec.mav_type == mavlink.MAV_PARAM_TYPE_INT8:
            return max(-128, min(127, round(wire)))
        if spec.mav_type == mavlink.MAV_PARAM_TYPE_INT32:
            return max(-(2**31), min(2**31 - 1, round(wire)))
        return wire

    # ------------------------------------------------------------------ simulation
    def control(self, t_us: int) -> Command:
        if not self.armed:
            return IDLE
        if self.mode in _GUIDED and self.guided_sub == "angle":
            cmd = self._fly_angle(t_us)
        elif self.mode in _GUIDED and self.guided_sub == "takeoff":
            cmd = self._fly_takeoff(t_us)
        elif self._task == "setpoint" and isinstance(self.setpoint, PositionSetpoint):
            cmd = self._fly_guided_target(t_us, self.setpoint)
        else:
            speed = float(self.param("LAND_SPEED")) / 100.0 if self.mode in ("LAND", "RTL") else 0.0
            cmd = self.fly_task(t_us, descend_m_s=speed, return_alt_m=float(self.param("RTL_ALT")) / 100.0)
        self._rates_sp = cmd[1]
        return cmd

    def _fly_angle(self, t_us: int) -> Command:
        """``ModeGuided::angle_control_run``: user rates/attitude, thrust or climb rate.

        On the ground (``land_complete``) a positive demand first spools the motors up: no output
        for ARMING_DELAY_SEC after arming (``Copter::motors_output``: the motor interlock), then
        MOT_SPOOL_TIME of ``zero_throttle_and_relax_ac`` while AP_Motors spools to THROTTLE_UNLIMITED;
        a non-positive demand spools them down (``make_safe_ground_handling``). Thrust (GUID_OPTIONS 8)
        goes through ``set_throttle_out(thrust, apply_angle_boost=true)``: with ATC_ANGLE_BOOST it is
        divided by the cosine of the tilt (``get_throttle_boosted``).
        """
        phys = self.phys
        value = self._angle_value
        nav = self.nav
        if phys.landed:
            dt = self.veh.dt_us * 1e-6
            spool_s = float(self.param("MOT_SPOOL_TIME"))
            step = dt / spool_s if spool_s > 0.0 else 1.0
            if value <= 0.0:
                self._spool = max(0.0, self._spool - step)
                return IDLE  # stays on the ground unless the demand is positive
            if t_us - self._arm_us < round(self.acfg.arming_delay_s * 1e6) or self._spool < 1.0:
                if t_us - self._arm_us >= round(self.acfg.arming_delay_s * 1e6):
                    self._spool = min(1.0, self._spool + step)
                self._rate_input.reset(nav.q_ned_frd, nav.omega_frd_rad_s)  # relax the attitude controller
                return IDLE
        if self._angle_q is None:
            rates = self._body_rate_control(self._angle_rates)
        else:
            rates = self.guidance.attitude_rates(nav.q_ned_frd, self._angle_q, self._angle_rates)
        if self._angle_use_thrust:
            thrust = max(0.0, value)
            if int(self.param("ATC_ANGLE_BOOST")):
                _, qx, qy, _ = nav.q_ned_frd
                cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # cos of the thrust axis' tilt = cos roll cos pitch
                thrust *= min(max(10.0 * cos_tilt, 0.0), 1.0) / min(max(cos_tilt, 0.1), 1.0)
            return thrust, rates
        climb_down = -value
        self._z_target += climb_down * self.veh.dt_us * 1e-6
        self._z_target = min(self._z_target, 0.0)
        return self.guidance.climb_thrust(t_us, self.nav, self._z_target, climb_down), rates

    def _fly_guided_target(self, t_us: int, sp: PositionSetpoint) -> Command:
        """``ModeGuided::posvelaccel_control_run`` / ``velaccel_control_run``: on the ground
        (``is_disarmed_or_landed``: ``land_complete``) the motors stay at ground idle
        (``make_safe_ground_handling``) — a position target does not take off; MAV_CMD_NAV_TAKEOFF does —;
        GUID_TIMEOUT after the last target the velocity and acceleration targets are zeroed (the position
        target is kept) and the yaw rate stops."""
        if self.phys.landed:
            return IDLE
        t_last = self.setpoint_t_us
        if t_last is not None and t_us - t_last > round(max(float(self.param("GUID_TIMEOUT")), 0.1) * 1e6):
            sp = replace(sp, vel_ned_m_s=ZERO3, acc_ned_m_s2=ZERO3, yaw_rate_ned_rad_s=0.0)
        return self.fly_setpoint(t_us, sp)

    def _accel_max(self) -> Vec3:
        """ATC_ACCEL_R/P/Y_MAX, cdeg/s² → rad/s² (0: no limit)."""
        r, p, y = (math.radians(float(self.param(n)) / 100.0) for n in ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX",
                                                                            "ATC_ACCEL_Y_MAX"))
        return (r, p, y)

    def _rate_yaw_p(self) -> float:
        return _rate_yaw_p(self.cfg)

    def _body_rate_control(self, rates_frd_rad_s: Vec3) -> Vec3:
        """ArduCopter's ``input_rate_bf_roll_pitch_yaw_rads`` + ``attitude_controller_run_quat`` on the
        estimate (:class:`~sitl_mock.ac_attitude.BodyRateInput`): the command integrated into an
        attitude target, flown as that rate fed forward plus ATC_ANG_*_P on the attitude error."""
        nav = self.nav
        return self._rate_input.update(rates_frd_rad_s, nav.q_ned_frd, nav.omega_frd_rad_s, self.veh.dt_us * 1e-6)

    def _fly_takeoff(self, t_us: int) -> Command:
        if self._task != "takeoff":  # spooling up since the ACK (task "idle"), then climbing
            if t_us - self._task_t0_us < round(self.acfg.takeoff_spool_s * 1e6):
                return IDLE
            self.enter_task("takeoff", t_us)
        return self.fly_task(t_us, takeoff_alt_m=self._takeoff_alt_m,
                             takeoff_speed_m_s=float(self.param("WPNAV_SPEED_UP")) / 100.0)

    def update(self, t_us: int) -> None:
        if not self.ekf_ready and t_us >= round(self.acfg.ekf_ready_s * 1e6):
            self.ekf_ready = True
            self.statustext("EKF3 IMU0 is using GPS")
            self.veh.record("ekf", "ready")
        if not self.armed:
            return
        landed = self.phys.landed
        if self.mode in _GUIDED:
            if self.guided_sub == "angle" and not self._angle_timed_out:
                timeout_us = round(max(float(self.param("GUID_TIMEOUT")), 0.1) * 1e6)
                if t_us - self._angle_t_us > timeout_us:
                    # Level at the current yaw, zero rates, hold altitude, climb-rate mode again.
                    self._angle_timed_out = True
                    self._angle_q = level_quat(yaw_ned_of(self.nav.q_ned_frd))
                    self._angle_rates, self._angle_value = ZERO3, 0.0
                    self._angle_use_thrust = False
                    self._z_target = self.nav.pos_ned_m[2]
                    self.guidance.reset()
                    self.veh.record("guided", "attitude target timeout: level and hold")
            elif self.guided_sub == "takeoff" and self._task == "takeoff" and self.takeoff_reached(self._takeoff_alt_m):
                self._guided_reset()
        if self.mode == "LAND" and landed:  # mode_land.cpp: disarm once land_complete
            self.set_armed(False, "landed")
            self._was_landed = landed
            return
        self._was_landed = landed
        self._auto_disarm(landed)

    def _auto_disarm(self, landed: bool) -> None:
        delay = int(self.param("DISARM_DELAY"))
        lifting = self.mode in _GUIDED and (self.guided_sub == "takeoff"
                                            or (self.guided_sub == "angle" and self._angle_value > 0))
        if not landed or lifting or delay <= 0:
            self._landed_us = 0
            return
        self._landed_us += self.veh.dt_us
        if self._landed_us >= delay * 1_000_000:
            self.set_armed(False, "auto disarm")
