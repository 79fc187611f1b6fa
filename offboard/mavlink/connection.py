"""An asyncio MAVLink connection in the spirit of MAVSDK-Python.

    async with MavConnection("udpin:0.0.0.0:14540", system_id=1, component_id=191) as conn:
        async for msg in conn.subscribe({"ATTITUDE"}):
            ...
        conn.send(conn.mav.heartbeat_encode(...))

One reader task decodes every chunk and hands each message to the subscriptions that want it.
A subscription is a bounded queue: when a consumer falls behind, its oldest messages are dropped
and counted (``Subscription.dropped``, and in total ``MavConnection.subscription_dropped``), never
buffered without bound. Raw chunks can be tapped
(``on_chunk``) for recording exactly what was received, and ``on_chunk_done`` hooks run once all
of a chunk's messages have been delivered (a whole sample may span several messages). Leaving the
``async with`` block cancels the reader, ends every subscription's iteration and closes the socket.

**Address pinning.** With :attr:`MavConnection.accept_peer` set (the daemon sets it to its vehicle's
UDP address once connected), a datagram from any other address is not decoded: its frames are
counted by :meth:`~offboard.mavlink.codec.MavCodec.drop_other_address` (those claiming an accepted
source in ``stats.other_address_frames``) and dropped, so nobody else on the port can speak as the
vehicle. Byte streams (TCP, serial) have one peer and are not pinned.
"""

from __future__ import annotations

import asyncio
import collections
from collections.abc import AsyncIterator, Callable, Iterable
from typing import Any

from offboard.mavlink.codec import MavCodec, MAVLinkMessage
from offboard.mavlink.transport import Chunk, Transport, make_transport
from offboard.mavlink.url import Endpoint, parse_url


