"""PX4 personality: modes, arming, commands, parameters and the offboard failsafe as PX4 applies them.

Sources (PX4-Autopilot): ``src/modules/commander/Commander.cpp`` (``handle_command``, arming,
auto-disarm), ``src/modules/commander/px4_custom_mode.h`` (custom_mode), ``src/modules/mavlink/
mavlink_receiver.cpp`` (target checks, SET_ATTITUDE_TARGET, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE),
``src/modules/mavlink/streams/HEARTBEAT.hpp`` (base_mode, system_status),
``HealthAndArmingChecks/checks/offboardCheck.cpp`` (offboard signal), and what a real PX4 SITL was
seen to do (``/work/shared/spec/autopilot-mavlink.md``, "Observed"), which wins where they differ:

* boots in Hold (AUTO.LOITER), disarmed; HEARTBEAT custom_mode / base_mode / system_status exactly as
  the observed table (Hold disarmed 50593792 / 0x1d / 3, Hold armed 0x9d / 4, OFFBOARD armed
  393216 / 0x81 / 4, POSCTL failsafe 196608 / 0xd1 / 5, Hold failsafe 0x9d / 5, AUTO.LAND 0x9d / 4);
* **mode switches while disarmed are accepted** whatever the mode needs (OFFBOARD without a stream
  too: heartbeat OFFBOARD, base_mode 0x01); arming then checks the mode's requirements (OFFBOARD: a
  live setpoint stream) and answers TEMPORARILY_REJECTED if they fail;
* armed, a switch needs the mode's requirements: OFFBOARD without a live stream is
  TEMPORARILY_REJECTED; manual modes (MANUAL, ALTCTL, POSCTL, STABILIZED, ACRO) need RC, which the
  mock never has, so they are rejected too (they are still entered as failsafe actions);
* a stream is live while the newest valid SET_ATTITUDE_TARGET / SET_POSITION_TARGET_LOCAL_NED is
  younger than COM_OF_LOSS_T (offboardCheck.cpp); setpoints are stored in any mode but flown only
  in OFFBOARD;
* offboard loss: COM_OF_LOSS_T after the last setpoint (simulated time) the COM_OBL_RC_ACT action
  runs at once (observed 1.02-1.10 s; the last setpoint is flown until then): 0 POSCTL (no RC:
  holds xy and sinks at ``px4.posctl_no_rc_descent_m_s``, observed 0.5 m/s), 1 ALTCTL / 2 STABILIZED
  (level, sinking at that rate, xy free), 3 AUTO.RTL, 4 AUTO.LAND, 5 AUTO.LOITER, 6 terminate and
  7 disarm (motors off). system_status is CRITICAL while the failsafe lasts; it ends on an accepted
  mode change or on disarm (the failsafe framework's "clear on mode change or disarm");
* auto-disarm (Commander ``_auto_disarm_landed``): landed for COM_DISARM_PRFLT after arming without
  having taken off, or for COM_DISARM_LAND after a landing;
* after a disarm the user intention returns to the last mode the user chose that does not prevent
  arming (``UserModeIntention``: ``_nav_state_after_disarming``, Hold at boot; AUTO.LAND, AUTO.RTL
  and AUTO.TAKEOFF are never stored): after NAV_LAND from OFFBOARD and "Disarmed by landing" the
  HEARTBEAT shows OFFBOARD (393216), base_mode 0x01 — and system_status 0 (UNINIT) until the next
  accepted mode change or arming (observed: ../shared/sitl/px4-sih-*.mcap, four flights);
* besides the dialect's messages, the link carries LINK_NODE_STATUS (8, 1 Hz), TIME_ESTIMATE_TO_TARGET
  (380, 0.5 Hz), EVENT (410, on events), CURRENT_EVENT_SEQUENCE (411, every 3 s) and CURRENT_MODE
  (436, 0.5 Hz), as the real SITL sends them (:mod:`sitl_mock.extra_messages`; contents below);
* target checks (``evaluate_target_ok``): commands must name target_system 1 (0 only for
  REQUEST_AUTOPILOT_CAPABILITIES) and target_component 1 or 0, else they are ignored without an ACK
  (newest receiver). This is stricter than "target_system 1 or 0" on purpose: a client that
  broadcasts commands works with the mock only if it works with PX4.
"""

from __future__ import annotations

import math
from typing import ClassVar

