"""Late duplicates of the vehicle's own frames, and frames claiming the vehicle from another address
(issue 12 part 1). Lockstep against the bundled mock; the mock's ``late_duplicate_*`` faults
(sitl_mock/faults.py) re-send, from the vehicle's own socket, a frame it sent *age* seconds before.

Before: one such copy of a telemetry datagram made the daemon take it as a reboot and end the
mission ("vehicle rebooted"), leaving the vehicle in Hold in the air; several per second made the
event log run backwards. Now a sample off the vehicle's time base is dropped and counted whatever
its age (offboard/daemon/state.py), a HEARTBEAT's change of mode / arming needs the next one to
agree, and the flights below meet the clean demo's bounds.
"""

from __future__ import annotations

import itertools
import socket
from pathlib import Path
from typing import Any

import pytest

from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.outcome import DaemonResult, NoticeKind, Phase
from offboard.demo import run_demo
from offboard.mavlink.codec import MavCodec
from sitl_mock.vehicle import MockVehicle
from tests.test_faults import _assert_good_flight, check_recording

# The demo (paper-hover, PX4): offboard control from 3.0 s, take-off until ~5.0 s, hover until ~35 s,
# then AUTO.LAND until the disarm at ~52 s (simulated time).
TAKEOFF, HOVER, LANDING = (3.0, 5.0), (8.0, 33.0), (35.5, 50.0)


def _assert_no_time_going_back(res: DaemonResult) -> None:
    times = [t for t, _ in res.events]
    assert all(a <= b for a, b in itertools.pairwise(times)), res.events
    assert not res.clock_jumps


@pytest.mark.parametrize("phase, window, ages, hz", [
    ("take-off", TAKEOFF, [1.5], 2.0),
    ("take-off", TAKEOFF, [2.0, 2.9, 1.1], 20.0),
    ("hover", HOVER, [2.0, 5.0, 7.5], 4.0),
    ("hover", HOVER, [1.05, 3.3], 50.0),
    ("landing", LANDING, [3.0, 30.0, 12.0], 5.0),
    ("whole flight", (0.5, 52.0), [1.2, 4.0, 9.0], 3.0),
], ids=lambda v: str(v))
async def test_late_duplicates_of_any_age_and_rate_do_not_disturb_the_flight(
        tmp_path: Path, phase: str, window: tuple[float, float], ages: list[float], hz: float) -> None:
    path = tmp_path / "flight.mcap"
    sets = [f"mock.faults.outbound.late_duplicate_hz={hz}", f"mock.faults.outbound.late_duplicate_age_s={ages}",
            f"mock.faults.outbound.late_duplicate_windows_s=[[{window[0]}, {window[1]}]]"]
    run = await run_demo("px4", sets=sets, record=path)
    _assert_good_flight(run.metrics)
    res = run.result
    assert res.modes == ["AUTO.LOITER", "OFFBOARD", "AUTO.LAND", "OFFBOARD"]  # OFFBOARD again after the disarm
    _assert_no_time_going_back(res)
    copies = run.mock.counters.faults_outbound.late_duplicated
    assert copies >= 0.9 * hz * (window[1] - window[0]) - 1
    ls = res.link_stats
    # Most copies are of ATTITUDE / LOCAL_POSITION_NED (the mock's most frequent frames), and each of
    # those is off the time base (older than the newest sample by more than 1 s), dropped, counted.
    assert 0.5 * copies <= ls.telemetry_off_base <= copies
    assert ls.telemetry_time_bases_dropped >= ls.telemetry_off_base - 1
    check_recording(path, res)


class _Copier:
    """Sends, at a simulated time, copies of ATTITUDE frames the vehicle sent *age_s* earlier, from
    the vehicle's own socket (the first outbound link)."""

    def __init__(self, mock: MockVehicle, age_s: float) -> None:
        self.mock, self.age_s = mock, age_s
        self.history: list[tuple[float, bytes]] = []
        link = mock.links[0]
        send = link.send_frame

        def recording(frame: bytes) -> None:
            if frame[7] == 30 and frame[8] == frame[9] == 0:  # ATTITUDE
                self.history.append((mock.sim_time_s, frame))
            send(frame)

        link.send_frame = recording
        link.conn.tx_interceptor = recording

    def copy_at(self, t_s: float) -> int:
        """The time_boot_ms of the frame re-sent now (as of *t_s* − age)."""
        frame = next(f for t, f in self.history if t >= t_s - self.age_s)
        self.mock.links[0].outbound.deliver(frame)
        return int.from_bytes((frame[10:-2] + bytes(4))[:4], "little")  # MAVLink 2 cuts trailing zeros


