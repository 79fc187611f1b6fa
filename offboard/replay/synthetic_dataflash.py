"""A synthetic ArduCopter DataFlash log with known content, for the tests and the replay benchmark.

:func:`write_synthetic_dataflash` writes a binary ``.bin`` (or, with ``text=True``, the same records
as a text ``.log``) the way ArduCopter 4.7 lays them out: FMT before the first message of a type,
UNIT / MULT / FMTU with the real units, then a GUIDED flight of two EKF3 cores with a gap in the
logging, a switch to LAND (ArduPilot's position-controller target PSCN/PSCE/PSCD logged from then
on), a learned MOT_THST_HOVER, the disarm, and SITL truth (SIM, SIM2) with a known error. The
formats are ArduCopter 4.7's (read from a real log); the bytes are written here with ``struct``,
but only pymavlink's DFReader ever reads them. The vehicle moves as :func:`synthetic._truth`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.DFReader import FORMAT_TO_STRUCT

from offboard import frames
from offboard.replay.synthetic import _truth

#: name → (type id, format, columns, unit ids, multiplier ids): ArduCopter 4.7's (a real log's FMT / FMTU).
FORMATS: dict[str, tuple[int, str, str, str | None, str | None]] = {
    "FMT": (128, "BBnNZ", "Type,Length,Name,Format,Columns", None, None),
    "UNIT": (117, "QbZ", "TimeUS,Id,Label", None, None),
    "MULT": (118, "Qbd", "TimeUS,Id,Mult", None, None),
    "FMTU": (116, "QBNN", "TimeUS,FmtType,UnitIds,MultIds", None, None),
    "PARM": (32, "QNff", "TimeUS,Name,Value,Default", None, None),
    "MODE": (120, "QMBB", "TimeUS,Mode,ModeNum,Rsn", None, None),
    "ARM": (186, "QBIBB", "TimeUS,ArmState,ArmChecks,Forced,Method", None, None),
    "EV": (181, "QB", "TimeUS,Id", None, None),
    "MSG": (59, "QZ", "TimeUS,Message", None, None),
    "VER": (206, "QBHBBBBIZHBBII", "TimeUS,BT,BST,Maj,Min,Pat,FWT,GH,FWS,APJ,BU,FV,IMI,ICI", None, None),
    "ORGN": (73, "QBLLe", "TimeUS,Type,Lat,Lng,Alt", "s#DUm", "F-GGB"),
    "XKF1": (44, "QBccCfffffffccce", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
             "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB"),
    "XKQ": (52, "QBffff", "TimeUS,C,Q1,Q2,Q3,Q4", "s#????", "F-????"),
    "XKF4": (47, "QBcccccfffHBIHb", "TimeUS,C,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI",
             "s#------mm-----", "F-BBBBB-??-----"),
    # EKF2's (AP_NavEKF2/LogStructure.h): the same fields under other names and ids.
    "NKF1": (144, "QBccCfffffffccce", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
             "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB"),
    "NKQ": (152, "QBffff", "TimeUS,C,Q1,Q2,Q3,Q4", "s#????", "F-????"),
    "NKF4": (147, "QBcccccfffHBIHb", "TimeUS,C,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI",
             "s#------mm-----", "F-BBBBB-??-----"),
    "RATE": (75, "Qfffffffffffff", "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut,AOutSlew",
             "skk-kk-kk-oo--", "F?????????BB--"),
    "ATT": (72, "QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF", "sddddhh-", "F000000-"),
    "GUIA": (11, "QBffffffff", "TimeUS,Type,Roll,Pitch,Yaw,RollRt,PitchRt,YawRt,Thrust,ClimbRt",
             "s-dddkkk-n", "F-000000-0"),
    **{f"PSC{a}": (188 + i, "Qfffffffff", f"TimeUS,DP{a},TP{a},P{a},DV{a},TV{a},V{a},DA{a},TA{a},A{a}",
                   "smmmnnnooo", "F000000000") for i, a in enumerate("NED")},
    "SIM": (77, "QccCfLLffff", "TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4", "sddhmDU----", "FBBB0GG0000"),
    "SIM2": (251, "QdddfffffI", "TimeUS,PN,PE,PD,VN,VE,VD,As,ASpdU,UFC", "s?????????", "F?????????"),
    "RCOU": (62, "QHHHHHHHHHHHHHH", "TimeUS," + ",".join(f"C{k}" for k in range(1, 15)), None, None),
}
UNITS = {"-": "", "?": "UNKNOWN", "#": "instance", "s": "s", "d": "deg", "h": "degheading", "k": "deg/s",
         "m": "m", "n": "m/s", "o": "m/s/s", "D": "deglatitude", "U": "deglongitude"}
MULTS = {"-": 0.0, "?": 1.0, "0": 1.0, "B": 0.01, "F": 1e-6, "G": 1e-7}
#: The parameters written at the start (ArduCopter SITL's values) and MOT_THST_HOVER as learned later.
PARAMS = {"MOT_THST_HOVER": 0.39, "MOT_HOVER_LEARN": 2.0, "MOT_THST_EXPO": 0.65, "MOT_SPIN_MIN": 0.15,
          "MOT_SPIN_MAX": 0.95, "ATC_RATE_R_MAX": 0.0, "ATC_RATE_P_MAX": 0.0, "ATC_RATE_Y_MAX": 0.0,
          "ATC_ACCEL_R_MAX": 110000.0, "ATC_ACCEL_P_MAX": 110000.0, "ATC_ACCEL_Y_MAX": 27000.0,
          "GUID_OPTIONS": 8.0, "GUID_TIMEOUT": 3.0, "LOG_BITMASK": 180222.0, "SIM_SPEEDUP": 1.0}
ORIGIN = (-35.363261, 149.1652299, 584.09)  # ArduPilot SITL's default location (lat, lon deg, alt m)
GUIDED, LAND = 4, 9
MODE_REASON_GCS = 2
ARM_METHOD_LANDED = 13


class DataflashWriter:
    """Records in DataFlash framing (binary: header A3 95 + type, struct-packed with the format's
    multipliers; text: ``NAME, v1, v2, ...`` lines in physical units, as mavlogdump writes them)."""

    def __init__(self, text: bool = False, units: bool = True, mult_ids: dict[str, str] | None = None) -> None:
        self.text, self.units = text, units
        self.mult_ids = mult_ids or {}
        self.parts: list[bytes] = []
        self.size = 0  # bytes written so far
        self._emitted: set[str] = set()
        self.counts: dict[str, int] = {}
        self._raw("FMT", (128, 89, "FMT", "BBnNZ", FORMATS["FMT"][2]))
        if units:
            for uid, label in UNITS.items():
                if label or not text:  # an empty last field does not survive a text line
                    self.write("UNIT", 0, ord(uid), label)
            for mid, mult in MULTS.items():
                self.write("MULT", 0, ord(mid), mult)

    def _raw(self, name: str, values: tuple[Any, ...]) -> None:
        tid, fmt, _, _, _ = FORMATS[name]
        if self.text:
            self._add((", ".join([name, *(_text(v) for v in values)]) + "\n").encode())
            return
        packed = []
        for ch, v in zip(fmt, values):
            s, mult, _ = FORMAT_TO_STRUCT[ch]
            if mult is not None:
                v = round(v / mult)
            elif s.endswith("s"):
                v = str(v).encode()
            packed.append(v)
        self._add(struct.pack("<BBB", 0xA3, 0x95, tid)
                  + struct.pack("<" + "".join(FORMAT_TO_STRUCT[c][0] for c in fmt), *packed))

    def _add(self, record: bytes) -> None:
        self.parts.append(record)
        self.size += len(record)

    def write(self, name: str, *values: Any) -> None:
        """One message; its FMT (and FMTU) go first, before its first message, as ArduPilot does."""
        if name not in self._emitted:
            self._emitted.add(name)
            tid, fmt, cols, uids, mids = FORMATS[name]
            if name != "FMT":
                self._raw("FMT", (tid, struct.calcsize("<" + "".join(FORMAT_TO_STRUCT[c][0] for c in fmt)) + 3,
                                  name, fmt, cols))
            if self.units and uids is not None:
                self.write("FMTU", 0, tid, uids, self.mult_ids.get(name, mids))
        self._raw(name, values)
        self.counts[name] = self.counts.get(name, 0) + 1

    def data(self) -> bytes:
        return b"".join(self.parts)


def _text(v: Any) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)


@dataclass
class DataflashCounts:
    """What :func:`write_synthetic_dataflash` wrote."""

    t0_s: float = 0.0
    estimates: int = 0  # XKF1 of core 0 (the primary)
    guia: int = 0
    rate: int = 0
    #: (TimeUS, mode name) of each MODE, (TimeUS, armed) of each ARM.
    modes: list[tuple[int, str]] = field(default_factory=list)
    arming: list[tuple[int, bool]] = field(default_factory=list)
    gaps: int = 0
    duration_s: float = 0.0
    #: estimate − truth that the SIM / SIM2 records were written with (NED m, NED m/s, roll deg).
    pos_err_ned_m: tuple[float, float, float] = (0.004, -0.003, 0.002)
    vel_err_ned_m_s: tuple[float, float, float] = (0.01, 0.0, -0.02)
    roll_err_deg: float = 0.2
    home_to_origin_ned_m: tuple[float, float, float] = (0.5, -0.25, 0.1)
    psc_target_ned_m: tuple[float, float, float] = (1.0, 2.0, -0.5)
    psc_target_vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.5)
    land_s: float = 6.0
    disarm_s: float = 10.0
    times_us: list[int] = field(default_factory=list)
    #: Where each core-0 XKF1 record ends in the file (bytes): what a cut copy still holds.
    estimate_end_bytes: list[int] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)


def write_synthetic_dataflash(path: str | Path, *, text: bool = False, units: bool = True, rate_hz: float = 20.0,
                              duration_s: float = 12.0, t0_s: float = 30.0, gap: tuple[float, float] = (3.0, 4.2),
                              reboot: bool = False, psc_in_cm: bool = False,
                              quaternion: bool = True, ekf2: bool = False) -> DataflashCounts:
    """Write the synthetic log (module docstring); return what it holds. Vehicle time is ``t0_s`` + t.
    With *reboot*, a second boot follows in the same file (TimeUS from 5 s again, 2 s of estimates);
    with *psc_in_cm*, PSCN/E/D are logged in cm (units ``cm``, as older ArduCopters did); without
    *quaternion*, no XKQ (the attitude then comes from XKF1's Euler angles, 0.01° steps); with *ekf2*,
    EKF2's NKF1 / NKQ / NKF4 instead of EKF3's XKF1 / XKQ / XKF4."""
    # Logged in cm: the same unit ids with the multiplier 'B' (0.01), which DFReader turns into cm, cm/s.
    w = DataflashWriter(text=text, units=units,
                        mult_ids={f"PSC{a}": "FBBBBBBBBB" for a in "NED"} if psc_in_cm else None)
    c = DataflashCounts(t0_s=t0_s, duration_s=duration_s)
    us = lambda t: round((t0_s + t) * 1e6)  # noqa: E731
    t = 0.0
    w.write("MSG", us(t), "ArduCopter V4.7.0-dev (synthetic)")
    w.write("VER", us(t), 3, 65535, 4, 7, 0, 0, 0, "ArduCopter V4.7.0-dev (synthetic)", 0, 2, 2, 0, 0)
    w.write("MSG", us(t), "Frame: QUAD/X")
    for name, value in PARAMS.items():
        w.write("PARM", us(t), name, value, value)
    w.write("ORGN", us(t), 0, *ORIGIN)
    w.write("ORGN", us(t), 1, *ORIGIN)
    for _ in range(2):  # ArduPilot logs the mode again when a log starts
        w.write("MODE", us(t), GUIDED, GUIDED, MODE_REASON_GCS)
        c.modes.append((us(t), "GUIDED"))
    dt = 1.0 / rate_hz
    n = round(duration_s * rate_hz)
    lat0, lon0, alt0 = ORIGIN
    c.extra["ekf"] = "NKF" if ekf2 else "XKF"
    for k in range(n):
        t = k * dt
        if gap[0] <= t < gap[1]:
            continue
        if k and gap[0] <= t - dt < gap[1]:
            c.gaps += 1
        _log_tick(w, c, us(t), t, psc_in_cm, quaternion, (lat0, lon0, alt0))
        if t < c.land_s:  # the offboard controller's SET_ATTITUDE_TARGET, as GUIDED logged it: twice a tick
            for j in range(2):
                w.write("GUIA", us(t + j * dt / 2) + 300, 6, 0.0, 0.0, 0.0, 2.0, -1.5, 0.5, 0.45, 0.0)
                c.guia += 1
        if abs(t - 5.0) < dt / 2:
            w.write("PARM", us(t), "MOT_THST_HOVER", 0.35, 0.39)
        if abs(t - c.land_s) < dt / 2:
            w.write("MODE", us(t) + 500, LAND, LAND, MODE_REASON_GCS)
            c.modes.append((us(t) + 500, "LAND"))
            w.write("EV", us(t) + 500, 28)
        if abs(t - c.disarm_s) < dt / 2:
            w.write("ARM", us(t) + 500, 0, 0, 0, ARM_METHOD_LANDED)
            c.arming.append((us(t) + 500, False))
            w.write("EV", us(t) + 500, 11)
            w.write("MSG", us(t) + 500, "Disarming motors")
    if reboot:
        for k in range(int(2.0 * rate_hz)):
            t = k * dt
            _log_tick(w, c, round((5.0 + t) * 1e6), t, psc_in_cm, quaternion, (lat0, lon0, alt0))
        c.extra["reboot_estimates"] = int(2.0 * rate_hz)
    Path(path).write_bytes(w.data())
    c.extra["records"] = dict(w.counts)
    return c


def _log_tick(w: DataflashWriter, c: DataflashCounts, t_us: int, t: float, psc_in_cm: bool, quaternion: bool,
              origin: tuple[float, float, float]) -> None:
    """One 'logging loop' at TimeUS *t_us*: both EKF cores, ATT, RATE, RCOU, PSC* (in LAND), SIM, SIM2."""
    pos, vel, eul, rates = _truth(t)
    ekf = c.extra.get("ekf", "XKF")
    deg = [math.degrees(a) for a in eul]
    yaw360 = deg[2] % 360.0
    q = frames.quat_from_euler(*eul)
    for core, shift in ((0, 0.0), (1, 100.0)):  # core 1 is 100 m off: using it would show
        w.write(f"{ekf}4", t_us, core, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0)
        w.write(f"{ekf}1", t_us, core, deg[0], deg[1], yaw360, *vel, vel[2], pos[0] + shift, pos[1], pos[2],
                0.0, 0.0, 0.0, origin[2])
        if core == 0:
            c.estimate_end_bytes.append(w.size)
        if quaternion:
            w.write(f"{ekf[0]}KQ", t_us, core, *q)
    c.estimates += 1
    c.times_us.append(t_us)
    w.write("ATT", t_us, deg[0] + 1.0, deg[0], deg[1] - 1.0, deg[1], yaw360, yaw360, 3)
    rd = [math.degrees(r) for r in rates]
    w.write("RATE", t_us, rd[0] + 5.0, rd[0], 0.0, rd[1], rd[1], 0.0, rd[2], rd[2], 0.0, 0.0, 0.0, 0.4, 0.0)
    c.rate += 1
    w.write("RCOU", t_us, *(1500 + 10 * j for j in range(4)), *([0] * 10))
    if c.land_s <= t < c.disarm_s:
        scale = 100.0 if psc_in_cm else 1.0
        for a, tp, tv in zip("NED", c.psc_target_ned_m, c.psc_target_vel_ned_m_s):
            w.write(f"PSC{a}", t_us, tp * scale, tp * scale, 0.0, tv * scale, tv * scale, 0.0, 0.0, 0.0, 0.0)
    true_pos = tuple(p - e for p, e in zip(pos, c.pos_err_ned_m))
    true_vel = tuple(v - e for v, e in zip(vel, c.vel_err_ned_m_s))
    h = c.home_to_origin_ned_m
    lat = origin[0] + true_pos[0] / frames.M_PER_DEG
    lon = origin[1] + true_pos[1] / (frames.M_PER_DEG * math.cos(math.radians(0.5 * (lat + origin[0]))))
    tq = frames.quat_from_euler(eul[0] - math.radians(c.roll_err_deg), eul[1], eul[2])
    w.write("SIM", t_us, deg[0] - c.roll_err_deg, deg[1], yaw360, origin[2] - true_pos[2], lat, lon, *tq)
    for j in range(2):  # SIM2 is logged every loop of SITL: twice a tick here, one at the tick's time
        w.write("SIM2", t_us + j * 1250, *(p - o for p, o in zip(true_pos, h)), *true_vel, 0.0, 1.0, 0)
