"""Telemetry of the mock vehicle: per-link stream schedules and the state → MAVLink message builders.

**Schedule** (:class:`StreamTable`): each stream has an interval in simulated microseconds and is
emitted at exact multiples of it (t = k·interval, at the first physics step at or after that time
when the interval is not a multiple of the step). ``SET_MESSAGE_INTERVAL`` changes one link's table
only (PX4 ``mavlink_main.cpp`` / ArduPilot ``GCS_Common.cpp``: the interval applies to the link the
command came on).

**Builders**: pure functions of the physics state and simulated time. Timestamps: ``time_boot_ms``
and ``time_usec`` are simulated time since boot (PX4 stamps HIGHRES_IMU / ODOMETRY with its boot
clock too); SYSTEM_TIME.time_unix_usec is a fixed epoch + simulated time. Positions are relative to
home (the EKF origin); GLOBAL_POSITION_INT uses a flat-earth offset from the home coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from offboard.frames import euler_from_quat, rotate
from offboard.mavlink.dialect import mavlink
from sitl_mock import extra_messages
from sitl_mock.config import BatteryConfig, HomeConfig, StreamRates
from sitl_mock.multirotor import Multirotor

Vec3 = tuple[float, float, float]

#: Message ids of every stream a personality may carry, by the names used in config/mock/*.yaml.
STREAM_IDS: dict[str, int] = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}", extra_messages.ID_BY_NAME.get(name))
                              for name in StreamRates.__slots__}  # type: ignore[attr-defined]
STREAM_NAMES: dict[int, str] = {v: k for k, v in STREAM_IDS.items()}

EARTH_RADIUS_M = 6378137.0  #: WGS-84 equatorial radius (flat-earth offsets around home)
#: Earth magnetic field at home, NED gauss (Zurich-like inclination; HIGHRES_IMU only).
MAG_NED_GAUSS: Vec3 = (0.21, 0.01, 0.43)
_NAN_COV = (math.nan,) + (0.0,) * 20  # MAVLink: covariance[0] = NaN means "unknown"
_ZERO4 = (0.0, 0.0, 0.0, 0.0)

# SYS_STATUS sensor bits (MAV_SYS_STATUS_SENSOR).
SENSORS_PRESENT = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                   | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY)
SENSOR_GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
#: MAVSDK's health.is_armable reads this health bit (telemetry_impl.cpp).
SENSOR_PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


class StreamTable:
    """One link's telemetry schedule: message id → interval (µs, simulated time)."""

    __slots__ = ("_default_us", "_interval_us", "_next_us", "next_due_us")

    def __init__(self, rates: StreamRates) -> None:
        #: None: the personality does not send this message at all.
        self._default_us: dict[int, int | None] = {}
        for name, hz in rates.items():
            self._default_us[STREAM_IDS[name]] = None if hz is None else hz_to_us(hz)
        self._interval_us: dict[int, int] = {k: v for k, v in self._default_us.items() if v}
        self._next_us: dict[int, int] = dict.fromkeys(self._interval_us, 0)
        self.next_due_us = 0

    def known(self, msg_id: int) -> bool:
        return self._default_us.get(msg_id, None) is not None

    def default_us(self, msg_id: int) -> int:
        return self._default_us.get(msg_id) or 0

    def interval_us(self, msg_id: int) -> int:
        """Current interval, µs (0: off)."""
        return self._interval_us.get(msg_id, 0)

    def set_interval(self, msg_id: int, interval_us: int, now_us: int) -> None:
        """Emit *msg_id* every *interval_us* (0: stop), first at the next multiple after *now_us*."""
        if interval_us <= 0:
            self._interval_us.pop(msg_id, None)
            self._next_us.pop(msg_id, None)
        else:
            self._interval_us[msg_id] = interval_us
            self._next_us[msg_id] = (now_us // interval_us + 1) * interval_us
        self._update_next()

    def _update_next(self) -> None:
        self.next_due_us = min(self._next_us.values(), default=1 << 62)

    def due(self, now_us: int) -> list[int]:
        """Ids due at *now_us* (in the configured order), advancing their schedule."""
        if now_us < self.next_due_us:
            return []
        nxt = self._next_us
        out = [msg_id for msg_id, t in nxt.items() if t <= now_us]
        interval = self._interval_us
        for msg_id in out:
            iv = interval[msg_id]
            nxt[msg_id] = (now_us // iv + 1) * iv
        self.next_due_us = min(nxt.values(), default=1 << 62)  # _update_next(), inline
        return out


def hz_to_us(hz: float) -> int:
    return 0 if hz <= 0 else max(1, round(1e6 / hz))


# ------------------------------------------------------------------------------------- builders
# The streams sent every few physics steps come in two parts: ``*_args`` gives the arguments of
# pymavlink's ``*_encode`` (what a link's packer turns straight into a frame, see
# :data:`FAST_STREAMS`), and the builder of the same name wraps them in a message object for the
# rare callers that want one (REQUEST_MESSAGE).
Args = tuple[Any, ...]


def attitude_args(t_us: int, phys: Multirotor) -> Args:
    roll, pitch, yaw = euler_from_quat(phys.q_ned_frd)
    p, q, r = phys.omega_frd_rad_s
    return t_us // 1000, roll, pitch, yaw, p, q, r


def attitude(mav: mavlink.MAVLink, t_us: int, phys: Multirotor) -> mavlink.MAVLink_message:
    return mav.attitude_encode(*attitude_args(t_us, phys))


def attitude_quaternion_args(t_us: int, phys: Multirotor) -> Args:
    w, x, y, z = phys.q_ned_frd
    p, q, r = phys.omega_frd_rad_s
    return t_us // 1000, w, x, y, z, p, q, r, _ZERO4


def attitude_quaternion(mav: mavlink.MAVLink, t_us: int, phys: Multirotor) -> mavlink.MAVLink_message:
    *args, offset_q = attitude_quaternion_args(t_us, phys)
    return mav.attitude_quaternion_encode(*args, list(offset_q))


def local_position_ned_args(t_us: int, phys: Multirotor) -> Args:
    x, y, z = phys.pos_ned_m
    vx, vy, vz = phys.vel_ned_m_s
    return t_us // 1000, x, y, z, vx, vy, vz


def local_position_ned(mav: mavlink.MAVLink, t_us: int, phys: Multirotor) -> mavlink.MAVLink_message:
    return mav.local_position_ned_encode(*local_position_ned_args(t_us, phys))


def odometry_args(t_us: int, phys: Multirotor) -> Args:
    """PX4 ``ODOMETRY.hpp``: pose in LOCAL_NED, velocity in the child frame BODY_FRD."""
    q = phys.q_ned_frd
    x, y, z = phys.pos_ned_m
    w, qx, qy, qz = q
    vb = rotate((w, -qx, -qy, -qz), phys.vel_ned_m_s)  # NED → FRD
    p, qr, r = phys.omega_frd_rad_s
    return (t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, x, y, z, q, vb[0], vb[1], vb[2],
            p, qr, r, _NAN_COV, _NAN_COV, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)


def odometry(mav: mavlink.MAVLink, t_us: int, phys: Multirotor) -> mavlink.MAVLink_message:
    a = odometry_args(t_us, phys)
    return mav.odometry_encode(*a[:6], list(a[6]), *a[7:13], list(a[13]), list(a[14]), *a[15:])


def pressure_hpa(alt_amsl_m: float) -> float:
    """ISA standard-atmosphere pressure (troposphere), hPa."""
    return 1013.25 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


def highres_imu_args(t_us: int, phys: Multirotor, home: HomeConfig) -> Args:
    """Specific force (what an accelerometer reads, FRD) and body rates from the physics; no noise."""
    ax, ay, az = phys.specific_force_frd_m_s2
    p, q, r = phys.omega_frd_rad_s
    w, x, y, z = phys.q_ned_frd
    mx, my, mz = rotate((w, -x, -y, -z), MAG_NED_GAUSS)
    alt = home.alt_amsl_m - phys.pos_ned_m[2]
    return t_us, ax, ay, az, p, q, r, mx, my, mz, pressure_hpa(alt), 0.0, alt, 25.0, 0x1FFF, 0


def highres_imu(mav: mavlink.MAVLink, t_us: int, phys: Multirotor, home: HomeConfig) -> mavlink.MAVLink_message:
    return mav.highres_imu_encode(*highres_imu_args(t_us, phys, home))


def global_position_int_args(t_us: int, phys: Multirotor, home: HomeConfig) -> Args:
    lat, lon = offset_lat_lon(home, phys.pos_ned_m[0], phys.pos_ned_m[1])
    z = phys.pos_ned_m[2]
    vx, vy, vz = phys.vel_ned_m_s
    yaw = euler_from_quat(phys.q_ned_frd)[2]
    hdg = round(math.degrees(yaw) * 100.0) % 36000
    return (t_us // 1000, round(lat * 1e7), round(lon * 1e7), round((home.alt_amsl_m - z) * 1000.0),
            round(-z * 1000.0), _i16(vx * 100.0), _i16(vy * 100.0), _i16(vz * 100.0), hdg)


def global_position_int(mav: mavlink.MAVLink, t_us: int, phys: Multirotor, home: HomeConfig) -> mavlink.MAVLink_message:
    return mav.global_position_int_encode(*global_position_int_args(t_us, phys, home))


#: The streams a link packs straight from ``*_args`` (message id → pymavlink name): those sent tens
#: to hundreds of times per simulated second.
FAST_STREAMS: dict[int, str] = {
    mavlink.MAVLINK_MSG_ID_ATTITUDE: "attitude",
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: "attitude_quaternion",
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "local_position_ned",
    mavlink.MAVLINK_MSG_ID_ODOMETRY: "odometry",
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: "highres_imu",
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "global_position_int",
}


def offset_lat_lon(home: HomeConfig, north_m: float, east_m: float) -> tuple[float, float]:
    """Flat-earth position *north_m*, *east_m* from home → (lat, lon) deg."""
    lat = home.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = home.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(home.lat_deg))))
    return lat, lon


