"""mypy (settings in pyproject.toml) is clean on the typed packages: the daemon (offboard/daemon), the trajectories
(offboard/trajectory) and the Python API (offboard/api). Run as
``python -m mypy`` in a subprocess, as a developer would; its cache (.mypy_cache) makes reruns quick."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TYPED = ("offboard/daemon", "offboard/trajectory", "offboard/api")


def test_mypy_is_clean_on_the_typed_packages() -> None:
    pytest.importorskip("mypy")
    proc = subprocess.run([sys.executable, "-m", "mypy", *TYPED], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success: no issues found" in proc.stdout
