"""The wall-clock loop's phase lock to the telemetry (offboard/daemon/phase_lock.py)."""

from __future__ import annotations

import math
import random

import pytest

from offboard.daemon.phase_lock import PhaseLock, PhaseLockConfig

OFFSET = PhaseLockConfig().offset_s


def _run(phase_s: float, period_s: float = 0.004, tel_period_s: float | None = None, ticks: int = 400,
         jitter_s: float = 0.0, seed: int = 0) -> tuple[list[float], PhaseLock]:
    """Simulate a loop scheduled every period_s (plus the lock's corrections) against telemetry that
    arrives every tel_period_s from phase_s on; returns the age of the newest sample at each tick."""
    rng = random.Random(seed)
    tp = tel_period_s or period_s
    lock = PhaseLock(period_s)
    t_next, ages = 0.0, []
    for _ in range(ticks):
        tick = t_next + (rng.uniform(0, jitter_s) if jitter_s else 0.0)
        k = math.floor((tick - phase_s) / tp)
        rx = phase_s + k * tp if k >= 0 else math.nan
        ages.append(tick - rx)
        t_next += period_s + lock.correction(tick, rx, k + 1)
    return ages, lock


@pytest.mark.parametrize("phase_s", [0.0001, 0.001, 0.0021, 0.0035, 0.00399])
def test_locks_the_tick_offset_after_the_telemetry_from_any_phase(phase_s: float) -> None:
    ages, lock = _run(phase_s)
    assert lock.locked
    # Converged: every tick of the last half comes offset_s (1.5 ms) after its sample (to 1 µs).
    assert all(abs(a - OFFSET) < 1e-6 for a in ages[200:])


def test_with_jitter_the_age_stays_near_the_offset() -> None:
    ages, lock = _run(0.003, jitter_s=0.0003, seed=3)
    tail = sorted(ages[200:])
    assert lock.locked and tail[-1] < OFFSET + 0.0003 + 0.0003  # offset + jitter + residual phase error


def test_moves_at_most_max_step_per_tick_and_keeps_the_rate() -> None:
    _, lock = _run(0.0039, ticks=5)
    assert abs(lock.total_shift_s) <= 5 * 0.05 * 0.004 + 1e-12
    _ages, lock = _run(0.002, ticks=1000)
    # The loop still runs at its rate: once locked the corrections stop (total shift bounded by one period).
    assert abs(lock.total_shift_s) < 0.004


@pytest.mark.parametrize("tel_period_s", [0.02, 0.008, 0.0045, 0.0041])
def test_no_lock_when_the_telemetry_comes_slower_than_the_loop(tel_period_s: float) -> None:
    _ages, lock = _run(0.001, tel_period_s=tel_period_s)
    assert not lock.locked and lock.total_shift_s == 0.0


def test_faster_telemetry_is_not_locked_to() -> None:
    """Telemetry at twice the loop rate (counted: 2 samples per tick) is not the loop rate: no lock."""
    _ages, lock = _run(0.0013, tel_period_s=0.002)
    assert not lock.locked and lock.total_shift_s == 0.0


def test_no_telemetry_no_correction() -> None:
    lock = PhaseLock(0.004)
    assert all(lock.correction(k * 0.004, math.nan, 0) == 0.0 for k in range(50))


def test_bimodal_arrivals_are_measured_at_their_mean_rate_and_locked() -> None:
    """4 ms telemetry arriving alternately 3.3 and 4.7 ms apart (timer granularity): the rate is
    the mean (4 ms), so it locks, and every tick comes after its sample: ages within offset ± 0.7 ms."""
    period, lock = 0.004, PhaseLock(0.004)
    arrivals = [0.0011 + 0.008 * (k // 2) + (0.0033 if k % 2 else 0.0) for k in range(2000)]
    t_next, ages, j = 0.0, [], -1
    for _ in range(800):
        while j + 1 < len(arrivals) and arrivals[j + 1] <= t_next:
            j += 1
        rx = arrivals[j] if j >= 0 else math.nan
        ages.append(t_next - rx)
        t_next += period + lock.correction(t_next, rx, j + 1)
    assert lock.locked and all(0.0 < a < OFFSET + 0.0008 for a in ages[400:])
