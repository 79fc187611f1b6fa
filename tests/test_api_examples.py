"""The Python API's runnable examples (examples/*.py) flown against the bundled mock, as CI flies them: each
example's flight, imported and awaited (its typed result: landed on request, confirmed, disarmed), and one
run as the script a user runs (its exit code), on the ArduPilot personality."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from offboard.daemon.outcome import HandOver, StopCause

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
API_EXAMPLES = ("takeoff_goto_land", "follow_csv", "fly_waypoints")


def _example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", API_EXAMPLES)
async def test_each_example_flies_to_its_landing_on_the_mock(name: str) -> None:
    module = _example(name)
    args = (module.ELLIPSE, "velocity") if name == "follow_csv" else ()
    res = await module.fly("mock:px4", *args)
    assert res.stop.cause is StopCause.LAND_REQUESTED and res.ok
    assert res.handover == HandOver("AUTO.LAND", confirmed=True, disarmed=True)
    assert res.landed and res.disarmed


def test_an_example_runs_as_a_script_on_ardupilot() -> None:
    proc = subprocess.run([sys.executable, str(EXAMPLES / "takeoff_goto_land.py"), "mock:ardupilot"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
