"""What the daemon tells about its link: each new kind of dropped traffic once, the vehicle's clock
adopting a new time base, and the counters at the end (docs/links.md).

Checked once per control tick (cheap: counters compared), so a notice comes at the tick after the
traffic it is about. Each notice is an event (kind ``link``, its text for people) and a typed
:class:`~offboard.daemon.outcome.LinkNotice` / :class:`~offboard.daemon.outcome.ClockJump`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from offboard.daemon.outcome import ClockJump, LinkCounters, LinkNotice, NoticeKind
from offboard.daemon.state import StateAssembler

#: Logs *text* of *kind* (``link`` / ``daemon``) now; returns the time it was stamped.
EventFn = Callable[[str, str], float]


class LinkDiagnostics:
    def __init__(self, event: EventFn) -> None:
        self._event = event
        self.notices: list[LinkNotice] = []
        self.clock_jumps: list[ClockJump] = []
        self._ignored_systems: set[int] = set()
        self._bad_logged = False
        self._unknown_logged = False
        self._address_logged = False
        self._reboots_logged = 0
        self._forward_logged = 0
        self._off_base_logged = False

    def _notice(self, kind: NoticeKind, detail: object, text: str) -> None:
        self.notices.append(LinkNotice(self._event(text, "link"), kind, str(detail)))

    def note_drops(self, link: Any) -> None:
        """Each newly filtered source system, the first bad frame, foreign address and unknown id, once.
        *link*: the :class:`~offboard.daemon.link.VehicleLink`."""
        st = link.conn.codec.stats
        if len(st.filtered_by_system) != len(self._ignored_systems):
            target = link.target_system
            for sysid in sorted(set(st.filtered_by_system) - self._ignored_systems):
                self._ignored_systems.add(sysid)
                if sysid == target:
                    self._notice(NoticeKind.OTHER_COMPONENT, sysid,
                                 f"ignoring MAVLink from other components of system {sysid} (only the autopilot, "
                                 "component 1, is followed)")
                else:
                    self._notice(NoticeKind.OTHER_SYSTEM, sysid,
                                 f"ignoring MAVLink from system {sysid} (following system {target})")
        if st.frames_bad and not self._bad_logged:
            self._bad_logged = True
            first = next(iter(st.bad_reasons), "?")
            self._notice(NoticeKind.BAD_FRAMES, first, f"dropping bad frames (first: {first}); counted per reason")
        if st.other_address_chunks and not self._address_logged:
            self._address_logged = True
            self._notice(NoticeKind.OTHER_ADDRESS, link.vehicle_peer,
                         f"ignoring datagrams from other addresses than the vehicle's {link.vehicle_peer} "
                         f"(so far {st.other_address_frames} frames of them claimed to be system "
                         f"{link.target_system}); counted")
        if st.frames_unknown and not self._unknown_logged:
            self._unknown_logged = True
            first_id = next(iter(st.unknown_ids), "?")
            self._notice(NoticeKind.UNKNOWN_IDS, first_id,
                         f"ignoring MAVLink messages of ids the dialect does not know (first: {first_id}); "
                         "counted per id")

    def note_clock(self, a: StateAssembler) -> None:
        """A reboot or a forward jump of the vehicle's clock the state assembler adopted, once each (per
        tick, and at the end in case the loop had already stopped), and the first sample off the
        vehicle's time base (a late duplicate, or the start of a reboot)."""
        if a.stats.off_base and not self._off_base_logged:
            self._off_base_logged = True
            c = a.candidate
            where = f" (first: stamped {c.first_s:.3f} s at vehicle time {c.from_s:.3f} s)" if c is not None else ""
            self._notice(NoticeKind.OFF_BASE, where.strip(" ()"),
                         f"ignoring telemetry off the vehicle's time base{where}; counted, and taken as a reboot "
                         "only if it persists")
        if a.reboots == self._reboots_logged and a.forward_jumps == self._forward_logged:
            return
        c = a.last_time_base
        how = (f"{c.samples} samples over {c.span_s:.2f} s, "
               f"{'HEARTBEAT' if c.heartbeat else 'SYSTEM_TIME'} on the new clock" if c is not None else "")
        evidence = (c.samples, c.span_s, c.heartbeat) if c is not None else (0, 0.0, False)
        if a.reboots != self._reboots_logged:
            self._reboots_logged = a.reboots
            before, after = a.last_reboot_jump_s or (math.nan, math.nan)
            t = self._event(f"vehicle clock went back from {before:.3f} s to {after:.3f} s and stayed there ({how}): "
                            "taken as a reboot, the state from before it is forgotten", "daemon")
            self.clock_jumps.append(ClockJump(t, True, before, after, *evidence))
        if a.forward_jumps != self._forward_logged:
            self._forward_logged = a.forward_jumps
            before, after = a.last_forward_jump_s or (math.nan, math.nan)
            t = self._event(f"vehicle clock jumped ahead from {before:.3f} s to {after:.3f} s and stayed there ({how})",
                            "daemon")
            self.clock_jumps.append(ClockJump(t, False, before, after, *evidence))


def link_counters(link: Any, a: StateAssembler) -> LinkCounters:
    """What the inbound path dropped and why, and how long its queues got. *link*: the
    :class:`~offboard.daemon.link.VehicleLink`."""
    conn = link.conn
    tr = conn.transport
    kernel = getattr(tr, "kernel_drops", None)
    cs = conn.codec.stats
    s = a.stats
    return LinkCounters(
        other_system=link.stats.other_system + cs.filtered, filtered_by_system=dict(cs.filtered_by_system),
        codec_bad=dict(cs.bad_reasons), unknown_message_id=dict(cs.unknown_ids),
        other_address_chunks=cs.other_address_chunks, other_address_vehicle_frames=cs.other_address_frames,
        dropped_in=tr.stats.dropped_in, queue_peak=tr.stats.queue_peak, queue_max=tr.queue_max,
        kernel_drops=kernel() if kernel is not None else None, subscription_dropped=conn.subscription_dropped,
        telemetry_out_of_order=s.stale_order, telemetry_duplicates=s.duplicates, telemetry_redundant=s.redundant,
        telemetry_off_base=s.off_base, telemetry_time_bases_dropped=s.time_bases_dropped,
        heartbeats_unconfirmed=s.heartbeats_unconfirmed, telemetry_non_finite=dict(s.non_finite),
        commands=dict(link.stats.commands))
