"""Link faults for one direction of one link: loss, latency + jitter, duplicates, reordering,
corrupted bytes and blackout windows, all on the **simulated** clock and from a seeded RNG.

Why the simulated clock: in lockstep the simulated clock is the only one both ends agree on, so a
latency measured on it delays a packet by the same number of physics steps in every run and the run
stays deterministic; free-running at a speedup it scales with the simulation like PX4 SITL timeouts do.

Per packet, in order: blackout (dropped while ``start <= t < end``) → loss → corruption (one random
bit flipped: the receiver sees a bad CRC) → duplication (a second copy, with its own delay) →
reordering (held back and released right after the next packet) → latency (released once the
simulated clock reaches ``t + latency ± jitter``, never below ``t``). Packets with the same release
time keep their order. **Late duplicates** (``late_duplicate_hz``) come on their own schedule:
every ``1 / late_duplicate_hz`` s of simulated time (inside ``late_duplicate_windows_s``, if given)
one of the packets offered ``age`` to ``age − 1 / late_duplicate_hz`` s earlier
(``late_duplicate_age_s``, the ages in turn; which one, from the seeded generator) is delivered
again at once, as a duplicating or buffering link re-delivers old datagrams from the sender's
address.

The injector is generic over the packet type (``bytes`` outbound, a transport ``Chunk`` inbound);
``deliver`` receives each packet when it is due and ``corrupt`` returns a damaged copy.

:class:`BootClockReset` is a fault of the vehicle's clock rather than of a link: from a simulated
time on, every timestamp since boot the vehicle sends restarts from 0 — what a receiver sees when
the autopilot reboots — while the process, its physics and its lockstep clock run on.
"""

from __future__ import annotations

import bisect
import collections
import heapq
import itertools
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from sitl_mock.config import DirectionFaults

P = TypeVar("P")

#: A packet held back for reordering is released anyway when nothing followed it for this long.
REORDER_MAX_HOLD_US = 100_000


@dataclass
class FaultStats:
    passed: int = 0
    lost: int = 0
    blacked_out: int = 0
    corrupted: int = 0
    duplicated: int = 0
    reordered: int = 0
    delayed: int = 0
    late_duplicated: int = 0


def flip_bit(data: bytes, rng: random.Random) -> bytes:
    """*data* with one random bit inverted (past the first byte, so the frame is still recognised)."""
    if not data:
        return data
    buf = bytearray(data)
    i = rng.randrange(1, len(buf)) if len(buf) > 1 else 0
    buf[i] ^= 1 << rng.randrange(8)
    return bytes(buf)