def _i16(v: float) -> int:
    return max(-32768, min(32767, round(v)))


def home_position(mav: mavlink.MAVLink, t_us: int, home: HomeConfig) -> mavlink.MAVLink_message:
    return mav.home_position_encode(round(home.lat_deg * 1e7), round(home.lon_deg * 1e7),
                                    round(home.alt_amsl_m * 1000.0), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                    0.0, 0.0, 0.0, t_us)


def battery_status(mav: mavlink.MAVLink, battery: BatteryConfig) -> mavlink.MAVLink_message:
    cells = [round(battery.cell_voltage_v * 1000.0)] * battery.cells + [65535] * (10 - battery.cells)
    return mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO,
                                     32767, cells, round(battery.current_a * 100.0), -1, -1,
                                     battery.remaining_pct, 0, mavlink.MAV_BATTERY_CHARGE_STATE_OK,
                                     [0, 0, 0, 0], 0, 0)


def sys_status(mav: mavlink.MAVLink, battery: BatteryConfig, health: int) -> mavlink.MAVLink_message:
    """SYS_STATUS with every simulated sensor present and enabled; *health* says which are healthy."""
    volts = battery.cells * battery.cell_voltage_v
    return mav.sys_status_encode(SENSORS_PRESENT, SENSORS_PRESENT, health, 100, round(volts * 1000.0),
                                 round(battery.current_a * 100.0), battery.remaining_pct, 0, 0, 0, 0, 0, 0,
                                 0, 0, 0)


