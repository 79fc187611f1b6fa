"""Layers: the control core stays pure (no asyncio, sockets, pymavlink, files or clock reads); the mock
vehicle uses only the shared foundation of offboard, never a control law; vehicle ↔ personalities one way."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import offboard.control
import sitl_mock

FORBIDDEN_MODULES = {"asyncio", "socket", "pymavlink", "time", "datetime", "os", "io", "pathlib", "yaml",
                     "mcap", "sitl_mock", "threading", "select", "selectors"}
FORBIDDEN_CALLS = {"open", "print", "input"}


def test_control_core_imports_and_calls() -> None:
    root = Path(offboard.control.__file__).parent
    files = sorted(root.glob("*.py"))
    assert len(files) >= 8
    for path in files:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                names = []
            for name in names:
                assert name.split(".")[0] not in FORBIDDEN_MODULES, f"{path.name} imports {name}"
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in FORBIDDEN_CALLS, f"{path.name} calls {node.func.id}()"


# ----------------------------------------------------------------------------------------- the mock
#: The project's control laws and what builds or configures them: the mock never imports these
#: (its autopilot has its own control, sitl_mock.position_control), so retuning a law cannot change
#: how the mock flies.
LAW_MODULES = {"offboard.control.pid", "offboard.control.ndo_sbc", "offboard.control.sliding",
               "offboard.control.ndo", "offboard.control.config", "offboard.control.factory",
               "offboard.control.filters", "offboard.control.thrust_model", "offboard.control.thrust_vector",
               "offboard.scenario", "offboard.simulate", "offboard.paper_run"}
#: What the mock may import from offboard: the shared foundation.
FOUNDATION = ("offboard.conf", "offboard.frames", "offboard.clock", "offboard.vehicle", "offboard.control.types",
              "offboard.mavlink", "offboard.recording")


def _imports(path: Path, runtime_only: bool = False) -> list[str]:
    """Every module *path* imports (function bodies included; TYPE_CHECKING blocks too unless *runtime_only*)."""
    out = []
    tree = ast.parse(path.read_text(), str(path))
    if runtime_only:
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
                node.body = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            base = node.module or ""
            out.append(base)
            out += [f"{base}.{a.name}" for a in node.names]  # `from offboard.control import pid`
    return out


def _mock_files() -> list[Path]:
    files = sorted(Path(sitl_mock.__file__).parent.glob("*.py"))
    assert len(files) >= 15
    return files


def test_mock_imports_no_control_law() -> None:
    for path in _mock_files():
        for name in _imports(path):
            assert name not in LAW_MODULES, f"sitl_mock/{path.name} imports the law module {name}"
            assert name != "offboard.control", f"sitl_mock/{path.name} imports offboard.control (loads the laws)"


def test_mock_imports_only_the_foundation_from_offboard() -> None:
    for path in _mock_files():
        if path.name.startswith("bench_"):
            continue  # benchmarks drive the daemon and the metrics; they are not the vehicle
        for name in _imports(path):
            if name.split(".")[0] == "offboard" and name != "offboard":
                assert name.startswith(FOUNDATION), f"sitl_mock/{path.name} imports {name}, not the foundation"


def test_mock_vehicle_loads_no_law_at_run_time() -> None:
    """Importing the mock (vehicle, both personalities, CLI) loads none of the laws, even indirectly."""
    code = ("import sys, sitl_mock.vehicle, sitl_mock.cli, sitl_mock.px4, sitl_mock.ardupilot\n"
            f"print(sorted(m for m in sys.modules if m in {sorted(LAW_MODULES)!r}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", f"the mock loads law modules: {out.strip()}"


def test_vehicle_and_personalities_depend_one_way() -> None:
    """vehicle.py → personality.py ← autopilot/px4/ardupilot: no import between the two sides."""
    root = Path(sitl_mock.__file__).parent
    vehicle = _imports(root / "vehicle.py")
    for name in ("sitl_mock.px4", "sitl_mock.ardupilot", "sitl_mock.autopilot"):
        assert not any(n == name or n.startswith(name + ".") for n in vehicle), f"vehicle.py imports {name}"
    for side in ("autopilot.py", "px4.py", "ardupilot.py", "personality.py", "guidance.py", "position_control.py"):
        names = _imports(root / side)
        assert not any(n == "sitl_mock.vehicle" or n.startswith("sitl_mock.vehicle.") for n in names), \
            f"{side} imports sitl_mock.vehicle"


# ----------------------------------------------------------------------------------- offboard run
#: What `offboard run` against a URL never loads: the mock and the paper's simulator (its plant,
#: scenarios and runner), the demo and the figures.
NOT_ON_THE_RUN_PATH = ("sitl_mock", "offboard.simulate", "offboard.scenario", "offboard.paper_run", "offboard.demo",
                       "offboard.plots", "matplotlib")
#: Loaded by `offboard run` for its parser, they dispatch the other commands, whose imports sit in their
#: functions (`offboard demo` → offboard.demo …).
DISPATCHERS = ("offboard.cli", "offboard.hil.cli")

_RUN_PATH = """
import json, sys
import offboard.daemon.runner as runner

