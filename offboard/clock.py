"""One clock abstraction for wall-clock time, lockstep simulated time and replay.

Code that waits (control loops, heartbeats, timeouts in simulated time) takes a :class:`Clock`:

* :class:`WallClock` — ``time.monotonic()``; ``sleep_until`` is an asyncio sleep.
* :class:`ManualClock` — time moves only when its owner calls :meth:`ManualClock.advance`: the mock
  vehicle's physics loop (simulated time), the daemon following a lockstep vehicle's timestamps,
  or a replay following a log. ``sleep_until`` wakes exactly when time reaches the deadline, so
  the same code runs unchanged at any speed, deterministically.

Times are seconds on the clock's own epoch (for a vehicle: time since its boot).
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float: ...

    async def sleep_until(self, t_s: float) -> None: ...

    async def sleep(self, dt_s: float) -> None: ...


class WallClock:
    """Monotonic wall-clock time."""

    def now(self) -> float:
        return time.monotonic()

    async def sleep_until(self, t_s: float) -> None:
        delay = t_s - time.monotonic()
        await asyncio.sleep(delay if delay > 0 else 0)

    async def sleep(self, dt_s: float) -> None:
        await asyncio.sleep(dt_s if dt_s > 0 else 0)


class ManualClock:
    """Time that advances only through :meth:`advance` (never backwards)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._t = t0_s
        self._waiters: list[tuple[float, int, asyncio.Future[None]]] = []
        self._seq = itertools.count()

    def now(self) -> float:
        return self._t

    def advance(self, t_s: float) -> None:
        """Move time forward to *t_s* (ignored if earlier) and wake every sleeper now due."""
        if t_s > self._t:
            self._t = t_s
        while self._waiters and self._waiters[0][0] <= self._t:
            _, _, fut = heapq.heappop(self._waiters)
            if not fut.done():
                fut.set_result(None)

    async def sleep_until(self, t_s: float) -> None:
        if t_s <= self._t:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._waiters, (t_s, next(self._seq), fut))
        await fut

    async def sleep(self, dt_s: float) -> None:
        await self.sleep_until(self._t + dt_s)

    @property
    def next_deadline(self) -> float | None:
        """The earliest pending wake-up time, if any (a driver may jump straight to it)."""
        while self._waiters and self._waiters[0][2].done():
            heapq.heappop(self._waiters)
        return self._waiters[0][0] if self._waiters else None
