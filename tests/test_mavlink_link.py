"""The MAVLink link layer: URLs, codec, UDP/TCP transports, subscriptions, and the clocks."""

from __future__ import annotations

import asyncio
import socket

import pytest

from offboard.clock import ManualClock
from offboard.mavlink.codec import MavCodec
from offboard.mavlink.connection import MavConnection
from offboard.mavlink.transport import Chunk
from offboard.mavlink.url import Endpoint, UrlError, parse_url
from sitl_mock.testing import free_port


@pytest.mark.parametrize("url,expected", [
    ("udpin:0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
    ("udpin://0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
    ("udpout:127.0.0.1:14580", Endpoint("udpout", "127.0.0.1", 14580)),
    ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
    ("tcpout://localhost:5760", Endpoint("tcp", "localhost", 5760)),
    ("serial:/dev/ttyACM0:921600", Endpoint("serial", device="/dev/ttyACM0", baud=921600)),
    ("udpin:[::1]:14540", Endpoint("udpin", "::1", 14540)),
])
def test_urls(url: str, expected: Endpoint) -> None:
    assert parse_url(url) == expected


@pytest.mark.parametrize("url,message", [
    ("127.0.0.1:14540", "ambiguous"),
    ("udp:127.0.0.1:14540", "does not say the direction"),
    ("udpin:0.0.0.0:0", "out of range"),
    ("udpin:0.0.0.0:70000", "out of range"),
    ("tcp:host", "expected tcp:HOST:PORT"),
    ("http://example.com:80", "unknown scheme"),
    ("serial:/dev/ttyUSB0", "expected serial:DEVICE:BAUD"),
    ("", "empty"),
    ("udpin:bad host!:1", "neither an IP address"),
])
def test_bad_urls_are_explained(url: str, message: str) -> None:
    with pytest.raises(UrlError, match=message):
        parse_url(url)


def test_codec_counts_and_survives_garbage() -> None:
    tx, rx = MavCodec(1, 1), MavCodec(255, 190)
    att = tx.encode(tx.mav.attitude_encode(10, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    hb = tx.encode(tx.mav.heartbeat_encode(2, 12, 1, 0, 3))
    corrupt = bytearray(att)
    corrupt[12] ^= 0x55
    msgs = rx.decode(hb + b"\x00\xffjunk" + bytes(corrupt) + att)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "ATTITUDE"]
    assert rx.stats.bad_reasons["bad CRC"] == 1
    # A truncated datagram leaves no partial frame behind to corrupt the next one.
    assert rx.decode(att[:9], datagram=True) == []
    assert [m.get_type() for m in rx.decode(att, datagram=True)] == ["ATTITUDE"]
    assert rx.stats.bad_reasons["truncated datagram"] == 1
    # The sequence number advances per frame (pymavlink's pack() alone does not).
    assert [m.get_seq() for m in MavCodec(9, 9).decode(att + hb)] == [0, 1]


async def test_udp_round_trip_with_fixed_remote_and_reply_to_sender() -> None:
    p_vehicle, p_gcs = free_port(), free_port()
    async with MavConnection(f"udpin:127.0.0.1:{p_vehicle}", 1, 1, remotes=[("127.0.0.1", p_gcs)]) as veh, \
            MavConnection(f"udpin:127.0.0.1:{p_gcs}", 255, 190) as gcs:
        with gcs.subscribe({"HEARTBEAT"}) as sub:
            veh.send(veh.mav.heartbeat_encode(2, 12, 1, 0, 3))
            hb = await sub.get(2.0)
        assert (hb.get_srcSystem(), hb.autopilot) == (1, 12)
        gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))  # replies to the sender
        cmd = await veh.wait_for({"COMMAND_LONG"}, timeout_s=2.0)
        assert cmd.command == 400 and cmd.param1 == 1.0


async def test_udpout_with_no_listener_counts_instead_of_raising() -> None:
    async with MavConnection(f"udpout:127.0.0.1:{free_port()}", 1, 191) as conn:
        for _ in range(5):
            conn.send(conn.mav.heartbeat_encode(18, 8, 0, 0, 4))
            await asyncio.sleep(0.01)
        assert conn.transport.stats.chunks_out + conn.transport.stats.send_errors >= 5


async def test_tcp_server_and_client() -> None:
    port = free_port(socket.SOCK_STREAM)
    async with MavConnection(f"tcpin:127.0.0.1:{port}", 1, 1) as server, \
            MavConnection(f"tcp:127.0.0.1:{port}", 255, 190) as client:
        client.send(client.mav.heartbeat_encode(6, 8, 0, 0, 4))
        await server.wait_for({"HEARTBEAT"}, timeout_s=2.0)
        server.send(server.mav.attitude_encode(5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
        att = await client.wait_for({"ATTITUDE"}, timeout_s=2.0)
        assert att.yaw == pytest.approx(1.0)


async def test_tcp_connect_refused_is_a_clear_error() -> None:
    with pytest.raises(ConnectionError, match="cannot connect"):
        async with MavConnection(f"tcp:127.0.0.1:{free_port(socket.SOCK_STREAM)}", 255, 190):
            pass


async def test_subscription_is_bounded_and_counts_drops() -> None:
    tx = MavCodec(1, 1)
    conn = MavConnection("udpin:127.0.0.1:1", 255, 190)  # never opened: messages injected directly
    sub = conn.subscribe({"ATTITUDE"}, maxsize=10)
    for k in range(25):
        conn.dispatch(Chunk(tx.encode(tx.mav.attitude_encode(k, 0, 0, 0, 0, 0, 0)), 0.0, True))
    assert sub.dropped == 15
    first = await sub.get(0.1)
    assert first.time_boot_ms == 15  # oldest dropped, newest kept


async def test_manual_clock_wakes_sleepers_in_order() -> None:
    clock = ManualClock()
    woke: list[tuple[str, float]] = []

    async def sleeper(name: str, t: float) -> None:
        await clock.sleep_until(t)
        woke.append((name, clock.now()))

    tasks = [asyncio.create_task(sleeper("b", 2.0)), asyncio.create_task(sleeper("a", 1.0))]
    await asyncio.sleep(0)
    assert clock.next_deadline == 1.0
    clock.advance(1.5)
    await asyncio.sleep(0)
    assert woke == [("a", 1.5)]
    clock.advance(1.0)  # never backwards
    assert clock.now() == 1.5
    clock.advance(3.0)
    await asyncio.gather(*tasks)
    assert woke == [("a", 1.5), ("b", 3.0)]


def test_udp_send_serves_the_live_peers_new_ones_at_once_stale_ones_never(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every datagram goes to the fixed remotes and to each peer heard within ``peer_timeout_s``: a
    new peer from its first datagram on, an expired one no more (the destinations are cached
    between sends; the cache must never outlive a peer nor miss a new one)."""
    from offboard.mavlink import transport as tr

    now = [100.0]
    monkeypatch.setattr(tr.time, "monotonic", lambda: now[0])
    sent: list[tuple[bytes, tuple]] = []

    class FakeUdp:
        def sendto(self, data: bytes, addr: tuple) -> None:
            sent.append((data, addr))

    t = tr.UdpTransport(parse_url("udpin:127.0.0.1:14550"), remotes=(("127.0.0.1", 1),), peer_timeout_s=5.0)
    t._udp = FakeUdp()  # type: ignore[assignment]

    def send() -> list[tuple]:
        sent.clear()
        t.send(b"x")
        return [a for _, a in sent]

    assert send() == [("127.0.0.1", 1)]
    t._on_datagram(b"", ("127.0.0.1", 2))
    assert send() == [("127.0.0.1", 1), ("127.0.0.1", 2)]
    now[0] = 103.0
    t._on_datagram(b"", ("127.0.0.1", 3))
    t._on_datagram(b"", ("127.0.0.1", 1))  # a remote that also speaks: still served once
    assert send() == [("127.0.0.1", 1), ("127.0.0.1", 2), ("127.0.0.1", 3)]
    now[0] = 105.0
    assert send() == [("127.0.0.1", 1), ("127.0.0.1", 2), ("127.0.0.1", 3)]  # 5 s exactly: not stale yet
    now[0] = 105.001
    assert send() == [("127.0.0.1", 1), ("127.0.0.1", 3)]  # peer 2 went stale
    t._on_datagram(b"", ("127.0.0.1", 3))  # heard again at 105.001: lives on past 108
    now[0] = 109.0
    assert send() == [("127.0.0.1", 1), ("127.0.0.1", 3)]
    now[0] = 110.5
    assert send() == [("127.0.0.1", 1)]
    assert t.stats.chunks_out == 14 and t.stats.no_peer == 0


async def test_the_reader_delivers_in_order_and_stops_at_a_raising_hook() -> None:
    """Every datagram is decoded in arrival order, the chunk hooks around it; a hook that raises ends
    the reading (as a reader task ended with it): later datagrams are not decoded, the exception is
    kept in ``reader_error``, and closing still works. A transport that closes ends the subscriptions."""
    p_a, p_b = free_port(), free_port()
    a = MavConnection(f"udpin:127.0.0.1:{p_a}", 1, 1, remotes=[("127.0.0.1", p_b)])
    b = MavConnection(f"udpin:127.0.0.1:{p_b}", 2, 2)
    seen: list[int] = []

    def hook(msg: object, chunk: Chunk) -> None:
        seen.append(msg.time_boot_ms)  # type: ignore[attr-defined]
        if msg.time_boot_ms == 5:  # type: ignore[attr-defined]
            raise RuntimeError("a broken hook")

    b.on_message.append(hook)
    async with a, b:
        with b.subscribe({"SYSTEM_TIME"}) as sub:
            for t in range(1, 9):
                a.send(a.mav.system_time_encode(0, t))
                await asyncio.sleep(0.01)
            assert seen == [1, 2, 3, 4, 5] and isinstance(b.reader_error, RuntimeError)
            assert [sub.get_nowait().time_boot_ms for _ in range(4)] == [1, 2, 3, 4]  # type: ignore[union-attr]
        with a.subscribe() as sub_a:
            a.transport.close()
            await asyncio.sleep(0.01)
            assert sub_a.closed


async def test_udp_sockets_ask_for_a_large_receive_buffer() -> None:
    """A SITL faster than real time bursts datagrams; the kernel's default buffer (~208 KiB) drops them."""
    from pathlib import Path

    from offboard.mavlink.transport import UDP_RCVBUF_BYTES

    rmem_max = Path("/proc/sys/net/core/rmem_max")
    cap = int(rmem_max.read_text()) if rmem_max.exists() else 0  # noqa: ASYNC240 (a tiny /proc read)
    async with MavConnection(f"udpin:127.0.0.1:{free_port()}", 1, 1) as conn:
        got = conn.transport.stats.rcvbuf_bytes
        sock = conn.transport._udp.get_extra_info("socket")  # type: ignore[attr-defined]
        assert got == sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) > 0
        if cap >= UDP_RCVBUF_BYTES:
            assert got >= UDP_RCVBUF_BYTES  # Linux reports twice what it was asked for
