"""Load (issue 7 part 3), functional: unrelated traffic is dropped cheaply and counted, queues stay
within their bounds, memory does not grow, and a flight under a 10,000 frames/s flood (simulated
time) meets the clean demo's bounds; the mock keeps its telemetry rates with several clients.

Wall-clock rates and latencies under load are measured by the benchmark
(``python -m offboard.bench.daemon --flood-fps``), not asserted here.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import socket
import tracemalloc
from pathlib import Path
from typing import Any

import pytest

from offboard.daemon.daemon import OffboardDaemon
from offboard.daemon.outcome import NoticeKind, Phase
from offboard.demo import run_demo
from offboard.mavlink.codec import MAX_BAD_REASONS, OTHER_IDS, MavCodec
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.transport import Transport, UdpTransport
from offboard.mavlink.url import parse_url
from offboard.replay.mcap_replay import replay_recording
from sitl_mock.testing import Flooder, Gcs, free_port, junk_datagrams
from sitl_mock.vehicle import MockVehicle
from tests.test_faults import _assert_good_flight, check_recording

PERIOD_S = 0.01


# --- the codec's header filter ------------------------------------------------------------------------

def test_codec_drops_other_sources_at_the_header_and_counts_them() -> None:
    rx = MavCodec(1, 191)
    rx.accept_sources = frozenset({(1, 1)})
    vehicle, other, camera = MavCodec(1, 1), MavCodec(2, 1), MavCodec(1, 100)
    att = vehicle.encode(vehicle.mav.attitude_encode(10, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0))
    foreign = other.encode(other.mav.attitude_encode(10, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0))
    cam = camera.encode(camera.mav.attitude_encode(10, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    broken = bytearray(foreign)
    broken[-1] ^= 0xFF  # a foreign frame with a bad CRC: dropped as foreign, no CRC computed
    msgs = rx.decode(foreign + att + cam + bytes(broken), True)
    assert [m.get_srcSystem() for m in msgs] == [1] and msgs[0].roll == pytest.approx(0.1)
    assert rx.stats.filtered == 3 and rx.stats.filtered_by_system == {2: 2, 1: 1}
    assert rx.stats.frames_ok == 1 and rx.stats.frames_bad == 0
    # Garbage around the frames takes pymavlink's path: the foreign frame is still dropped and counted.
    msgs = rx.decode(b"\x00\x01junk" + foreign + att, True)
    assert len(msgs) == 1 and rx.stats.filtered == 4 and rx.stats.frames_bad >= 1


def test_codec_counters_stay_bounded_under_random_message_ids() -> None:
    rx = MavCodec(1, 191)
    rx.accept_sources = frozenset({(1, 1)})
    for _, _, data in junk_datagrams(3000, seed=3):
        rx.decode(data, True)
    assert len(rx.stats.unknown_ids) <= MAX_BAD_REASONS and rx.stats.unknown_ids[OTHER_IDS] > 0
    assert len(rx.stats.bad_reasons) <= MAX_BAD_REASONS
    assert set(rx.stats.filtered_by_system) <= set(range(256))
    # The fast rejection gives pymavlink's reasons: the same counts as without the fast path.
    slow = MavCodec(1, 191)
    slow.accept_sources = rx.accept_sources
    for _, _, data in junk_datagrams(300, seed=4):
        slow._decode_slow(data, True)
    fast = MavCodec(1, 191)
    fast.accept_sources = rx.accept_sources
    for _, _, data in junk_datagrams(300, seed=4):
        fast.decode(data, True)
    assert fast.stats.bad_reasons["bad CRC"] == slow.stats.bad_reasons["bad CRC"] > 0
    assert fast.stats.unknown_ids == slow.stats.unknown_ids != {}


# --- bounded queues -----------------------------------------------------------------------------------

def test_transport_queue_is_bounded_drops_the_oldest_and_counts() -> None:
    tr = Transport(parse_url("udpin:127.0.0.1:1"), queue_chunks=64)
    for i in range(1000):
        tr._push(i.to_bytes(2, "little"), True)
    assert tr.stats.queue_peak == tr.queue_max == 64
    assert tr.stats.dropped_in == 1000 - 64 and tr.stats.chunks_in == 1000
    got = [int.from_bytes(tr.recv_nowait().data, "little") for _ in range(64)]  # type: ignore[union-attr]
    assert got == list(range(1000 - 64, 1000)) and tr.recv_nowait() is None  # newest kept, in order


async def test_a_burst_overflows_the_bounded_queues_and_every_datagram_is_accounted_for() -> None:
    """20,000 datagrams sent while the event loop cannot read: the kernel's socket buffer keeps what
    fits (a few thousand datagrams of this size with the 4 MiB the transport asks for; its drops are
    counted: ``kernel_drops``), then the
    transport's queue of 16 keeps the newest (``dropped_in``): sent = read + dropped by the kernel,
    read = queued + dropped by the transport."""
    port = free_port()
    tr = UdpTransport(parse_url(f"udpin:127.0.0.1:{port}"), queue_chunks=16)
    await tr.open()
    try:
        if tr.kernel_drops() is None:
            pytest.skip("no /proc/net/udp: the kernel's drops cannot be read here")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        n = 20_000
        for i in range(n):  # no await: the loop reads nothing meanwhile
            sock.sendto(i.to_bytes(4, "little") + bytes(60), ("127.0.0.1", port))
        sock.close()
        for _ in range(100):  # asyncio reads one datagram per loop iteration
            before = tr.stats.chunks_in
            for _ in range(500):
                await asyncio.sleep(0)
            if tr.stats.chunks_in == before:
                break
        kernel = tr.kernel_drops()
        assert kernel is not None and kernel > 0, "the burst did not overflow the socket buffer"
        assert tr.stats.chunks_in + kernel == n
        assert tr.stats.queue_peak == 16 and len(tr._queue) == 16
        assert tr.stats.dropped_in == tr.stats.chunks_in - 16 > 0
    finally:
        tr.close()


async def test_inbound_path_memory_does_not_grow_under_a_flood() -> None:
    """80,000 junk frames through a daemon-like connection (filtering for system 1): the memory
    held by allocations of the MAVLink stack (offboard/mavlink, pymavlink) after the flood is within
    64 KiB of what it held after the first 10,000 (counters and parser buffers, not the traffic)."""
    port = free_port()
    async with MavConnection(f"udpin:127.0.0.1:{port}", 1, 191) as conn:
        conn.codec.accept_sources = frozenset({(1, 1)})
        flood = Flooder(("127.0.0.1", port), frames_per_burst=200, seed=5)

        async def bursts(n: int) -> None:
            for _ in range(n):
                flood.burst()
                for _ in range(60):
                    await asyncio.sleep(0)

        def held() -> int:
            snap = tracemalloc.take_snapshot().filter_traces(
                [tracemalloc.Filter(True, "*offboard/mavlink/*"), tracemalloc.Filter(True, "*pymavlink*")])
            return sum(s.size for s in snap.statistics("filename"))

        tracemalloc.start()
        try:
            await bursts(50)
            base = held()
            await bursts(350)
            grown = held() - base
        finally:
            tracemalloc.stop()
            flood.close()
        for _ in range(200):  # the last datagrams of the last burst
            await asyncio.sleep(0)
        st = conn.codec.stats
        kernel = conn.transport.kernel_drops() or 0  # type: ignore[attr-defined]
        assert conn.transport.stats.chunks_in + kernel == flood.datagrams
        assert st.filtered > 20_000 and st.frames_bad > 5_000
        assert conn.transport.stats.queue_peak <= conn.transport.queue_max
        assert grown < 64 * 1024, f"{grown} bytes"


# --- a flight under a 10,000 frames/s flood -------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("pinned", [False, True], ids=["codec-filter", "vehicle-address-pinned"])
async def test_demo_flight_under_a_10k_frames_per_second_flood(tmp_path: Path, pinned: bool) -> None:
    """From the moment the daemon is connected until the flight ends, 100 junk frames per 10 ms
    of simulated time (10,000 frames/s: other systems' valid frames including far-future
    SYSTEM_TIME markers, other components of system 1, bad CRCs, unknown ids, garbage) arrive on the
    daemon's port. The flight meets the clean demo's bounds, every junk frame from another source
    is counted as filtered, queues stay within bounds, the recording holds every chunk the daemon
    read and still replays bit for bit. The flood comes from another socket: with the vehicle's
    address pinned (the default) no datagram of it is decoded, only counted; without
    (``pin_vehicle_address: false``: a flood through the vehicle's own router) the codec's header
    filter drops it frame by frame."""
    path = tmp_path / "flight.mcap"
    seen: dict[str, Any] = {}

    async def during(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        while daemon.link.target_system is None or daemon.phase is Phase.CONNECT:  # noqa: ASYNC110
            await asyncio.sleep(0)
        flood = seen["flood"] = Flooder(("127.0.0.1", daemon.link.conn.transport.local_address[1]),
                                        frames_per_burst=100, seed=1)
        seen["t0"] = mock.clock.now()
        seen["conn"] = daemon.link.conn
        try:
            await flood.run(mock.clock, PERIOD_S)
        finally:
            flood.close()

    run = await run_demo("px4", during=during, record=path, link="udp",  # a flood on UDP
                         sets=[f"offboard.daemon.pin_vehicle_address={str(pinned).lower()}"])
    _assert_good_flight(run.metrics)
    res, flood, conn = run.result, seen["flood"], seen["conn"]
    ls = res.link_stats
    assert res.modes == ["AUTO.LOITER", "OFFBOARD", "AUTO.LAND", "OFFBOARD"]  # OFFBOARD again after the landing disarm
    sim_s = run.mock.sim_time_s - seen["t0"]
    assert sum(flood.sent.values()) >= 100 * round(sim_s / PERIOD_S) - 100  # ≥ 10,000 frames per second
    # Unread: what the kernel dropped (≤ 8 frames a datagram) and the last bursts, sent after the
    # daemon's last read (simulated time stops with the daemon's grants: at most 2 bursts).
    unread = 8 * (ls.kernel_drops or 0) + 2 * 100
    foreign = flood.sent["other_system"] + flood.sent["other_component"]
    assert foreign - unread <= ls.other_system <= foreign
    assert set(ls.filtered_by_system) == {1, 2, 3, 42, 200, 254}
    if pinned:  # not one decoded: the bad CRCs too are only counted as datagrams from elsewhere
        assert ls.other_address_chunks >= flood.datagrams - (ls.kernel_drops or 0) - 2 * 100
        assert ls.codec_bad == {} and ls.other_address_vehicle_frames > 0
    else:
        assert ls.codec_bad["bad CRC"] >= flood.sent["bad_crc"] - unread
    assert ls.queue_peak <= ls.queue_max and ls.subscription_dropped == 0
    assert ls.telemetry_non_finite == {} and ls.telemetry_out_of_order == 0
    # Each foreign source noticed once (system 1: its other components).
    noticed = [(n.kind, int(n.detail)) for n in res.notices if n.kind in (NoticeKind.OTHER_SYSTEM,
                                                                          NoticeKind.OTHER_COMPONENT)]
    assert sorted(noticed) == sorted([(NoticeKind.OTHER_COMPONENT, 1)] + [(NoticeKind.OTHER_SYSTEM, s)
                                                                          for s in (2, 3, 42, 200, 254)])
    counts = check_recording(path, res)
    # Every chunk the daemon read is in the recording, the flood's included (some may have been
    # left in the queue when the link closed: the daemon never read those).
    tr = conn.transport
    assert counts["/mavlink/in"] == tr.stats.chunks_in - tr.stats.dropped_in - tr.queued
    same = replay_recording(path)
    assert same["compared_setpoints"] > 2000 and same["state_mismatches"] == 0
    assert same["max_abs_setpoint_diff"] == 0.0


# --- the mock with several clients ----------------------------------------------------------------------

WINDOW_S = (8.0, 18.0)
#: Message → (Hz in the window, the field holding its since-boot time, its scale to seconds).
RATES = {"ATTITUDE": (100.0, "time_boot_ms", 1e-3), "LOCAL_POSITION_NED": (100.0, "time_boot_ms", 1e-3),
         "GLOBAL_POSITION_INT": (20.0, "time_boot_ms", 1e-3), "HIGHRES_IMU": (25.0, "time_usec", 1e-6)}


async def test_mock_keeps_its_telemetry_rates_with_several_clients() -> None:
    """Besides the daemon (which asks for ATTITUDE and LOCAL_POSITION_NED at 100 Hz), three
    ground-station-like peers join the mock's port: each heartbeats at 1 Hz (simulated), one asks
    for GLOBAL_POSITION_INT at 20 Hz and one for HIGHRES_IMU at 25 Hz; a fourth peer sends 2,000
    junk frames per simulated second. Every peer receives every stream at its rate, in simulated
    time, exactly; the flight meets the clean bounds; the mock counts the junk it dropped."""
    stamps: list[dict[str, set[float]]] = [collections.defaultdict(set) for _ in range(3)]
    seen: dict[str, Any] = {}

    async def peers(daemon: OffboardDaemon, mock: MockVehicle, port: int) -> None:
        async with contextlib.AsyncExitStack() as stack:
            gcs = [await stack.enter_async_context(Gcs(f"udpin:127.0.0.1:{free_port()}", ("127.0.0.1", port)))
                   for _ in range(3)]
            for i, g in enumerate(gcs):
                def tap(m: Any, ch: Any, i: int = i) -> None:
                    spec = RATES.get(m.get_type())
                    if spec is not None and m.get_srcSystem() == 1:
                        stamps[i][m.get_type()].add(round(getattr(m, spec[1]) * spec[2], 6))
                g.conn.on_message.append(tap)
                g.send(g.mav.heartbeat_encode(6, 8, 0, 0, 4))
            assert (await gcs[0].command(511, 33.0, 1e6 / 20.0)).result == 0  # GLOBAL_POSITION_INT 20 Hz
            assert (await gcs[1].command(511, 105.0, 1e6 / 25.0)).result == 0  # HIGHRES_IMU 25 Hz
            flood = seen["flood"] = Flooder(("127.0.0.1", port), frames_per_burst=20, seed=2, system_time=False)
            stack.callback(flood.close)
            flooding = asyncio.get_running_loop().create_task(flood.run(mock.clock, PERIOD_S))
            try:
                while True:
                    for g in gcs:
                        g.send(g.mav.heartbeat_encode(6, 8, 0, 0, 4))
                    await mock.clock.sleep(1.0)
            finally:
                flooding.cancel()

    run = await run_demo("px4", sets=["mission=hover-3m"], during=peers, link="udp")  # UDP peers of the mock
    m = run.metrics
    assert m["ok"] and m["landed"] and m["disarmed"] and m["rms_position_error_m"] <= 0.03
    assert m["loop_rate_hz"] == pytest.approx(100.0, rel=0.01)
    assert run.mock.sim_time_s > WINDOW_S[1]
    lo, hi = WINDOW_S
    for i, got in enumerate(stamps):
        for name, (hz, _, _) in RATES.items():
            n = sum(1 for t in got[name] if lo <= t < hi)
            assert n == round(hz * (hi - lo)), (i, name, n)
    c = run.mock.counters
    assert c.bad_frames > 1000 and c.dropped_input == 0 and c.handler_errors == 0
    assert seen["flood"].bursts > 1000
