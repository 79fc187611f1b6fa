"""What the daemon must know of each autopilot's modes (from HEARTBEAT) and how to request them.

PX4 (`src/modules/commander/px4_custom_mode.h`): custom_mode = main_mode << 16 | sub_mode << 24;
mode change by MAV_CMD_DO_SET_MODE (176) with param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1),
param2 = main mode, param3 = sub mode. ArduCopter (`ArduCopter/mode.h`): custom_mode = mode
number, DO_SET_MODE param2 = that number. Armed = base_mode & MAV_MODE_FLAG_SAFETY_ARMED (128).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

AutopilotKind = Literal["px4", "ardupilot"]

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

#: PX4 (main, sub) → name, as MAVSDK and QGroundControl name them.
PX4_MODES: dict[tuple[int, int], str] = {
    (1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (5, 0): "ACRO", (6, 0): "OFFBOARD",
    (7, 0): "STABILIZED", (8, 0): "RATTITUDE", (4, 1): "AUTO.READY", (4, 2): "AUTO.TAKEOFF",
    (4, 3): "AUTO.LOITER", (4, 4): "AUTO.MISSION", (4, 5): "AUTO.RTL", (4, 6): "AUTO.LAND",
    (4, 7): "AUTO.RTGS", (4, 8): "AUTO.FOLLOW_TARGET", (4, 9): "AUTO.PRECLAND",
}
PX4_BY_NAME = {v: k for k, v in PX4_MODES.items()}

ARDUCOPTER_MODES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE",
    18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW",
    24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
}
ARDUCOPTER_BY_NAME = {v: k for k, v in ARDUCOPTER_MODES.items()}


def kind_from_heartbeat(autopilot_field: int) -> AutopilotKind | None:
    if autopilot_field == MAV_AUTOPILOT_PX4:
        return "px4"
    if autopilot_field == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return "ardupilot"
    return None


def mode_name(kind: AutopilotKind, custom_mode: int) -> str:
    """Readable mode name from a HEARTBEAT custom_mode (``UNKNOWN(<n>)`` if not known)."""
    if kind == "px4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return PX4_MODES.get((main, sub if main == 4 else 0), f"UNKNOWN({custom_mode})")
    return ARDUCOPTER_MODES.get(custom_mode, f"UNKNOWN({custom_mode})")


def set_mode_params(kind: AutopilotKind, name: str) -> tuple[float, float, float]:
    """(param1, param2, param3) of MAV_CMD_DO_SET_MODE for mode *name*."""
    if kind == "px4":
        if name not in PX4_BY_NAME:
            raise ValueError(f"unknown PX4 mode {name!r}; known: {', '.join(sorted(PX4_BY_NAME))}")
        main, sub = PX4_BY_NAME[name]
        return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)
    if name not in ARDUCOPTER_BY_NAME:
        raise ValueError(f"unknown ArduCopter mode {name!r}; known: {', '.join(sorted(ARDUCOPTER_BY_NAME))}")
    return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(ARDUCOPTER_BY_NAME[name]), 0.0


@dataclass(frozen=True, slots=True)
class ModeSet:
    """The modes the daemon uses on one autopilot."""

    offboard: str
    hold: str
    land: str


MODES: dict[AutopilotKind, ModeSet] = {
    "px4": ModeSet(offboard="OFFBOARD", hold="AUTO.LOITER", land="AUTO.LAND"),
    "ardupilot": ModeSet(offboard="GUIDED", hold="LOITER", land="LAND"),
}