def system_time_args(t_us: int, epoch_unix_us: int) -> Args:
    return epoch_unix_us + t_us, t_us // 1000


def system_time(mav: mavlink.MAVLink, t_us: int, epoch_unix_us: int) -> mavlink.MAVLink_message:
    return mav.system_time_encode(*system_time_args(t_us, epoch_unix_us))


def timesync_request(mav: mavlink.MAVLink, t_us: int) -> mavlink.MAVLink_message:
    """A TIMESYNC request (tc1 = 0, ts1 = own time in ns), as PX4's TIMESYNC stream sends."""
    return mav.timesync_encode(0, t_us * 1000)


def autopilot_version(mav: mavlink.MAVLink, autopilot: int, version: tuple[int, int, int],
                      system_id: int) -> mavlink.MAVLink_message:
    """AUTOPILOT_VERSION with the capability bits an offboard client checks (MAVLink 2, attitude and
    local position targets, COMMAND_INT, float params; PX4 also advertises bytewise param encoding)."""
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    else:
        caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    major, minor, patch = version
    sw = (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
    return mav.autopilot_version_encode(caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x4D4F434B00 + system_id,
                                        [0] * 18)


def attitude_target(mav: mavlink.MAVLink, t_us: int, rates_sp_frd: Vec3) -> mavlink.MAVLink_message:
    """The rate setpoint being flown; thrust 0 like PX4 on multicopters (PX4 issue #16465)."""
    return mav.attitude_target_encode(t_us // 1000, mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE,
                                      [1.0, 0.0, 0.0, 0.0], *rates_sp_frd, 0.0)


def position_target_local_ned(mav: mavlink.MAVLink, t_us: int, pos: Iterable[float | None],
                              vel: Vec3) -> mavlink.MAVLink_message:
    p = [math.nan if v is None else v for v in pos]
    mask = 0
    for i, v in enumerate(p):
        if math.isnan(v):
            mask |= 1 << i
    mask |= 0b111 << 6 | 1 << 10 | 1 << 11  # no acceleration, yaw or yaw-rate target reported
    return mav.position_target_local_ned_encode(t_us // 1000, mavlink.MAV_FRAME_LOCAL_NED, mask, *p, *vel,
                                                0.0, 0.0, 0.0, 0.0, 0.0)