from offboard.mavlink.dialect import mavlink
from sitl_mock import extra_messages as xm
from sitl_mock.autopilot import (
    AttitudeSetpoint,
    Autopilot,
    Msg,
    ParamSpec,
    float_bits_of_int,
    int_of_float_bits,
)
from sitl_mock.guidance import IDLE, Command
from sitl_mock.personality import LinkPort as Link
from sitl_mock.personality import VehiclePort, register
from sitl_mock.sim_params import SihParams

R = mavlink  # MAV_RESULT_* and friends

#: PX4 nav states the mock knows: name → (main_mode, sub_mode) of px4_custom_mode.h.
MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "AUTO.TAKEOFF": (4, 2), "AUTO.LOITER": (4, 3),
    "AUTO.MISSION": (4, 4), "AUTO.RTL": (4, 5), "AUTO.LAND": (4, 6), "ACRO": (5, 0), "OFFBOARD": (6, 0),
    "STABILIZED": (7, 0),
}
_BY_MAIN_SUB = {v: k for k, v in MODES.items()}
#: base_mode flags besides CUSTOM_MODE_ENABLED and SAFETY_ARMED (observed table / HEARTBEAT.hpp).
_MODE_FLAGS = {"MANUAL": 0x50, "ALTCTL": 0x50, "POSCTL": 0x50, "STABILIZED": 0x50, "ACRO": 0x40,
               "OFFBOARD": 0x00, "AUTO.TAKEOFF": 0x1C, "AUTO.LOITER": 0x1C, "AUTO.MISSION": 0x1C,
               "AUTO.RTL": 0x1C, "AUTO.LAND": 0x1C}
#: The internal task that flies each nav state (see Autopilot.enter_task).
_TASKS = {"AUTO.LOITER": "hold", "AUTO.MISSION": "hold", "AUTO.LAND": "descend", "AUTO.TAKEOFF": "takeoff",
          "AUTO.RTL": "return", "POSCTL": "descend", "ALTCTL": "sink", "STABILIZED": "sink", "MANUAL": "sink",
          "ACRO": "sink", "OFFBOARD": "setpoint"}
_MANUAL_MODES = frozenset({"MANUAL", "ALTCTL", "POSCTL", "STABILIZED", "ACRO"})
#: COM_OBL_RC_ACT → failsafe nav state (commander_params.c); 6 and 7 stop the motors instead.
FAILSAFE_ACTIONS = {0: "POSCTL", 1: "ALTCTL", 2: "STABILIZED", 3: "AUTO.RTL", 4: "AUTO.LAND", 5: "AUTO.LOITER"}
FORCE_MAGIC = 21196  #: param2 of ARM_DISARM that forces a disarm
#: Modes the user intention does not return to after a disarm (modePreventsArming, isTakeOffIntended).
_NOT_AFTER_DISARM = frozenset({"AUTO.LAND", "AUTO.RTL", "AUTO.TAKEOFF"})
#: CURRENT_MODE.standard_mode per nav state (MAV_STANDARD_MODE; observed: LOITER and OFFBOARD 0, LAND 7).
_STANDARD_MODES = {"POSCTL": 1, "ALTCTL": 4, "AUTO.RTL": 5, "AUTO.MISSION": 6, "AUTO.LAND": 7, "AUTO.TAKEOFF": 8}
#: EVENT messages (PX4's events interface: id, log_levels, arguments) the real SITL sent, by what
#: preceded them in the recordings (../shared/sitl/px4-sih-*.mcap); the ids are PX4's event hashes,
#: their names are not on the link. ``checks_*``: the arming-check report PX4 sends when a client
#: first speaks and about 1 s after a mode change (disarmed / armed variants).
EVENTS: dict[str, list[tuple[int, int, bytes]]] = {
    "mode_offboard": [(26266355, 102, bytes([4]))],
    "armed": [(21054825, 102, b"")],
    "mode_land": [(20099806, 102, b"")],
    "landing_detected": [(26622124, 102, b"")],
    "checks_disarmed": [(27825120, 136, bytes.fromhex("000000000080000000b07b7f80b07b7f80")),
                        (17154777, 102, bytes.fromhex("0800000014")), (17231145, 68, bytes.fromhex("ffffffff07")),
                        (23579003, 102, bytes.fromhex("ffffffff0c")), (18691879, 136, bytes.fromhex("000a0c0238"))],
    "checks_armed": [(27825120, 136, bytes.fromhex("000000100080000000b03b7f80b03b7f80")),
                     (17154777, 102, bytes.fromhex("0800000014")), (19865031, 51, bytes.fromhex("0040000014")),
                     (17231145, 68, bytes.fromhex("ffffffff07")), (23579003, 102, bytes.fromhex("ffffffff0c")),
                     (18691879, 136, bytes.fromhex("000a0c0238"))],
}
#: The arming-check report follows a mode change after this long, µs (observed 0.94-1.5 s).
_CHECKS_AFTER_US = 1_000_000
_NEVER_US = 1 << 62
_HASH = 0x4D4F434B  # _HASH_CHECK value (any constant: the parameter set never changes shape)


