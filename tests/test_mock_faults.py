"""Link-fault injector: seeded, on the simulated clock, per direction."""

from __future__ import annotations

import random

import pytest

from sitl_mock.config import DirectionFaults, load_mock_config
from sitl_mock.faults import REORDER_MAX_HOLD_US, FaultInjector, flip_bit


def faults(**kw: object) -> DirectionFaults:
    base = dict(loss_pct=0.0, latency_ms=0.0, jitter_ms=0.0, duplicate_pct=0.0, reorder_pct=0.0, corrupt_pct=0.0,
                blackout_s=[])
    base.update(kw)
    return DirectionFaults(**base)  # type: ignore[arg-type]


def run(cfg: DirectionFaults, n: int = 10_000, seed: int = 3, step_us: int = 1000) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    now = [0]
    inj: FaultInjector[int] = FaultInjector(cfg, seed, lambda p: out.append((now[0], p)), lambda p, rng: -p)
    for i in range(n):
        now[0] = i * step_us
        inj.push(i, now[0])
    for extra in range(1000):
        now[0] = n * step_us + extra * step_us
        inj.release(now[0])
    assert inj.pending == 0
    return out


def test_no_faults_is_a_pass_through() -> None:
    assert run(faults(), 100) == [(i * 1000, i) for i in range(100)]


def test_loss_duplicates_corruption_rates_and_seeded_determinism() -> None:
    out = run(faults(loss_pct=10, duplicate_pct=5, corrupt_pct=2))
    assert out == run(faults(loss_pct=10, duplicate_pct=5, corrupt_pct=2))  # same seed, same faults
    assert out != run(faults(loss_pct=10, duplicate_pct=5, corrupt_pct=2), seed=4)
    payloads = [p for _, p in out]
    assert len(set(abs(p) for p in payloads)) == pytest.approx(9000, rel=0.03)  # 10 % lost
    assert len(payloads) - len(set(payloads)) == pytest.approx(0.05 * 9000, rel=0.2)  # 5 % duplicated
    assert sum(1 for p in payloads if p < 0) == pytest.approx(0.02 * 9000, rel=0.3)  # 2 % corrupted


def test_latency_and_jitter_on_the_sim_clock() -> None:
    out = run(faults(latency_ms=20), 100)
    assert all(t == p * 1000 + 20_000 for t, p in out)
    out = run(faults(latency_ms=20, jitter_ms=5), 2000)
    delays = [t - p * 1000 for t, p in out]
    assert min(delays) >= 15_000 and max(delays) <= 25_000 + 1000 and len(out) == 2000


def test_reorder_swaps_with_the_next_packet_and_blackout_drops() -> None:
    out = [p for _, p in run(faults(reorder_pct=100), 4)]
    assert out == [1, 0, 3, 2]
    assert [p for _, p in run(faults(reorder_pct=100), 1)] == [0]  # released after REORDER_MAX_HOLD_US
    assert REORDER_MAX_HOLD_US <= 1_000_000
    out = run(faults(blackout_s=[(0.010, 0.020)]), 30)
    assert [p for _, p in out] == [*range(10), *range(20, 30)]


def test_flip_bit_changes_exactly_one_bit() -> None:
    data = bytes(range(50))
    bad = flip_bit(data, random.Random(1))
    diff = [a ^ b for a, b in zip(data, bad)]
    assert sum(bin(d).count("1") for d in diff) == 1 and diff[0] == 0


def test_config_rejects_bad_windows() -> None:
    from offboard.conf import ConfigError
    with pytest.raises(ConfigError, match="blackout"):
        load_mock_config(sets=["faults.outbound.blackout_s=[[2.0, 1.0]]"])
    with pytest.raises(ConfigError, match="loss_pct"):
        load_mock_config(sets=["faults.inbound.loss_pct=120"])
