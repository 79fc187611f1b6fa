"""asyncio transports for MAVLink: UDP (in/out, with fixed remotes), TCP (client/server), serial;
in-process links (``mem:NAME``) are :mod:`offboard.mavlink.memory`.

Every transport delivers *chunks* — a UDP datagram or a piece of a byte stream — to its reader
(:meth:`Transport.set_reader`: a callback that drains a bounded queue; :meth:`Transport.recv_nowait`
takes one). A flood never grows memory: when the queue is full the
**oldest** chunk is dropped (telemetry: newest wins) and counted in ``stats.dropped_in``.
:meth:`Transport.send` never blocks; a send that cannot go out (no peer yet, socket error) is
counted, not raised, so a dead link cannot stall a control loop.

``stats.queue_peak`` is the longest the queue has been (never above ``queue_max``). Note that the
reader of a :class:`~offboard.mavlink.connection.MavConnection` drains the queue without yielding and
asyncio reads one datagram per event-loop iteration, so for UDP the queue rarely holds more than a
few chunks: under a flood the first bounded queue to overflow is the kernel's socket receive buffer
(``SO_RCVBUF``), whose drops :meth:`UdpTransport.kernel_drops` reads (Linux, ``/proc/net/udp``).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import math
import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from offboard.mavlink.url import Endpoint, UrlError

DEFAULT_QUEUE_CHUNKS = 4096
#: The receive buffer a UDP socket asks the kernel for, bytes (see :meth:`UdpTransport.open`).
UDP_RCVBUF_BYTES = 4 << 20


@dataclass
class TransportStats:
    chunks_in: int = 0
    bytes_in: int = 0
    dropped_in: int = 0
    chunks_out: int = 0
    bytes_out: int = 0
    send_errors: int = 0
    no_peer: int = 0
    #: Longest the receive queue has been, chunks (at most the transport's ``queue_max``).
    queue_peak: int = 0
    #: The UDP socket's receive buffer as the kernel set it, bytes (0: not a UDP socket).
    rcvbuf_bytes: int = 0


@dataclass(frozen=True, slots=True)
class Chunk:
    data: bytes
    #: time.monotonic() at receipt, s.
    rx_time_s: float
    #: True for a UDP datagram (a parser may drop a partial frame at its end).
    datagram: bool
    peer: object = None


class Transport:
    """Base class: the bounded receive queue and the counters."""

    def __init__(self, endpoint: Endpoint, queue_chunks: int = DEFAULT_QUEUE_CHUNKS) -> None:
        self.endpoint = endpoint
        self.stats = TransportStats()
        self._queue: collections.deque[Chunk] = collections.deque()
        self._max = queue_chunks
        #: The receive queue's bound, chunks.
        self.queue_max = queue_chunks
        #: The consumer that drains the queue in a loop callback (:meth:`set_reader`), and that
        #: callback when it is due.
        self._on_ready: Callable[[], None] | None = None
        self._ready_handle: asyncio.Handle | None = None
        self._closed = False
        self.error: BaseException | None = None

    def _push(self, data: bytes, datagram: bool, peer: object = None) -> None:
        if self._closed:
            return
        self.stats.chunks_in += 1
        self.stats.bytes_in += len(data)
        if len(self._queue) >= self._max:
            self._queue.popleft()
            self.stats.dropped_in += 1
        q = self._queue
        q.append(Chunk(data, time.monotonic(), datagram, peer))
        if len(q) > self.stats.queue_peak:
            self.stats.queue_peak = len(q)
        if self._on_ready is not None and self._ready_handle is None:
            self._ready_handle = asyncio.get_running_loop().call_soon(self._run_ready)

    def set_reader(self, on_ready: Callable[[], None] | None) -> None:
        """Have *on_ready* called (on the next event-loop iteration, once however many chunks come
        in meanwhile) whenever chunks wait or the transport failed or closed; it drains
        :attr:`_queue` itself. It is scheduled once at once (chunks may wait already). None: stop."""
        self._on_ready = on_ready
        if self._ready_handle is not None:
            self._ready_handle.cancel()
            self._ready_handle = None
        if on_ready is not None:
            self._ready_handle = asyncio.get_running_loop().call_soon(self._run_ready)

    def _run_ready(self) -> None:
        self._ready_handle = None
        if self._on_ready is not None:
            self._on_ready()

    def _wake(self) -> None:
        if self._on_ready is not None and self._ready_handle is None:
            self._ready_handle = asyncio.get_running_loop().call_soon(self._run_ready)

    def _fail(self, exc: BaseException) -> None:
        self.error = exc
        self._wake()

    @property
    def queued(self) -> int:
        """Chunks received and not yet taken (after :meth:`close`: never taken)."""
        return len(self._queue)

    def recv_nowait(self) -> Chunk | None:
        return self._queue.popleft() if self._queue else None

    async def open(self) -> None:
        raise NotImplementedError

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def close(self) -> None:
        self._closed = True
        self._wake()

    @property
    def has_peer(self) -> bool:
        return True


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: tuple) -> None:  # type: ignore[override]
        self.owner._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable and friends: the peer is not there (yet). Count, keep going.
        self.owner.stats.send_errors += 1


class UdpTransport(Transport):
    """UDP. ``udpin`` binds the endpoint and replies to recent senders; ``udpout`` sends to it.

    *remotes* are extra fixed destinations (the mock sends to 127.0.0.1:14540 like PX4 SITL
    whether or not anybody has spoken to it yet). Senders seen within ``peer_timeout_s`` are
    all served, so several clients can share one mock.
    """

    def __init__(self, endpoint: Endpoint, remotes: tuple[tuple[str, int], ...] = (),
                 queue_chunks: int = DEFAULT_QUEUE_CHUNKS, peer_timeout_s: float = 5.0) -> None:
        super().__init__(endpoint, queue_chunks)
        self._remotes = tuple(remotes)
        self._peers: dict[tuple, float] = {}
        self._peer_timeout = peer_timeout_s
        self._udp: asyncio.DatagramTransport | None = None
        #: :meth:`send`'s destinations as last computed, valid up to ``_targets_until`` (monotonic s):
        #: no peer can go stale before then, and a new peer clears it (a send per datagram at 1 kHz
        #: need not rebuild the list each time).
        self._targets: list[tuple] | None = None
        self._targets_until = 0.0

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        family = socket.AF_INET6 if ":" in ep.host else socket.AF_INET
        try:
            if ep.scheme == "udpin":
                self._udp, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), local_addr=(ep.host, ep.port), family=family)
            elif ep.scheme == "udpout":
                local = "::" if family == socket.AF_INET6 else "0.0.0.0"
                self._udp, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), local_addr=(local, 0), family=family)
                self._remotes = ((ep.host, ep.port), *self._remotes)
            else:
                raise UrlError(f"{ep}: not a UDP endpoint")
        except OSError as exc:
            raise ConnectionError(f"{ep}: cannot open UDP socket: {exc.strerror or exc}") from None
        sock = self._udp.get_extra_info("socket")
        if sock is not None:
            # A SITL faster than real time sends telemetry in bursts of many datagrams, and asyncio reads
            # one per event-loop iteration: the kernel's default buffer (212 992 B, a few hundred small
            # datagrams) drops them after tens of ms of a busy loop. Ask for more (Linux caps it at
            # net.core.rmem_max and doubles it for its bookkeeping); what was granted is in the stats.
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
            with contextlib.suppress(OSError):
                self.stats.rcvbuf_bytes = int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))

    @property
    def local_address(self) -> tuple:
        assert self._udp is not None
        return self._udp.get_extra_info("sockname")  # type: ignore[no-any-return]

    def _on_datagram(self, data: bytes, addr: tuple) -> None:
        peer = addr[:2]
        if peer not in self._peers:
            self._targets = None
        self._peers[peer] = time.monotonic()
        self._push(data, True, peer)

    @property
    def has_peer(self) -> bool:
        return bool(self._remotes) or bool(self._live_peers())

    def kernel_drops(self) -> int | None:
        """Datagrams the kernel dropped for this socket because its receive buffer was full (the
        ``drops`` column of ``/proc/net/udp``/``udp6`` for the socket's inode); None where that is
        not available (not Linux, socket closed)."""
        sock = self._udp.get_extra_info("socket") if self._udp is not None else None
        if sock is None or sock.fileno() < 0:
            return None
        try:
            inode = str(os.fstat(sock.fileno()).st_ino)
        except OSError:
            return None
        for table in ("/proc/net/udp", "/proc/net/udp6"):
            try:
                with open(table) as fh:
                    next(fh, None)
                    for line in fh:
                        cols = line.split()
                        if len(cols) >= 13 and cols[9] == inode:
                            return int(cols[-1])
            except OSError:
                continue
        return None

    def _live_peers(self, now: float | None = None) -> list[tuple]:
        if now is None:
            now = time.monotonic()
        stale = [p for p, t in self._peers.items() if now - t > self._peer_timeout]
        for p in stale:
            del self._peers[p]
        return list(self._peers)

    def send(self, data: bytes) -> None:
        if self._udp is None or self._closed:
            self.stats.send_errors += 1
            return
        now = time.monotonic()
        targets = self._targets
        if targets is None or now > self._targets_until:
            targets = self._targets = list(dict.fromkeys([*self._remotes, *self._live_peers(now)]))
            peers = self._peers
            self._targets_until = min(peers.values()) + self._peer_timeout if peers else math.inf
        if not targets:
            self.stats.no_peer += 1
            return
        for addr in targets:
            try:
                self._udp.sendto(data, addr)
            except OSError:
                self.stats.send_errors += 1
                continue
            self.stats.chunks_out += 1
            self.stats.bytes_out += len(data)

    def close(self) -> None:
        super().close()
        if self._udp is not None:
            self._udp.close()


class _StreamPeer(asyncio.Protocol):
    """One TCP connection. Bytes go to the owner's queue straight from ``data_received`` (no
    StreamReader and no reader task in between: one event-loop iteration less per chunk)."""

    def __init__(self, owner: TcpTransport) -> None:
        self.owner = owner
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        self.owner._peer_added(self)

    def data_received(self, data: bytes) -> None:
        self.owner._push(data, False, self)

    def eof_received(self) -> bool | None:
        return False  # close our side too

    def connection_lost(self, exc: Exception | None) -> None:
        self.owner._peer_gone(self)

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


class TcpTransport(Transport):
    """``tcp`` connects to a server (one peer); ``tcpin`` serves any number of clients. asyncio
    sets TCP_NODELAY on every TCP socket it makes: a setpoint is sent when written, never held back
    by Nagle's algorithm waiting for the peer's ACK (``nodelay`` tells whether it is set)."""

    #: A client that cannot take this much queued output is cut off rather than buffered forever.
    MAX_WRITE_BUFFER = 1 << 20

    def __init__(self, endpoint: Endpoint, queue_chunks: int = DEFAULT_QUEUE_CHUNKS) -> None:
        super().__init__(endpoint, queue_chunks)
        self._peers: list[_StreamPeer] = []
        self._server: asyncio.base_events.Server | None = None

    async def open(self) -> None:
        ep = self.endpoint
        loop = asyncio.get_running_loop()
        try:
            if ep.scheme == "tcp":
                await asyncio.wait_for(loop.create_connection(lambda: _StreamPeer(self), ep.host, ep.port), 10.0)
            elif ep.scheme == "tcpin":
                self._server = await loop.create_server(lambda: _StreamPeer(self), ep.host, ep.port)
            else:
                raise UrlError(f"{ep}: not a TCP endpoint")
        except (TimeoutError, OSError) as exc:
            raise ConnectionError(f"{ep}: cannot connect: {getattr(exc, 'strerror', None) or exc!r}") from None

    def _peer_added(self, peer: _StreamPeer) -> None:
        if self._closed:
            peer.close()
            return
        self._peers.append(peer)

    def _peer_gone(self, peer: _StreamPeer) -> None:
        if peer in self._peers:
            self._peers.remove(peer)
        peer.close()
        if self.endpoint.scheme == "tcp":
            self._fail(ConnectionError("connection closed by the peer"))

    @property
    def has_peer(self) -> bool:
        return bool(self._peers)

    @property
    def nodelay(self) -> list[bool]:
        """TCP_NODELAY of each connection's socket."""
        out = []
        for peer in self._peers:
            sock = peer.transport.get_extra_info("socket") if peer.transport is not None else None
            out.append(bool(sock is not None and sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)))
        return out

    def send(self, data: bytes) -> None:
        if not self._peers:
            self.stats.no_peer += 1
            return
        for peer in list(self._peers):
            transport = peer.transport
            if transport is None or transport.is_closing() \
                    or transport.get_write_buffer_size() > self.MAX_WRITE_BUFFER:
                self.stats.send_errors += 1
                peer.close()
                continue
            try:
                transport.write(data)
            except (ConnectionError, OSError, RuntimeError):
                self.stats.send_errors += 1
                continue
            self.stats.chunks_out += 1
            self.stats.bytes_out += len(data)

    def close(self) -> None:
        super().close()
        for peer in list(self._peers):
            peer.close()
        if self._server is not None:
            self._server.close()


