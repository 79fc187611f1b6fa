"""JSON Schemas (Draft 2020-12) of every channel this project writes to MCAP.

Foxglove derives its plottable datatypes from these schemas, and its parser accepts only a single
``type`` per property (``number``, ``integer``, ``boolean``, ``string``, ``object``, ``array``) —
no ``["number", "null"]`` and no ``null``. Hence the rule for values JSON cannot carry:

* **a non-finite float (NaN, ±inf) is omitted from the message**, never written as ``null`` or as a
  sentinel. Float properties are therefore never ``required``; strings, booleans, integers and the
  nested vector objects are. A plot of the field shows a gap where the value was not finite.

Vectors are objects with named components so that Foxglove paths read naturally
(``/vehicle/state.pos_enu_m.z``): world vectors ``{x, y, z}`` (ENU, z up), Euler triples
``{roll, pitch, yaw}`` (ZYX of FLU in ENU), body rates ``{p, q, r}`` (the frame is in the field
name: ``_flu_`` or ``_frd_``), per-channel signals ``{x, y, z, roll, pitch, yaw}`` (the law's channel
order). Units are in the field names.

Every schema has ``additionalProperties: false`` (ignored by Foxglove, enforced by the tests), so a
message can never carry a field its schema does not describe.
"""

from __future__ import annotations

import json
from typing import Any

DRAFT = "https://json-schema.org/draft/2020-12/schema"

NUM: dict[str, Any] = {"type": "number"}
INT: dict[str, Any] = {"type": "integer"}
BOOL: dict[str, Any] = {"type": "boolean"}
STR: dict[str, Any] = {"type": "string"}

XYZ = ("x", "y", "z")
EULER = ("roll", "pitch", "yaw")
PQR = ("p", "q", "r")
CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")


def obj(properties: dict[str, Any], required: tuple[str, ...] | list[str] = (), description: str = "",
        title: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object"}
    if title:
        out["title"] = title
    if description:
        out["description"] = description
    out["properties"] = properties
    out["required"] = list(required)
    out["additionalProperties"] = False
    return out


def numbers(keys: tuple[str, ...], description: str = "") -> dict[str, Any]:
    """An object of optional numbers (a vector; a non-finite component is omitted)."""
    return obj({k: NUM for k in keys}, (), description)


def root(name: str, properties: dict[str, Any], required: tuple[str, ...] | list[str] = (),
         description: str = "") -> dict[str, Any]:
    s = obj(properties, required, description, title=name)
    return {"$schema": DRAFT, **s}


# -- our channels -------------------------------------------------------------------------------
MAVLINK_IN = root("offboard.MavlinkChunk", {
    "t_rx_s": NUM,
    "datagram": BOOL,
    "len": INT,
    "data": {"type": "string", "contentEncoding": "base64"},
    "ignored": {"type": "string", "description": "why the receiver did not decode it (\"other address\": "
                "a datagram from another UDP address than the vehicle's)"},
    "t_mono_s": {"type": "number", "description": "wall-clock receive time, time.monotonic() s (a real link)"},
}, ("datagram", "len", "data"), "One received chunk (UDP datagram or stream piece), raw bytes as received.")

MAVLINK_OUT = root("offboard.MavlinkFrame", {
    "t_s": NUM,
    "len": INT,
    "data": {"type": "string", "contentEncoding": "base64"},
}, ("len", "data"), "One sent MAVLink frame, raw bytes.")

VEHICLE_STATE = root("offboard.VehicleState", {
    "t_s": NUM,
    "pos_enu_m": numbers(XYZ, "position, ENU, m"),
    "vel_enu_m_s": numbers(XYZ, "velocity, ENU, m/s"),
    "euler_rad": numbers(EULER, "ZYX Euler angles of FLU in ENU, rad"),
    "euler_rate_rad_s": numbers(EULER, "Euler-angle rates, rad/s"),
    "rotor_gyro_rad_s": NUM,
}, ("pos_enu_m", "vel_enu_m_s", "euler_rad", "euler_rate_rad_s"),
    "Vehicle state as the law sees it (ENU world, FLU body).")

REFERENCE = obj({
    "pos_enu_m": numbers(XYZ),
    "vel_enu_m_s": numbers(XYZ),
    "acc_enu_m_s2": numbers(XYZ),
    "yaw_rad": NUM,
    "yaw_rate_rad_s": NUM,
    "yaw_acc_rad_s2": NUM,
}, ("pos_enu_m", "vel_enu_m_s", "acc_enu_m_s2"), "Reference handed to controller.step (ENU)")

CONTROL_SIGNALS = root("offboard.ControlSignals", {
    "t_s": NUM,
    "thrust_n": NUM,
    "thrust_norm": NUM,
    "body_rates_flu_rad_s": numbers(PQR, "rate setpoint, FLU, rad/s"),
    "u_attitude": numbers(("u2", "u3", "u4"), "torque-mode inputs u2, u3 (N), u4 (N·m); absent in rate mode"),
    "ref": numbers(CHANNELS, "per-channel r after prefilter / command filter"),
    "ref_rate": numbers(CHANNELS),
    "ref_acc": numbers(CHANNELS),
    "e1": numbers(CHANNELS, "e1 = x - r"),
    "e2": numbers(CHANNELS, "e2 = xdot - alpha"),
    "s": numbers(CHANNELS, "sliding surface"),
    "delta_hat": numbers(CHANNELS, "adaptive bound"),
    "d_hat": numbers(CHANNELS, "observer estimate, m/s^2 or rad/s^2"),
    "euler_desired_rad": numbers(EULER, "desired roll/pitch (eq. 2) and yaw reference"),
    "u_xy_cmd": numbers(("x", "y")),
    "u_xy_applied": numbers(("x", "y")),
    "thrust_demand_n": NUM,
    "thrust_saturated": BOOL,
    "tilt_saturated": BOOL,
    "attitude_saturated": BOOL,
    "drag_1_s": {**NUM, "description": "horizontal drag coefficient D of the model f = -D v, 1/s (rate mode)"},
    "reference": REFERENCE,
}, ("body_rates_flu_rad_s", "ref", "ref_rate", "ref_acc", "e1", "e2", "s", "delta_hat", "d_hat",
    "euler_desired_rad", "u_xy_cmd", "u_xy_applied", "thrust_saturated", "tilt_saturated",
    "attitude_saturated", "reference"), "One controller step: output, internal signals and its reference.")

SETPOINT = root("offboard.RateSetpoint", {
    "t_s": NUM,
    "time_boot_ms": INT,
    "thrust_norm": NUM,
    "body_rates_frd_rad_s": numbers(PQR, "body rates, FRD, rad/s (as sent in SET_ATTITUDE_TARGET)"),
}, ("body_rates_frd_rad_s",), "A collective-thrust + body-rate setpoint.")

REFERENCE_STEP = root("offboard.ReferenceStep", {
    "t_s": NUM,
    "reference": REFERENCE,
}, ("reference",), "One step of an output stage without a law of this project (the autopilot's own position "
    "control): the reference it was given (ENU).")

POSITION_TARGET = root("offboard.PositionTarget", {
    "t_s": NUM,
    "time_boot_ms": INT,
    "coordinate_frame": {"type": "integer", "description": "MAV_FRAME (1: MAV_FRAME_LOCAL_NED)"},
    "type_mask": {"type": "integer", "description": "POSITION_TARGET_TYPEMASK: a set bit ignores the field"},
    "pos_ned_m": numbers(XYZ, "position, NED, m (as sent)"),
    "vel_ned_m_s": numbers(XYZ, "velocity, NED, m/s"),
    "acc_ned_m_s2": numbers(XYZ, "acceleration feed-forward, NED, m/s^2"),
    "yaw_ned_rad": {"type": "number", "description": "heading from north, clockwise, rad"},
    "yaw_rate_ned_rad_s": NUM,
}, ("coordinate_frame", "type_mask", "pos_ned_m", "vel_ned_m_s", "acc_ned_m_s2"),
    "A SET_POSITION_TARGET_LOCAL_NED as sent (the autopilot's own position control).")

EVENT = root("offboard.Event", {
    "t_s": NUM,
    "kind": STR,
    "text": STR,
}, ("kind", "text"), "Mode, arming, failsafe, law-stop and other events.")

TICK = root("offboard.DaemonTick", {
    "t_s": NUM,
    "state_time_s": NUM,
    "phase": STR,
    "reset": BOOL,
    "step": BOOL,
    "target_system": INT,
    "trigger": {"type": "string", "description": "what started the tick on a real link: \"telemetry\" (a "
                "complete new sample) or \"timer\" (the watchdog)"},
    "t_mono_s": {"type": "number", "description": "wall-clock time of the tick, time.monotonic() s (a real link)"},
}, ("phase", "reset"), "One control-loop tick of the daemon (the replay contract, see offboard.replay.mcap_replay).")

# -- Foxglove well-known schemas (https://docs.foxglove.dev, schemas/jsonschema) ---------------------
_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
    "required": ["sec", "nsec"], "additionalProperties": False}
