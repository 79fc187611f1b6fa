"""In-process MAVLink links: ``mem:NAME``, a bus of the endpoints opened on NAME in this process.

Two objects in one process (the daemon and the bundled mock in ``offboard demo``, a HIL run, a
campaign) need not move their bytes through loopback UDP: a :class:`MemoryTransport` hands every
datagram it sends straight to the receive queue of every other endpoint open on the same name, as
one chunk (``datagram=True``, so the codec reads it as a datagram of whole frames, exactly as it
does a UDP one). The bytes are the same, through the same codec and the same
:class:`~offboard.mavlink.connection.MavConnection`; what is saved is the kernel (two system calls
per datagram), the selector and one event-loop iteration per datagram: the receiver's reader runs
once, on the next iteration, for however many chunks arrived meanwhile
(:meth:`Transport.set_reader`). Order is kept (one queue per receiver, appended in send order); the
queue's bound and its drop counting are those of every transport.

The receiver sees the sender as ``chunk.peer`` = :attr:`MemoryTransport.address`, ``("mem", NAME,
slot)`` with the lowest slot no open endpoint of the name holds (as a port: a vehicle that restarts
on the name comes back at its old address while its peer stays open), so address pinning
(:attr:`MavConnection.accept_peer`) works as on UDP. Names live as
long as an endpoint is open on them; a name in use by endpoints of another flight would join that
flight's bus, so callers take a fresh one (:func:`fresh_name`).
"""

from __future__ import annotations

import itertools
import os

from offboard.mavlink.transport import DEFAULT_QUEUE_CHUNKS, Transport
from offboard.mavlink.url import Endpoint

#: Open endpoints by name, in the order they were opened.
_BUSES: dict[str, list[MemoryTransport]] = {}
_COUNTER = itertools.count(1)


def fresh_name(prefix: str = "link") -> str:
    """A name no endpoint of this process has used (``PREFIX-PID-N``)."""
    return f"{prefix}-{os.getpid()}-{next(_COUNTER)}"


class MemoryTransport(Transport):
    """``mem:NAME``: see the module docstring. Never blocks; a send with nobody else on the bus is
    counted in ``stats.no_peer`` (as UDP without a peer)."""

    def __init__(self, endpoint: Endpoint, queue_chunks: int = DEFAULT_QUEUE_CHUNKS) -> None:
        super().__init__(endpoint, queue_chunks)
        self.name = endpoint.device
        #: What receivers see as ``chunk.peer`` for this endpoint's datagrams (set by :meth:`open`).
        self.address: tuple[str, str, int] = ("mem", self.name, 0)
        self._others: list[MemoryTransport] = []
        self._open = False

    async def open(self) -> None:
        bus = _BUSES.setdefault(self.name, [])
        taken = {other.address[2] for other in bus}
        self.address = ("mem", self.name, next(k for k in itertools.count(1) if k not in taken))
        for other in bus:
            other._others.append(self)
            self._others.append(other)
        bus.append(self)
        self._open = True

    @property
    def has_peer(self) -> bool:
        return bool(self._others)

    @property
    def local_address(self) -> tuple[str, str, int]:
        return self.address

    def send(self, data: bytes) -> None:
        if not self._open or self._closed:
            self.stats.send_errors += 1
            return
        others = self._others
        if not others:
            self.stats.no_peer += 1
            return
        address = self.address
        for other in others:
            other._push(data, True, address)
        self.stats.chunks_out += 1
        self.stats.bytes_out += len(data)

    def close(self) -> None:
        super().close()
        if not self._open:
            return
        self._open = False
        bus = _BUSES.get(self.name, [])
        if self in bus:
            bus.remove(self)
        for other in bus:
            if self in other._others:
                other._others.remove(self)
        self._others = []
        if not bus:
            _BUSES.pop(self.name, None)
