"""Phase lock of the wall-clock control loop to the vehicle's telemetry.

A fixed-rate loop ticking on its own clock sees telemetry that arrives at a random phase of its
period, so the telemetry→setpoint latency is uniform over [0, period) plus jitter (at 250 Hz up to
4 ms of pure waiting). When the telemetry comes at the loop rate (within ``rate_tol``), the loop
instead places its ticks ``offset_s`` after the telemetry arrives: each tick measures the age of
the newest sample, wraps the phase error to (−period/2, period/2] and moves the schedule by
``gain`` × that error, at most ``max_step_frac`` × period per tick (a first-order PLL; the loop
rate stays the configured one, only the phase moves). Telemetry at another rate (e.g. 50 Hz into
a 250 Hz loop) or missing: no correction. Pure arithmetic on times in seconds (``time.monotonic``),
no I/O — the daemon calls :meth:`PhaseLock.correction` once per wall-clock tick.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class PhaseLockConfig:
    offset_s: float = 0.0005  #: wanted time from the telemetry's receipt to the tick, s
    gain: float = 0.3  #: fraction of the phase error corrected per tick
    max_step_frac: float = 0.05  #: largest schedule move per tick, in periods
    rate_tol: float = 0.1  #: lock only when the telemetry interval is within this fraction of the period
    window: int = 16  #: arrival intervals in the median that decides the telemetry rate


class PhaseLock:
    """Computes the schedule correction for one tick (see the module docstring)."""

    def __init__(self, period_s: float, cfg: PhaseLockConfig | None = None) -> None:
        self.period_s = period_s
        self.cfg = cfg or PhaseLockConfig()
        self._rx_prev: float | None = None
        self._intervals: deque[float] = deque(maxlen=self.cfg.window)
        self.locked = False
        #: Sum of the corrections applied (s, + = ticks later), and ticks locked / seen, for the statistics.
        self.total_shift_s = 0.0
        self.locked_ticks = 0
        self.ticks = 0

    def correction(self, tick_s: float, rx_s: float) -> float:
        """Seconds to add to the next scheduled tick time, given this tick's wall time *tick_s* and
        the receipt time *rx_s* of the newest telemetry (NaN: none yet)."""
        p, c = self.period_s, self.cfg
        self.ticks += 1
        if not math.isfinite(rx_s):
            return 0.0
        if self._rx_prev is not None and rx_s > self._rx_prev:
            self._intervals.append(rx_s - self._rx_prev)
        self._rx_prev = rx_s
        if len(self._intervals) < c.window // 2:
            self.locked = False
            return 0.0
        interval = statistics.median(self._intervals)
        age = tick_s - rx_s
        self.locked = abs(interval - p) <= c.rate_tol * p and age < 2.0 * p
        if not self.locked:
            return 0.0
        self.locked_ticks += 1
        err = math.remainder(age - c.offset_s, p)  # (−p/2, p/2]: + = the tick comes too long after
        step = max(-c.max_step_frac * p, min(c.max_step_frac * p, -c.gain * err))
        self.total_shift_s += step
        return step