seen = {}

async def no_flight(settings, mission, url, record=None, reference=None):  # all of `offboard run` but the flight
    seen.update(mission=mission.name, url=url, variant=settings.controller.variant, record=record,
                reference=reference)
    return 0

runner.run_daemon = no_flight
from offboard.cli import main

code = main(["run", "--connect", "udpin:127.0.0.1:14540", "--mission", "figure8", "--no-record"])
files = {m: getattr(mod, "__file__", None) for m, mod in sorted(sys.modules.items())}
print(json.dumps({"code": code, "seen": seen, "modules": files}))
"""


def _on_the_run_path() -> dict[str, str | None]:
    """The modules a fresh interpreter has loaded after `offboard run --connect URL --mission figure8`, its
    settings and mission loaded, up to the flight (`run_daemon` stubbed)."""
    out = subprocess.run([sys.executable, "-c", _RUN_PATH], capture_output=True, text=True, check=True).stdout
    report = json.loads(out.strip().splitlines()[-1])
    assert report["code"] == 0
    assert report["seen"] == {"mission": "figure8", "url": "udpin:127.0.0.1:14540", "variant": "robust",
                              "record": None, "reference": None}
    return report["modules"]


def _forbidden(name: str) -> bool:
    return any(name == f or name.startswith(f + ".") for f in NOT_ON_THE_RUN_PATH)


def test_offboard_run_loads_no_mock_and_no_paper_simulator() -> None:
    modules = _on_the_run_path()
    assert "offboard.daemon.daemon" in modules and "offboard.control.ndo_sbc" in modules  # it did load the daemon
    assert [m for m in modules if _forbidden(m)] == []
    # Nor will the flight: no module it loaded imports one of those, even in a function body.
    for name, file in modules.items():
        if name.split(".")[0] != "offboard" or name in DISPATCHERS or file is None:
            continue
        bad = [n for n in _imports(Path(file), runtime_only=True) if _forbidden(n)]
        assert not bad, f"{name} (loaded by offboard run) imports {bad}"


# ------------------------------------------------------------------------------------- the Python API
_API_URL_PATH = """
import json, sys
import offboard
after_import = sorted(m for m in sys.modules if m.startswith(("offboard.", "numpy", "sitl_mock", "yaml")))
vehicle = offboard.connect("udpin://127.0.0.1:14540")  # the settings loaded and checked, nothing opened
files = {m: getattr(mod, "__file__", None) for m, mod in sorted(sys.modules.items())}
print(json.dumps({"after_import": after_import, "vehicle": type(vehicle).__name__, "modules": files}))
"""


def test_import_offboard_is_light_and_an_api_url_flight_loads_no_mock() -> None:
    """``import offboard`` loads nothing but the package (``offboard.connect``, ``offboard.Trajectory`` are lazy);
    ``offboard.connect(URL)`` loads the daemon and nothing of the mock (only ``mock:`` URLs load
    offboard.api.mock, the API's one module that imports sitl_mock), nor will the flight."""
    out = subprocess.run([sys.executable, "-c", _API_URL_PATH], capture_output=True, text=True, check=True).stdout
    report = json.loads(out.strip().splitlines()[-1])
    assert report["after_import"] == [] and report["vehicle"] == "Vehicle"
    modules = report["modules"]
    assert "offboard.api.vehicle" in modules and "offboard.daemon.daemon" in modules
    assert "offboard.api.mock" not in modules
    assert [m for m in modules if _forbidden(m)] == []
    for name, file in modules.items():
        if name.split(".")[0] != "offboard" or name in DISPATCHERS or file is None:
            continue
        bad = [n for n in _imports(Path(file), runtime_only=True)
               if _forbidden(n) or (n.startswith("offboard.api.mock") and name != "offboard.api.connect")]
        assert not bad, f"{name} (loaded by offboard.connect(URL)) imports {bad}"
