"""The project installs as a regular wheel: built from the sources, installed into a fresh virtual
environment and run from outside the source tree, `offboard demo` flies the same flight as in the
checkout, and every command finds its YAML defaults (config/, installed as ``offboard._config``)."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main
from offboard.conf import CONFIG_DIR

ROOT = Path(__file__).resolve().parents[1]
#: What the build needs of the checkout: all of it but these top-level entries (and caches), so the build
#: (which writes build/ and *.egg-info beside the sources) leaves the checkout alone.
NOT_SOURCES = {".git", ".venv", ".venv-ci", "runs", "build", "dist", "tests", "docs", ".pytest_cache", ".hypothesis",
               ".mypy_cache", ".ruff_cache"}
#: metrics.json keys measured on the wall clock: they differ from run to run; all others are the flight's own.
WALL_CLOCK_KEYS = {"wall_time_s", "loop_rate_wall_hz", "latency_p50_ms", "latency_p99_ms"}

#: Run in the fresh environment: where everything comes from, and every kind of default loaded by name.
_PROBE = """
import json, sys
from pathlib import Path
import offboard, sitl_mock
from offboard.conf import CONFIG_DIR
from offboard.daemon.config import load_daemon_settings
from offboard.daemon.mission import load_mission
from offboard.hil.campaign import load_campaign, resolve_spec
from offboard.hil.scenario import HIL_DIR, find_scenarios, load_scenario as load_hil
from offboard.scenario import load_scenario
from sitl_mock.config import load_mock_config

loaded = {
    "mock": [load_mock_config(p).vehicle for p in ("px4", "ardupilot")],
    "tuning": load_daemon_settings(sets=["tuning=exact-telemetry"]).tuning,
    "paper": load_scenario().name,
    "missions": [load_mission(p.stem).name for p in sorted((CONFIG_DIR / "missions").glob("*.yaml"))],
    "vehicles": [load_daemon_settings(sets=[f"vehicle={p.stem}"]).controller.model.mass_kg
                 for p in sorted((CONFIG_DIR / "vehicles").glob("*.yaml"))],
    "hil": [load_hil(p).name for p in find_scenarios([p.stem for p in sorted(HIL_DIR.glob("*.yaml"))])],
    "campaign": load_campaign(resolve_spec("robustness-200")).name,
}
files = sorted(str(p.relative_to(CONFIG_DIR)) for p in CONFIG_DIR.rglob("*")
               if p.is_file() and "__pycache__" not in p.parts)
print(json.dumps({"offboard": offboard.__file__, "sitl_mock": sitl_mock.__file__, "config": str(CONFIG_DIR),
                  "sys_path": sys.path, "files": files, "loaded": loaded}))
"""


def _checkout_config_files() -> list[str]:
    root = ROOT / "config"
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


def test_the_editable_install_finds_config_through_the_package() -> None:
    """In the checkout's own (editable) install, config/ is the package offboard._config too."""
    spec = importlib.util.find_spec("offboard._config")
    assert spec is not None and spec.origin is not None, \
        "offboard._config is not importable: reinstall the project (pip install -e .)"
    assert Path(spec.origin).resolve() == (ROOT / "config" / "__init__.py").resolve()
    assert CONFIG_DIR.resolve() == (ROOT / "config").resolve()