def custom_mode_of(name: str) -> int:
    main, sub = MODES[name]
    return main << 16 | sub << 24


def _int(v: float, default: int = 0) -> int:
    """lroundf() of a command parameter, with NaN (MAVSDK's "unset") → *default*."""
    return int(math.copysign(math.floor(abs(v) + 0.5), v)) if math.isfinite(v) else default


@register("px4")
class Px4(Autopilot):
    AUTOPILOT: ClassVar[int] = mavlink.MAV_AUTOPILOT_PX4
    PARAM_BYTEWISE: ClassVar[bool] = True

    def __init__(self, veh: VehiclePort) -> None:
        pcfg = veh.config.px4
        assert pcfg is not None
        super().__init__(veh, pcfg.params.MPC_THR_HOVER)
        self.pcfg = pcfg
        for name in pcfg.params.__slots__:  # type: ignore[attr-defined]
            value = getattr(pcfg.params, name)
            kind = mavlink.MAV_PARAM_TYPE_INT32 if isinstance(value, int) else mavlink.MAV_PARAM_TYPE_REAL32
            self.add_param(name, kind, value)
        self.params["MPC_THR_HOVER"].on_set = lambda v: self.guidance.set_hover_throttle(float(v))
        #: SIH's own simulation parameters (SIH_MASS, SIH_T_MAX, SIH_KDV …), what a SITL is disturbed with.
        self.sim = SihParams(self.phys, pcfg.sih, veh.record)
        for sp in self.sim.params():
            self.add_param(sp.name, sp.mav_type, sp.value, sp.on_set)
        # Parameters read every physics step, cached in the units used (refreshed on PARAM_SET).
        for name in ("COM_OF_LOSS_T", "COM_DISARM_LAND", "COM_DISARM_PRFLT"):
            self.params[name].on_set = lambda v: self._cache_params()
        self._cache_params()
        #: User intention (what was last commanded) and the nav state actually flown (may be a failsafe).
        self.user_mode = "AUTO.LOITER"
        self.nav_mode = "AUTO.LOITER"
        self.failsafe: str | None = None
        self._taken_off = False
        self._landed_us = 0
        self._takeoff_alt_m = pcfg.params.MIS_TAKEOFF_ALT
        #: Commander's intention after a disarm (UserModeIntention::_nav_state_after_disarming).
        self._mode_after_disarm = "AUTO.LOITER"
        #: HEARTBEAT system_status reads UNINIT (0) after a landing disarm until a mode change / arming.
        self._status_uninit = False
        self._event_seq = 0
        self._checks_due_us = _NEVER_US
        #: Links that have heard from a client (the first message triggers the arming-check report).
        self._heard: set[int] = set()
        #: (t_us, bytes out, bytes in) at the last LINK_NODE_STATUS, per link.
        self._link_rates: dict[int, tuple[int, int, int]] = {}
        self.enter_task("hold", 0)

    # ------------------------------------------------------------------ state reporting
    @property
    def mode_name(self) -> str:
        return self.nav_mode

    def heartbeat(self, mav: mavlink.MAVLink) -> Msg:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | _MODE_FLAGS[self.nav_mode]
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.failsafe:
            status = mavlink.MAV_STATE_CRITICAL
        elif self._status_uninit:
            status = mavlink.MAV_STATE_UNINIT
        else:
            status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, self.AUTOPILOT, base,
                                    custom_mode_of(self.nav_mode), status, 3)

    def landed_state(self) -> int:
        if self.phys.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.nav_mode == "AUTO.TAKEOFF":
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.nav_mode == "AUTO.LAND":
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def armable(self) -> bool:
        return self._mode_can_run(self.user_mode)

    def _cache_params(self) -> None:
        self._of_loss_us = float(self.param("COM_OF_LOSS_T")) * 1e6
        #: (limit > 0, limit in µs) of COM_DISARM_LAND and COM_DISARM_PRFLT.
        land, prflt = float(self.param("COM_DISARM_LAND")), float(self.param("COM_DISARM_PRFLT"))
        self._disarm_land = (land > 0, round(land * 1e6))
        self._disarm_prflt = (prflt > 0, round(prflt * 1e6))

    def stream_live(self) -> bool:
        """offboardCheck.cpp: the newest setpoint is younger than COM_OF_LOSS_T."""
        t = self.setpoint_t_us
        return t is not None and self.veh.t_us - t < self._of_loss_us

    def _mode_can_run(self, mode: str) -> bool:
        if mode == "OFFBOARD":
            return self.stream_live()
        if mode in _MANUAL_MODES:
            return False  # needs RC, which the mock never has
        return mode != "AUTO.MISSION"  # no mission is ever uploaded

    # ------------------------------------------------------------------ mode changes
    def _set_nav(self, mode: str) -> None:
        if mode == self.nav_mode:
            return
        self.nav_mode = mode
        self.enter_task(_TASKS[mode], self.veh.t_us)
        self.veh.record("mode", mode)

    def _request_mode(self, mode: str) -> int:
        """A user mode change (DO_SET_MODE, SET_MODE, NAV_*): MAV_RESULT."""
        if self.armed and not self._mode_can_run(mode):
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        self.user_mode = mode
        if mode not in _NOT_AFTER_DISARM:
            self._mode_after_disarm = mode
        self._status_uninit = False
        if self.failsafe:
            self.failsafe = None
            self.veh.record("failsafe", "cleared by mode change")
        self._set_nav(mode)
        if mode == "OFFBOARD":
            self.event("mode_offboard")
        elif mode == "AUTO.LAND":
            self.event("mode_land")
        self._checks_due_us = self.veh.t_us + _CHECKS_AFTER_US
        return R.MAV_RESULT_ACCEPTED

    def _do_set_mode(self, base: int, main: int, sub: int) -> int:
        """Commander DO_SET_MODE: custom modes only (with the custom flag clear PX4 maps base-mode
        bits; the mock rejects that as TEMPORARILY_REJECTED instead of guessing the mapping)."""
        if not base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        if main == 4 and sub == 0:
            sub = 4  # AUTO without a sub mode is MISSION
        mode = _BY_MAIN_SUB.get((main, sub if main == 4 else 0))
        if mode is None:
            if main == 4:
                self.statustext("Unsupported auto mode", mavlink.MAV_SEVERITY_CRITICAL)
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            return R.MAV_RESULT_ACCEPTED  # unknown main mode: Commander leaves the state alone
        return self._request_mode(mode)

    # ------------------------------------------------------------------ arming
    def _arm_disarm(self, p1: float, p2: float) -> int:
        arm = _int(p1, -1)
        forced = _int(p2) == FORCE_MAGIC
        if arm == 1:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if not self._mode_can_run(self.user_mode):
                why = "No offboard signal" if self.user_mode == "OFFBOARD" else f"{self.user_mode} needs manual control"
                self.statustext(f"Preflight Fail: {why}", mavlink.MAV_SEVERITY_CRITICAL)
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            self.set_armed(True, "external command")
            self._status_uninit = False
            self.event("armed")
            self._taken_off = False
            self._landed_us = 0
            self._was_landed = self.phys.landed
            self.enter_task(_TASKS[self.nav_mode], self.veh.t_us)
            self.statustext("Armed by external command")
            return R.MAV_RESULT_ACCEPTED
        if arm == 0:
            if not self.armed:
                return R.MAV_RESULT_ACCEPTED
            if not self.phys.landed and not forced:
                self.statustext("Disarming denied: not landed", mavlink.MAV_SEVERITY_CRITICAL)
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            self._disarm("external command")
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def _disarm(self, reason: str) -> None:
        self.set_armed(False, reason)
        self.statustext(f"Disarmed by {reason}")
        if self.failsafe:
            self.failsafe = None
            self.veh.record("failsafe", "cleared by disarm")
        self.user_mode = self._mode_after_disarm  # Commander's user intention on disarm (observed: OFFBOARD)
        self._status_uninit = reason == "landing"
        self._set_nav(self.user_mode)

    # ------------------------------------------------------------------ events and the extra messages
    def event(self, kind: str) -> None:
        """Send the EVENT message(s) PX4 sent on *kind* (:data:`EVENTS`) on every link."""
        t_ms = self.veh.t_us // 1000
        for event_id, levels, args in EVENTS[kind]:
            self._event_seq = (self._event_seq + 1) & 0xFFFF
            for link in self.veh.links:
                link.send(xm.EVENT(0, 0, event_id, t_ms, self._event_seq, levels, list(args.ljust(40, b"\0"))))

    def build(self, link: Link, msg_id: int, t_us: int) -> Msg | None:
        if msg_id == xm.LINK_NODE_STATUS.id:  # type: ignore[attr-defined]
            return self._link_node_status(link, t_us)
        if msg_id == xm.TIME_ESTIMATE_TO_TARGET.id:  # type: ignore[attr-defined]
            return xm.TIME_ESTIMATE_TO_TARGET(self._safe_return_s(), -1, -1, -1, -1)
        if msg_id == xm.CURRENT_EVENT_SEQUENCE.id:  # type: ignore[attr-defined]
            return xm.CURRENT_EVENT_SEQUENCE(self._event_seq, 0)
        if msg_id == xm.CURRENT_MODE.id:
            return xm.CURRENT_MODE(_STANDARD_MODES.get(self.nav_mode, 0), custom_mode_of(self.nav_mode),
                                   custom_mode_of(self.user_mode))
        return super().build(link, msg_id, t_us)

    def _link_node_status(self, link: Link, t_us: int) -> Msg:
        """Bytes/s out and in since the previous one, frames sent and received on *link* (PX4 fills
        the buffer and error fields with 0 on a UDP link: observed)."""
        tstats, mav = link.conn.transport.stats, link.mav
        last_t, last_out, last_in = self._link_rates.get(id(link), (0, 0, 0))
        span_s = (t_us - last_t) * 1e-6
        tx = round((tstats.bytes_out - last_out) / span_s) if span_s > 0 else 0
        rx = round((tstats.bytes_in - last_in) / span_s) if span_s > 0 else 0
        self._link_rates[id(link)] = (t_us, tstats.bytes_out, tstats.bytes_in)
        return xm.LINK_NODE_STATUS(t_us // 1000, 0, 0, tx, rx, 0, 0, 0, mav.total_packets_sent & 0xFFFFFFFF,
                                   link.conn.codec.stats.frames_ok & 0xFFFFFFFF, 0)

    def _safe_return_s(self) -> int:
        """TIME_ESTIMATE_TO_TARGET.safe_return as PX4's RTL time estimate: 0 on the ground (observed),
        else RTL_TIME_MARGIN + RTL_TIME_FACTOR × (climb to RTL_RETURN_ALT when farther than
        RTL_MIN_DIST + the way home at MPC_XY_CRUISE + the descent at MPC_Z_V_AUTO_DN), s."""
        if self.phys.landed:
            return 0
        p = self.params
        x, y, z = self.nav.pos_ned_m  # PX4's estimate
        dist, height = math.hypot(x, y), -z
        climb = 0.0
        if dist > float(p["RTL_MIN_DIST"].value):
            climb = max(0.0, float(p["RTL_RETURN_ALT"].value) - height) / float(p["MPC_Z_V_AUTO_UP"].value)
            height = max(height, float(p["RTL_RETURN_ALT"].value))
        t = climb + dist / float(p["MPC_XY_CRUISE"].value) + max(height, 0.0) / float(p["MPC_Z_V_AUTO_DN"].value)
        return round(int(p["RTL_TIME_MARGIN"].value) + float(p["RTL_TIME_FACTOR"].value) * t)

    # ------------------------------------------------------------------ inbound
    def handle(self, link: Link, msg: Msg) -> None:
        if id(link) not in self._heard:  # a client spoke on this link for the first time
            self._heard.add(id(link))
            self.event("checks_armed" if self.armed else "checks_disarmed")
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(link, msg, kind == "COMMAND_INT")
        elif kind == "SET_ATTITUDE_TARGET":
            if not self.addressed_to_us(msg.target_system, msg.target_component):
                self.counters.ignore("not for us")
                return
            sp = self.parse_attitude_target(msg)
            if sp is not None and sp.thrust is not None and not 0.0 <= sp.thrust <= 1.0:
                self.counters.ignore("thrust out of range")
                sp = None
            if sp is not None and sp.q_ned_frd is None and sp.type_mask & 0b11:
                self.counters.ignore("unsupported type_mask")  # rate control needs roll and pitch rates
                sp = None
            if sp is not None:
                last = self.setpoint
                if sp.thrust is None and isinstance(last, AttitudeSetpoint) and last.thrust is not None:
                    sp = AttitudeSetpoint(sp.rates_frd_rad_s, sp.q_ned_frd, last.thrust, sp.type_mask)  # keep thrust
                self.setpoint, self.setpoint_t_us = sp, self.veh.t_us
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            if not self.addressed_to_us(msg.target_system, msg.target_component):
                self.counters.ignore("not for us")
                return
            psp = self.parse_position_target(msg)
            if psp is not None:
                if not isinstance(self.setpoint, type(psp)) and self.nav_mode == "OFFBOARD":
                    self.guidance.reset()
                self.setpoint, self.setpoint_t_us = psp, self.veh.t_us
        elif kind == "SET_MODE":
            if msg.target_system != self.cfg.link.system_id:
                self.counters.commands_not_for_us += 1
                return
            custom = int(msg.custom_mode)
            result = self._do_set_mode(int(msg.base_mode), (custom >> 16) & 0xFF, (custom >> 24) & 0xFF)
            self.ack(link, msg, mavlink.MAV_CMD_DO_SET_MODE, result)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with our time in ns (PX4 Timesync.cpp)
                link.send(link.mav.timesync_encode(self.veh.t_us * 1000, msg.ts1))
        else:
            self.handle_param(link, msg)

    def _target_ok(self, command: int, target_system: int, target_component: int) -> bool:
        sysid, compid = self.cfg.link.system_id, self.cfg.link.component_id
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return target_system in (0, sysid)
        return target_system == sysid and target_component in (0, compid)

    def _command(self, link: Link, msg: Msg, is_int: bool) -> None:
        cmd = int(msg.command)
        if not self._target_ok(cmd, msg.target_system, msg.target_component):
            self.counters.commands_not_for_us += 1
            return
        p = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)]
        p += [float(msg.x), float(msg.y), float(msg.z)] if is_int else [float(msg.param5), float(msg.param6),
                                                                          float(msg.param7)]
        t = self.veh.t_us
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(p[0], p[1])
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            result = self._do_set_mode(_int(p[0]), _int(p[1]), _int(p[2]))
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_message_interval(link, p, t)
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = _int(p[0], -1)
            if link.streams.known(msg_id):
                iv = link.streams.interval_us(msg_id)
                link.send(link.mav.message_interval_encode(msg_id, iv if iv else -1))
                result = R.MAV_RESULT_ACCEPTED
            else:
                result = R.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            result = self._request_message(link, _int(p[0], -1), t)
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result = self._request_message(link, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, t)
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            result = self._request_message(link, mavlink.MAVLINK_MSG_ID_HOME_POSITION, t)
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            # param7: takeoff altitude AMSL (navigator); NaN → MIS_TAKEOFF_ALT above home.
            alt = p[6] - self.cfg.home.alt_amsl_m if math.isfinite(p[6]) else math.nan
            self._takeoff_alt_m = alt if alt > 0.5 else float(self.param("MIS_TAKEOFF_ALT"))
            result = self._request_mode("AUTO.TAKEOFF")
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            result = self._request_mode("AUTO.LAND")
            if result == R.MAV_RESULT_ACCEPTED:
                self.statustext("Landing at current position")
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = self._request_mode("AUTO.RTL")
            if result == R.MAV_RESULT_ACCEPTED:
                self.statustext("Returning to launch")
        else:
            result = R.MAV_RESULT_UNSUPPORTED
        self.ack(link, msg, cmd, result)

    def _set_message_interval(self, link: Link, p: list[float], t_us: int) -> int:
        """mavlink_receiver.cpp ``set_message_interval``: FAILED for HEARTBEAT, unknown ids, and
        finite non-zero param3/4/7 (NaN — MAVSDK's "unset" — is fine); −1 stops, 0 restores the
        default, > 0 is the interval in µs. Applies to this link only."""
        msg_id = _int(p[0], -1)
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT or not link.streams.known(msg_id):
            return R.MAV_RESULT_FAILED
        for extra in (p[2], p[3], p[6]):
            if math.isfinite(extra) and _int(extra) != 0:
                return R.MAV_RESULT_FAILED
        interval = p[1]
        if not math.isfinite(interval):
            return R.MAV_RESULT_FAILED
        if interval < 0:
            link.streams.set_interval(msg_id, 0, t_us)
        elif interval == 0:
            link.streams.set_interval(msg_id, link.streams.default_us(msg_id), t_us)
        else:
            link.streams.set_interval(msg_id, max(1, round(interval)), t_us)
        return R.MAV_RESULT_ACCEPTED

    def _request_message(self, link: Link, msg_id: int, t_us: int) -> int:
        """REQUEST_MESSAGE: the message now, then ACCEPTED; DENIED for ids without a stream."""
        out = self.build(link, msg_id, t_us) if msg_id != mavlink.MAVLINK_MSG_ID_HEARTBEAT else self.heartbeat(link.mav)
        if out is None:
            return R.MAV_RESULT_DENIED
        link.send(out)
        return R.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ parameters
    def param_list_prefix(self, link: Link) -> None:
        link.send(link.mav.param_value_encode(b"_HASH_CHECK", float_bits_of_int(_HASH), mavlink.MAV_PARAM_TYPE_UINT32,
                                              len(self.params), 65535))

    def decode_param_set(self, spec: ParamSpec, wire: float, wire_type: int) -> float | int | None:
        """PX4 accepts a set only with the parameter's own type (int32 bytewise, or float)."""
        if spec.mav_type != wire_type:
            return None
        if spec.mav_type == mavlink.MAV_PARAM_TYPE_INT32:
            return int_of_float_bits(wire)
        return wire if math.isfinite(wire) else None

    # ------------------------------------------------------------------ simulation
    def control(self, t_us: int) -> Command:
        if not self.armed:
            cmd = IDLE
        elif self.nav_mode == "OFFBOARD":
            cmd = self.fly_setpoint(t_us, self.setpoint) if self.setpoint is not None else IDLE
        else:
            params = self.params
            descend = float(params["MPC_LAND_SPEED"].value) if self.nav_mode in ("AUTO.LAND", "AUTO.RTL") \
                else self.pcfg.posctl_no_rc_descent_m_s
            cmd = self.fly_task(t_us, descend_m_s=descend, takeoff_alt_m=self._takeoff_alt_m,
                                takeoff_speed_m_s=float(params["MPC_TKO_SPEED"].value),
                                return_alt_m=float(params["RTL_RETURN_ALT"].value))
        self._rates_sp = cmd[1]
        return cmd

    def update(self, t_us: int) -> None:
        landed = self.phys.landed
        if t_us >= self._checks_due_us:
            self._checks_due_us = _NEVER_US
            self.event("checks_armed" if self.armed else "checks_disarmed")
        if self.armed:
            if self._was_landed and not landed:
                self._taken_off = True
                self.statustext("Takeoff detected")
            elif landed and not self._was_landed:
                self.statustext("Landing detected")
                self.event("landing_detected")
            self._auto_disarm(t_us, landed)
        self._was_landed = landed
        if not self.armed:
            return
        if self.nav_mode == "OFFBOARD" and not self.failsafe and not self.stream_live():
            self._offboard_lost()
        elif self.nav_mode == "AUTO.TAKEOFF" and self.takeoff_reached(self._takeoff_alt_m):
            self.user_mode = "AUTO.LOITER"  # navigator: takeoff done → loiter
            self._set_nav("AUTO.LOITER")

    def _auto_disarm(self, t_us: int, landed: bool) -> None:
        if not landed:
            self._landed_us = 0
            return
        self._landed_us += self.veh.dt_us
        enabled, limit_us = self._disarm_land if self._taken_off else self._disarm_prflt
        if enabled and self._landed_us >= limit_us:
            self._disarm("landing" if self._taken_off else "auto preflight disarming")

    def _offboard_lost(self) -> None:
        action = int(self.param("COM_OBL_RC_ACT"))
        self.failsafe = "offboard signal lost"
        target = FAILSAFE_ACTIONS.get(action)
        self.veh.record("failsafe", f"offboard lost → {target or ('terminate' if action == 6 else 'disarm')}")
        self.statustext("Failsafe activated: offboard signal lost", mavlink.MAV_SEVERITY_CRITICAL)
        if target is None:  # 6 terminate / 7 disarm: motors off at once
            self._disarm("failsafe")
            return
        self._set_nav(target)

