"""The control core stays pure: no asyncio, sockets, pymavlink, files or clock reads."""

from __future__ import annotations

import ast
from pathlib import Path

import offboard.control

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