def _not_sources(folder: str, names: list[str]) -> set[str]:
    top = Path(folder) == ROOT
    return {n for n in names if n == "__pycache__" or n.endswith((".pyc", ".egg-info")) or (top and n in NOT_SOURCES)}


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """A wheel built from a copy of the sources, installed (without dependencies) into a fresh virtual
    environment whose dependencies (numpy, pymavlink …) come from this test's environment through a .pth
    line, added after the install so pip sees an empty environment. Returns (its bin/, a clean env)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src, dist, venv = tmp / "src", tmp / "dist", tmp / "venv"
    shutil.copytree(ROOT, src, ignore=_not_sources)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", str(dist), str(src)],
                   check=True, capture_output=True, text=True)
    (wheel,) = dist.glob("offboard_ndo_sbc-*.whl")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", "-q", str(wheel)],
                   check=True, capture_output=True, text=True)
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    ours = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (site / "_offboard_test_dependencies.pth").write_text("".join(f"{p}\n" for p in ours))
    (venv / "deps.txt").write_text("".join(f"{p}\n" for p in ours))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["PYTHONNOUSERSITE"] = "1"
    return venv / "bin", env


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_wheel_holds_every_default_and_finds_them_outside_the_checkout(wheel_venv, tmp_path: Path) -> None:
    bin_dir, env = wheel_venv
    venv = bin_dir.parent.resolve()
    r = _run([str(bin_dir / "python"), "-c", _PROBE], tmp_path, env)
    assert r.returncode == 0, r.stderr
    probe = json.loads(r.stdout)
    # The packages and the defaults are the wheel's, in the fresh environment, nothing from the checkout.
    for key in ("offboard", "sitl_mock", "config"):
        assert Path(probe[key]).resolve().is_relative_to(venv), (key, probe[key])
    assert Path(probe["config"]).parts[-2:] == ("offboard", "_config")
    # Of the checkout, only the dependencies' folders of this environment are on the path (it may live there).
    deps = {str(Path(p).resolve()) for p in (bin_dir.parent / "deps.txt").read_text().splitlines()}
    in_checkout = {str(Path(p).resolve()) for p in probe["sys_path"] if p and Path(p).resolve().is_relative_to(ROOT)}
    assert in_checkout <= deps, in_checkout - deps
    # Every file of config/ (any depth, any kind) is in the wheel.
    assert probe["files"] == _checkout_config_files()
    loaded = probe["loaded"]
    assert loaded["mock"] == ["px4-sih-quadx", "ardupilot-sitl-quad"]
    assert loaded["paper"] == "paper" and loaded["tuning"] == "exact-telemetry"
    assert len(loaded["vehicles"]) == len(list((ROOT / "config" / "vehicles").glob("*.yaml"))) >= 4
    assert len(loaded["missions"]) == len(list((ROOT / "config" / "missions").glob("*.yaml")))
    assert len(loaded["hil"]) == len(list((ROOT / "config" / "scenarios" / "hil").glob("*.yaml"))) >= 12
    assert loaded["campaign"] == "robustness-200"
    for cmd in (["offboard", "hil", "run", "--help"], ["sitl-mock", "--help"], ["offboard", "--version"]):
        r = _run([str(bin_dir / cmd[0]), *cmd[1:]], tmp_path, env)
        assert r.returncode == 0, (cmd, r.stderr)
    # A bad mission name lists the installed missions: the error names the wheel's folder.
    r = _run([str(bin_dir / "offboard"), "run", "--mission", "no-such-mission", "--no-record"], tmp_path, env)
    assert r.returncode == 2 and "known: " in r.stderr and str(Path(probe["config"]) / "missions") in r.stderr


@pytest.mark.slow
def test_offboard_demo_from_the_wheel_flies_the_checkouts_flight(wheel_venv, tmp_path: Path) -> None:
    bin_dir, env = wheel_venv
    work = tmp_path / "elsewhere"
    work.mkdir()
    r = _run([str(bin_dir / "offboard"), "demo", "--no-plots", "--out", "demo"], work, env)
    assert r.returncode == 0, r.stdout + r.stderr
    wheel_metrics = json.loads((work / "demo" / "metrics.json").read_text())
    # The reference: the same demo in this process, from the checkout.
    assert main(["demo", "--no-plots", "--out", str(tmp_path / "checkout")]) == 0
    ref = json.loads((tmp_path / "checkout" / "metrics.json").read_text())
    assert ref["ok"] and ref["landed"] and ref["disarmed"] and ref["settle_time_s"] is not None
    assert {k: v for k, v in wheel_metrics.items() if k not in WALL_CLOCK_KEYS} == \
           {k: v for k, v in ref.items() if k not in WALL_CLOCK_KEYS}
    a, b = np.load(work / "demo" / "series.npz"), np.load(tmp_path / "checkout" / "series.npz")
    assert a.files == b.files and len(a.files) > 20
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