class Subscription:
    """Messages of some types, in arrival order; iterate with ``async for``."""

    def __init__(self, conn: MavConnection, types: frozenset[str] | None,
                 predicate: Callable[[MAVLinkMessage], bool] | None, maxsize: int) -> None:
        self._conn = conn
        self.types = types
        self.predicate = predicate
        self._queue: collections.deque[MAVLinkMessage] = collections.deque()
        self._max = maxsize
        self._event = asyncio.Event()
        self.dropped = 0
        self.closed = False

    def _offer(self, msg: MAVLinkMessage) -> None:
        if self.types is not None and msg.get_type() not in self.types:
            return
        if self.predicate is not None and not self.predicate(msg):
            return
        if len(self._queue) >= self._max:
            self._queue.popleft()
            self.dropped += 1
            self._conn.subscription_dropped += 1
        self._queue.append(msg)
        self._event.set()

    def close(self) -> None:
        self.closed = True
        self._event.set()
        self._conn._subs.discard(self)

    async def get(self, timeout_s: float | None = None) -> MAVLinkMessage:
        """The next message; TimeoutError after *timeout_s* (wall clock); ConnectionError once closed."""
        if self._queue:  # one waiting: what the timed wait below would return at once, without its timer
            return self._queue.popleft()
        async with asyncio.timeout(timeout_s):
            while not self._queue:
                if self.closed:
                    raise ConnectionError("subscription closed")
                self._event.clear()
                await self._event.wait()
        return self._queue.popleft()

    def get_nowait(self) -> MAVLinkMessage | None:
        return self._queue.popleft() if self._queue else None

    def __aiter__(self) -> AsyncIterator[MAVLinkMessage]:
        return self._iterate()

    async def _iterate(self) -> AsyncIterator[MAVLinkMessage]:
        try:
            while True:
                try:
                    yield await self.get()
                except ConnectionError:
                    return
        finally:
            self.close()

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MavConnection:
    """One MAVLink link: a transport, a codec, a reader task and subscriptions."""

    def __init__(self, url: str | Endpoint, system_id: int, component_id: int,
                 remotes: Iterable[tuple[str, int]] = (), queue_chunks: int = 4096) -> None:
        self.endpoint = parse_url(url) if isinstance(url, str) else url
        self.codec = MavCodec(system_id, component_id)
        kwargs: dict[str, Any] = {"queue_chunks": queue_chunks}
        if self.endpoint.scheme in ("udpin", "udpout"):
            kwargs["remotes"] = tuple(remotes)
        self.transport: Transport = make_transport(self.endpoint, **kwargs)
        self._subs: set[Subscription] = set()
        #: Messages dropped by full subscription queues, all subscriptions of this connection.
        self.subscription_dropped = 0
        #: Reading (between :meth:`open` and :meth:`close`, until the transport ends or a hook raised).
        self._reading = False
        #: The exception a hook raised, which ended the reading (None: none).
        self.reader_error: Exception | None = None
        self.on_chunk: list[Callable[[Chunk], None]] = []
        self.on_message: list[Callable[[MAVLinkMessage, Chunk], None]] = []
        self.on_chunk_done: list[Callable[[Chunk], None]] = []
        #: The only UDP sender whose datagrams are decoded (module docstring); None: anyone.
        self.accept_peer: object = None
        #: The chunk being dispatched (its sender, for a predicate that wants to know).
        self.current_chunk: Chunk | None = None
        #: Optional per-direction interceptors (fault injection, shaping). When set, the reader hands
        #: every received chunk to ``rx_interceptor`` instead of :meth:`dispatch`, and :meth:`send`
        #: hands every encoded frame to ``tx_interceptor`` instead of the transport; the interceptor
        #: decides when (and how often) to call :meth:`dispatch` / ``transport.send`` itself.
        self.rx_interceptor: Callable[[Chunk], None] | None = None
        self.tx_interceptor: Callable[[bytes], None] | None = None

    @property
    def mav(self) -> Any:
        """pymavlink's encoder object: ``conn.mav.heartbeat_encode(...)`` builds a message."""
        return self.codec.mav

    async def __aenter__(self) -> MavConnection:
        await self.open()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def open(self) -> None:
        await self.transport.open()
        self._reading = True
        self.transport.set_reader(self._drain)

    async def close(self) -> None:
        if self._reading:
            self._reading = False
            self.transport.set_reader(None)
        for sub in list(self._subs):
            sub.close()
        self.transport.close()

    @property
    def failed(self) -> BaseException | None:
        return self.transport.error

    def _drain(self) -> None:
        """The reader: every chunk waiting, in order (the transport calls it on the loop iteration
        after chunks arrive, once per batch: :meth:`Transport.set_reader`). Once the transport failed
        or closed and nothing waits, every subscription ends; an exception from a hook ends the
        reading (kept in :attr:`reader_error`)."""
        if not self._reading:
            return
        transport = self.transport
        queue = transport._queue
        try:
            while queue:
                chunk = queue.popleft()
                if self.rx_interceptor is not None:
                    self.rx_interceptor(chunk)
                else:
                    self.dispatch(chunk)
        except Exception as exc:
            self._reading = False
            transport.set_reader(None)
            self.reader_error = exc
            return
        except BaseException:
            self._reading = False
            transport.set_reader(None)
            raise
        if transport._closed or transport.error is not None:
            self._reading = False
            transport.set_reader(None)
            for sub in list(self._subs):
                sub.close()

    def from_other_address(self, chunk: Chunk) -> bool:
        """True if *chunk* is a datagram from another address than :attr:`accept_peer`."""
        return self.accept_peer is not None and chunk.datagram and chunk.peer is not None \
            and chunk.peer != self.accept_peer

    def dispatch(self, chunk: Chunk) -> list[MAVLinkMessage]:
        """Decode *chunk* and deliver its messages (also used by tests to inject bytes)."""
        for tap in self.on_chunk:
            tap(chunk)
        if self.from_other_address(chunk):
            self.codec.drop_other_address(chunk.data)
            return []
        self.current_chunk = chunk
        msgs = self.codec.decode(chunk.data, chunk.datagram)
        for msg in msgs:
            for hook in self.on_message:
                hook(msg, chunk)
            for sub in list(self._subs):
                sub._offer(msg)
        for done in self.on_chunk_done:
            done(chunk)
        return msgs

    def subscribe(self, types: Iterable[str] | None = None,
                  predicate: Callable[[MAVLinkMessage], bool] | None = None, maxsize: int = 256) -> Subscription:
        sub = Subscription(self, frozenset(types) if types is not None else None, predicate, maxsize)
        self._subs.add(sub)
        return sub

    def send(self, msg: MAVLinkMessage) -> bytes:
        """Encode and send *msg* now; returns the frame (for recording). Never blocks or raises on I/O."""
        frame = self.codec.encode(msg)
        if self.tx_interceptor is not None:
            self.tx_interceptor(frame)
        else:
            self.transport.send(frame)
        return frame

    async def wait_for(self, types: Iterable[str], predicate: Callable[[MAVLinkMessage], bool] | None = None,
                       timeout_s: float = 5.0) -> MAVLinkMessage:
        """The next message of *types* satisfying *predicate*; TimeoutError after *timeout_s* (wall)."""
        with self.subscribe(types, predicate, maxsize=16) as sub:
            return await sub.get(timeout_s)