@pytest.mark.parametrize("at_s, age_s", [(3.6, 3.0), (20.0, 2.0), (40.0, 17.0)],
                         ids=["take-off", "hover", "landing"])
async def test_one_late_telemetry_datagram_is_dropped_and_counted(at_s: float, age_s: float) -> None:
    """The case found by fuzzing: one ATTITUDE datagram delivered again *age_s* late."""
    seen: dict[str, Any] = {}

    async def during(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        copier = _Copier(mock, age_s)
        await mock.clock.sleep_until(at_s)
        seen["stamp_ms"] = copier.copy_at(at_s)
        seen["off_base_before"] = daemon.assembler.stats.off_base

    run = await run_demo("px4", during=during)
    _assert_good_flight(run.metrics)
    res = run.result
    _assert_no_time_going_back(res)
    assert abs(seen["stamp_ms"] * 1e-3 - (at_s - age_s)) < 0.02
    assert seen["off_base_before"] == 0 and res.link_stats.telemetry_off_base == 1
    off = [n for n in res.notices if n.kind is NoticeKind.OFF_BASE]
    assert len(off) == 1 and at_s <= off[0].t_s <= at_s + 0.02


async def test_frames_claiming_the_vehicle_from_another_address_are_dropped_and_counted() -> None:
    """A second socket on the machine sends valid frames as system 1 (ATTITUDE with a 1.2 rad roll
    stamped ahead of the vehicle, a STATUSTEXT, a HEARTBEAT in AUTO.LAND): the daemon decodes
    datagrams from the vehicle's address only; every other one is counted, logged once."""
    fake = MavCodec(1, 1)
    mav = fake.mav

    seen: dict[str, Any] = {}

    async def spoof(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        seen["daemon"] = daemon
        while daemon.phase is not Phase.FLYING:
            await mock.clock.sleep(0.1)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        p_daemon = daemon.link.conn.transport.local_address[1]
        try:
            for k in itertools.count():
                t_ms = round(mock.clock.now() * 1e3) + 5
                frames = [fake.encode(mav.attitude_encode(t_ms, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0))]
                if k % 50 == 0:
                    frames += [fake.encode(mav.statustext_encode(6, b"spoofed")),
                               fake.encode(mav.heartbeat_encode(2, 12, 0x9D, 100925440, 4))]
                sock.sendto(b"".join(frames), ("127.0.0.1", p_daemon))
                await mock.clock.sleep(0.01)
        finally:
            sock.close()

    run = await run_demo("px4", during=spoof, link="udp")  # a spoofer on UDP
    _assert_good_flight(run.metrics)
    res = run.result
    ls = res.link_stats
    assert ls.other_address_chunks > 2000 and ls.other_address_vehicle_frames > ls.other_address_chunks
    assert [n.kind for n in res.notices if n.kind is NoticeKind.OTHER_ADDRESS] == [NoticeKind.OTHER_ADDRESS]
    assert not any(text == "spoofed" for _, text in seen["daemon"].link.statustext)
    assert res.modes == ["AUTO.LOITER", "OFFBOARD", "AUTO.LAND", "OFFBOARD"]  # no AUTO.LAND before the landing
    assert max(abs(r) for r in res.record.rows["roll_rad"]) < 0.8  # the clean flight's is ~0.4 rad


async def test_the_address_pin_can_be_switched_off_for_links_that_move() -> None:
    """``daemon.pin_vehicle_address: false``: a STATUSTEXT as system 1 from another socket is taken."""
    fake = MavCodec(1, 1)

    seen: dict[str, Any] = {}

    async def chat(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        seen["daemon"] = daemon
        while daemon.phase is not Phase.FLYING:
            await mock.clock.sleep(0.1)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.sendto(fake.encode(fake.mav.statustext_encode(6, b"from elsewhere")),
                        ("127.0.0.1", daemon.link.conn.transport.local_address[1]))
        finally:
            sock.close()

    run = await run_demo("px4", sets=["offboard.daemon.pin_vehicle_address=false"], during=chat,
                         link="udp")  # another sender on UDP
    _assert_good_flight(run.metrics)
    assert any(text == "from elsewhere" for _, text in seen["daemon"].link.statustext)
    assert run.result.link_stats.other_address_chunks == 0