class FaultInjector(Generic[P]):
    """Applies :class:`~sitl_mock.config.DirectionFaults` to a stream of packets."""

    def __init__(self, cfg: DirectionFaults, seed: int, deliver: Callable[[P], None],
                 corrupt: Callable[[P, random.Random], P]) -> None:
        self.cfg = cfg
        self.active = cfg.active
        self.rng = random.Random(seed)
        self.deliver = deliver
        self._corrupt = corrupt
        self._blackouts_us = [(round(a * 1e6), round(b * 1e6)) for a, b in cfg.blackout_s]
        self._queue: list[tuple[int, int, P]] = []
        self._seq = itertools.count()
        self._held: P | None = None
        self._held_release_us = 0
        self._late_period_us = round(1e6 / cfg.late_duplicate_hz) if cfg.late_duplicate_hz else 0
        self._late_ages_us = [round(a * 1e6) for a in cfg.late_duplicate_age_s]
        self._late_windows_us = [(round(a * 1e6), round(b * 1e6)) for a, b in cfg.late_duplicate_windows_s]
        self._late_next_us: int | None = None
        self._late_count = 0
        #: (time offered, packet) of the last max(late_duplicate_age_s) + one period, oldest first.
        self._history: collections.deque[tuple[int, P]] = collections.deque()
        self.stats = FaultStats()
        if not self.active:
            # Every telemetry frame passes here: without faults, skip straight to delivery.
            self.push = self._pass  # type: ignore[method-assign]

    def _chance(self, pct: float) -> bool:
        return pct > 0.0 and self.rng.random() * 100.0 < pct

    def in_blackout(self, now_us: int) -> bool:
        return any(a <= now_us < b for a, b in self._blackouts_us)

    def _pass(self, packet: P, now_us: int) -> None:
        self.stats.passed += 1
        self.deliver(packet)

    def push(self, packet: P, now_us: int) -> None:
        """Offer one packet at simulated time *now_us*."""
        if not self.active:
            self._pass(packet, now_us)
            return
        cfg = self.cfg
        if self._late_period_us:
            self._late_duplicates(packet, now_us)
        if self._blackouts_us and self.in_blackout(now_us):
            self.stats.blacked_out += 1
            return
        if self._chance(cfg.loss_pct):
            self.stats.lost += 1
            return
        if self._chance(cfg.corrupt_pct):
            packet = self._corrupt(packet, self.rng)
            self.stats.corrupted += 1
        copies = 2 if self._chance(cfg.duplicate_pct) else 1
        self.stats.duplicated += copies - 1
        for _ in range(copies):
            delay = self._delay_us()
            self.stats.delayed += delay > 0
            release = now_us + delay
            if self._held is None and self._chance(cfg.reorder_pct):
                self._held, self._held_release_us = packet, release
                self.stats.reordered += 1
                continue
            self._enqueue(release, packet)
            if self._held is not None:  # the held packet goes right after this one
                held, self._held = self._held, None
                self._enqueue(max(release, self._held_release_us), held)
        self.release(now_us)

    def _late_duplicates(self, packet: P, now_us: int) -> None:
        """Remember *packet*; deliver the late copies due by *now_us* (module docstring)."""
        hist, period = self._history, self._late_period_us
        hist.append((now_us, packet))
        keep_from = now_us - max(self._late_ages_us) - period
        while hist and hist[0][0] < keep_from:
            hist.popleft()
        if self._late_next_us is None:
            self._late_next_us = now_us + period
        while now_us >= self._late_next_us:
            due = self._late_next_us
            self._late_next_us += period
            if self._late_windows_us and not any(a <= due < b for a, b in self._late_windows_us):
                continue
            age = self._late_ages_us[self._late_count % len(self._late_ages_us)]
            self._late_count += 1
            lo = bisect.bisect_left(hist, due - age, key=lambda item: item[0])
            hi = bisect.bisect_left(hist, due - age + period, key=lambda item: item[0])
            if due - age < hist[0][0] or lo >= hi:
                continue  # not that much history yet
            self.stats.late_duplicated += 1
            self.deliver(hist[self.rng.randrange(lo, hi)][1])  # any of that period's packets

    def _delay_us(self) -> int:
        cfg = self.cfg
        if not cfg.latency_ms and not cfg.jitter_ms:
            return 0
        ms = cfg.latency_ms + (self.rng.uniform(-cfg.jitter_ms, cfg.jitter_ms) if cfg.jitter_ms else 0.0)
        return max(0, round(ms * 1000.0))

    def _enqueue(self, release_us: int, packet: P) -> None:
        heapq.heappush(self._queue, (release_us, next(self._seq), packet))

    def release(self, now_us: int) -> None:
        """Deliver every queued packet whose release time has come."""
        if self._held is not None and now_us >= self._held_release_us + REORDER_MAX_HOLD_US:
            held, self._held = self._held, None  # nothing followed it: let it go rather than lose it
            self._enqueue(now_us, held)
        q = self._queue
        while q and q[0][0] <= now_us:
            _, _, packet = heapq.heappop(q)
            self.stats.passed += 1
            self.deliver(packet)

    @property
    def pending(self) -> int:
        return len(self._queue) + (self._held is not None)

    @property
    def next_release_us(self) -> int | None:
        return self._queue[0][0] if self._queue else None


#: ``time_usec`` below this (µs) counts as time since boot; above, it is Unix time and left alone.
_BOOT_USEC_LIMIT = 10**12


class BootClockReset:
    """From simulated time *at_s* on, the ``time_boot_ms`` (and since-boot ``time_usec``) of every
    frame a :class:`~sitl_mock.vehicle.MockVehicle` sends is reported as ``t - at_s``: the vehicle's
    boot clock jumps back to 0 without a restart. Lockstep end-of-frame markers (the clock the
    controller grants, not telemetry) are left alone. ``install(vehicle)`` after the vehicle started;
    ``rewritten`` counts the frames changed."""

    def __init__(self, at_s: float) -> None:
        self.at_us = round(at_s * 1e6)
        self.rewritten = 0
        # pymavlink's ardupilotmega dialect (loaded only here: the vehicle's own is the project's,
        # offboard.mavlink.dialect): what it cannot decode passes unchanged.
        from pymavlink.dialects.v20 import ardupilotmega

        self._mav = ardupilotmega.MAVLink(None)
        self._mav.robust_parsing = True

    def install(self, vehicle: object) -> None:
        for link in vehicle.links:  # type: ignore[attr-defined]
            send = link.send_frame

            def shifted(frame: bytes, _send: Callable[[bytes], None] = send) -> None:
                now_us = vehicle.t_us  # type: ignore[attr-defined]
                _send(self.rewrite(frame, now_us - self.at_us) if now_us >= self.at_us else frame)

            link.send_frame = shifted  # the streams call it per frame; commands' replies through the interceptor
            link.conn.tx_interceptor = shifted

    def rewrite(self, frame: bytes, since_reset_us: int) -> bytes:
        """*frame* (one unsigned MAVLink 2 frame) with its since-boot times replaced (new CRC)."""
        mav = self._mav
        try:
            msg = mav.decode(bytearray(frame))
        except Exception:
            return frame
        changed = False
        if "time_boot_ms" in msg.get_fieldnames():
            msg.time_boot_ms = max(0, since_reset_us // 1000)
            changed = True
        if "time_usec" in msg.get_fieldnames() and 0 < msg.time_usec < _BOOT_USEC_LIMIT:
            msg.time_usec = max(0, since_reset_us)
            changed = True
        if not changed:
            return frame
        self.rewritten += 1
        mav.seq, mav.srcSystem, mav.srcComponent = frame[4], frame[5], frame[6]
        return bytes(msg.pack(mav))