_VECTOR3 = {"title": "foxglove.Vector3", "type": "object", "properties": {k: NUM for k in XYZ},
            "required": list(XYZ), "additionalProperties": False}
_QUATERNION = {"title": "foxglove.Quaternion", "type": "object", "properties": {k: NUM for k in ("x", "y", "z", "w")},
               "required": ["x", "y", "z", "w"], "additionalProperties": False}

POSE_IN_FRAME = {
    "$schema": DRAFT, "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": STR,
        "pose": {"title": "foxglove.Pose", "type": "object",
                 "properties": {"position": _VECTOR3, "orientation": _QUATERNION},
                 "required": ["position", "orientation"], "additionalProperties": False},
    },
    "required": ["timestamp", "frame_id", "pose"], "additionalProperties": False,
}

FRAME_TRANSFORM = {
    "$schema": DRAFT, "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": STR,
        "child_frame_id": STR,
        "translation": _VECTOR3,
        "rotation": _QUATERNION,
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
    "additionalProperties": False,
}


def series_schema(topic: str, keys: tuple[str, ...]) -> dict[str, Any]:
    """A flat object of optional numbers (``t_s`` plus *keys*), for :meth:`Recorder.series`."""
    name = "offboard.Series" + "".join(p.capitalize() for p in topic.replace("-", "_").split("/") if p)
    return root(name, {"t_s": NUM, **{k: NUM for k in keys}}, (), f"Numeric time series {topic}")


#: topic → (schema name, schema). Topics other writers may add: ``series_schema``.
CHANNELS_BY_TOPIC: dict[str, dict[str, Any]] = {
    "/mavlink/in": MAVLINK_IN,
    "/mavlink/out": MAVLINK_OUT,
    "/vehicle/state": VEHICLE_STATE,
    "/vehicle/pose": POSE_IN_FRAME,
    "/tf": FRAME_TRANSFORM,
    "/control/signals": CONTROL_SIGNALS,
    "/setpoint": SETPOINT,
    "/control/reference": REFERENCE_STEP,
    "/position_target": POSITION_TARGET,
    "/events": EVENT,
    "/daemon/tick": TICK,
}


def encoded(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, separators=(",", ":")).encode()
