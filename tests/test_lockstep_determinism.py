"""Lockstep flights repeat exactly: every timeout, retry, pause and heartbeat of the daemon counts on
the vehicle's clock in lockstep, so a lossy link's seeded faults hit the same frames in every run
(what makes a campaign's `--rerun SEED` fly the same flight)."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.demo import run_demo

LOSSY = ["mock.faults.inbound.loss_pct=20", "mock.faults.outbound.loss_pct=20"]


@pytest.mark.slow
@pytest.mark.parametrize("personality, extra", [("px4", ["mock.faults.inbound.latency_ms=30"]), ("ardupilot", [])])
async def test_two_lossy_lockstep_flights_are_identical(personality: str, extra: list[str]) -> None:
    runs = [await run_demo(personality, sets=[*LOSSY, *extra]) for _ in range(2)]
    a, b = (r.result for r in runs)
    assert runs[0].metrics["ok"] and a.events == b.events and a.modes == b.modes
    # The faults were there, the same in both runs, in both directions.
    c0, c1 = (r.mock.counters for r in runs)
    assert c0.faults_inbound.lost > 100 and c0.faults_outbound.lost > 100
    assert (c0.faults_inbound, c0.faults_outbound) == (c1.faults_inbound, c1.faults_outbound)
    assert a.record.rows.keys() == b.record.rows.keys()
    for key in a.record.rows:
        np.testing.assert_array_equal(np.asarray(a.record.rows[key], float), np.asarray(b.record.rows[key], float),
                                      err_msg=key)