class SerialTransport(Transport):
    """A serial port through pyserial; a reader thread feeds the queue (pyserial blocks)."""

    def __init__(self, endpoint: Endpoint, queue_chunks: int = DEFAULT_QUEUE_CHUNKS) -> None:
        super().__init__(endpoint, queue_chunks)
        self._port: object = None
        self._thread: threading.Thread | None = None

    async def open(self) -> None:
        try:
            import serial  # type: ignore[import-untyped]
        except ImportError:
            raise ConnectionError("serial links need pyserial: pip install pyserial") from None
        try:
            self._port = serial.Serial(self.endpoint.device, self.endpoint.baud, timeout=0.05)
        except (OSError, ValueError, serial.SerialException) as exc:
            raise ConnectionError(f"{self.endpoint}: cannot open: {exc}") from None
        loop = asyncio.get_running_loop()

        def reader() -> None:
            port = self._port
            while not self._closed:
                try:
                    data = port.read(4096)  # type: ignore[attr-defined]
                except Exception as exc:
                    loop.call_soon_threadsafe(self._fail, exc)
                    return
                if data:
                    loop.call_soon_threadsafe(self._push, bytes(data), False)

        self._thread = threading.Thread(target=reader, name=f"serial {self.endpoint.device}", daemon=True)
        self._thread.start()

    def send(self, data: bytes) -> None:
        try:
            self._port.write(data)  # type: ignore[attr-defined]
        except Exception:
            self.stats.send_errors += 1
            return
        self.stats.chunks_out += 1
        self.stats.bytes_out += len(data)

    def close(self) -> None:
        super().close()
        with contextlib.suppress(Exception):
            self._port.close()  # type: ignore[attr-defined]


def make_transport(endpoint: Endpoint, **kwargs: object) -> Transport:
    if endpoint.scheme == "mem":
        from offboard.mavlink.memory import MemoryTransport

        return MemoryTransport(endpoint, **kwargs)  # type: ignore[arg-type]
    if endpoint.scheme in ("udpin", "udpout"):
        return UdpTransport(endpoint, **kwargs)  # type: ignore[arg-type]
    if endpoint.scheme in ("tcp", "tcpin"):
        return TcpTransport(endpoint, **kwargs)  # type: ignore[arg-type]
    return SerialTransport(endpoint, **kwargs)  # type: ignore[arg-type]
