"""Shared test helper: the optional real logs and recordings in ../shared (skip when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

#: ``../shared`` beside the worktree (the project's checkout): ``logs/`` and ``sitl/`` when present.
SHARED = Path(__file__).resolve().parents[2] / "shared"


def shared_or_skip(path: Path) -> Path:
    """*path* if it exists, else skip the test (../shared is optional: CI runs without it)."""
    if not path.exists():
        pytest.skip(f"{path} not present (../shared is optional)")
    return path
