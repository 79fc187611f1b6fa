from __future__ import annotations

import pytest

from offboard.metrics import paper_metrics
from offboard.scenario import load_scenario
from offboard.simulate import simulate


@pytest.fixture(scope="session")
def paper_runs():
    """The paper scenario (30 s at 1 kHz) once per variant, shared by the tests that need it."""
    cache = {}

    def get(variant: str, *sets: str):
        key = (variant, sets)
        if key not in cache:
            res = simulate(load_scenario(sets=[f"controller.variant={variant}", *sets]))
            cache[key] = (res, paper_metrics(res))
        return cache[key]

    return get
