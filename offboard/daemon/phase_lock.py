"""Phase lock of the wall-clock control loop to the vehicle's telemetry.

A fixed-rate loop ticking on its own clock sees telemetry that arrives at a random phase of its
period, so the telemetry→setpoint latency is uniform over [0, period) plus jitter (at 250 Hz up to
4 ms of pure waiting). When the telemetry comes at the loop rate (within ``rate_tol``), the loop
instead places its ticks ``offset_s`` after the telemetry arrives: each tick measures the age of
the newest sample and the arrival phase (circular mean of the receipt times modulo the period),
wraps the phase error to (−period/2, period/2] and moves the schedule by
``gain`` × that error, at most ``max_step_frac`` × period per tick (a first-order PLL; the loop
rate stays the configured one, only the phase moves). Telemetry at another rate (e.g. 50 Hz into
a 250 Hz loop) or missing: no correction. Pure arithmetic on times in seconds (``time.monotonic``),
no I/O — the daemon calls :meth:`PhaseLock.correction` once per wall-clock tick.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class PhaseLockConfig:
    #: Wanted time from the telemetry's receipt to the tick, s: more than the telemetry's own arrival
    #: jitter (±0.6 ms from the mock, whose 1 ms timer granularity makes 4 ms intervals of 3.3 / 4.4 ms),
    #: or a tick that comes just before a late sample waits a whole period with the old one.
    offset_s: float = 0.0015
    gain: float = 0.3  #: fraction of the phase error corrected per tick
    max_step_frac: float = 0.05  #: largest schedule move per tick, in periods
    rate_tol: float = 0.02  #: lock only when the telemetry interval is within this fraction of the period
    phase_window: int = 8  #: newest receipt times whose circular mean is the arrival phase
    window: int = 32  #: ticks with a new sample over which the telemetry rate is measured


class PhaseLock:
    """Computes the schedule correction for one tick (see the module docstring)."""

    def __init__(self, period_s: float, cfg: PhaseLockConfig | None = None) -> None:
        self.period_s = period_s
        self.cfg = cfg or PhaseLockConfig()
        self._seen: deque[tuple[float, int]] = deque(maxlen=self.cfg.window)  # (rx time, sample count)
        self.locked = False
        #: Sum of the corrections applied (s, + = ticks later), and ticks locked / seen, for the statistics.
        self.total_shift_s = 0.0
        self.locked_ticks = 0
        self.ticks = 0

    def correction(self, tick_s: float, rx_s: float, samples: int) -> float:
        """Seconds to add to the next scheduled tick time, given this tick's wall time *tick_s*, the
        receipt time *rx_s* of the newest telemetry (NaN / −inf: none yet) and *samples*, how many
        telemetry samples have been received in all (the rate is measured from it: a tick sees only
        the newest sample, and two may arrive between ticks)."""
        p, c = self.period_s, self.cfg
        self.ticks += 1
        if not math.isfinite(rx_s):
            return 0.0
        if self._seen and samples < self._seen[-1][1]:
            self._seen.clear()  # the counts restarted (the vehicle rebooted)
        if not self._seen or rx_s > self._seen[-1][0]:
            self._seen.append((rx_s, samples))
        (rx0, n0), (rx1, n1) = self._seen[0], self._seen[-1]
        if len(self._seen) < c.window // 2 or n1 <= n0:
            self.locked = False
            return 0.0
        interval = (rx1 - rx0) / (n1 - n0)
        self.locked = abs(interval - p) <= c.rate_tol * p and tick_s - rx_s < 2.0 * p
        if not self.locked:
            return 0.0
        self.locked_ticks += 1
        # The arrival phase: the circular mean of the receipt times modulo the period over the window
        # (jittery arrivals, e.g. 3.3 / 4.7 ms apart, have one phase, where single ages alternate).
        w = 2.0 * math.pi / p
        recent = [r for r, _ in list(self._seen)[-c.phase_window:]]
        sx = sum(math.cos(w * math.fmod(r, p)) for r in recent)
        sy = sum(math.sin(w * math.fmod(r, p)) for r in recent)
        arrival = math.atan2(sy, sx) / w
        err = math.remainder(tick_s - arrival - c.offset_s, p)  # (−p/2, p/2]: + = the tick comes too late
        step = max(-c.max_step_frac * p, min(c.max_step_frac * p, -c.gain * err))
        self.total_shift_s += step
        return step
