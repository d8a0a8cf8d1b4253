"""Tier 1: every name the scripts import from ``reach`` exists, so a renamed or moved
function fails here rather than when a reader runs a script that BENCHMARKS.md cites."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).resolve().parents[1] / "scripts").glob("*.py"))


def reach_imports(path: Path) -> list[tuple[int, str, str | None]]:
    """``(line, module, name)`` for each import of a ``reach`` module in the file, at any
    depth (``name`` is None for ``import reach.x``)."""
    found: list[tuple[int, str, str | None]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "reach":
            found += [(node.lineno, node.module, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name, None) for a in node.names if a.name.split(".")[0] == "reach"]
    return found


def test_the_import_walk_sees_nested_imports(tmp_path: Path) -> None:
    script = tmp_path / "s.py"
    script.write_text("import reach.sim\ndef f():\n    from reach.runs.policy import load_agent, gone\n")
    assert reach_imports(script) == [(1, "reach.sim", None), (3, "reach.runs.policy", "load_agent"),
                                     (3, "reach.runs.policy", "gone")]  # fmt: skip


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_every_reach_name_a_script_imports_exists(script: Path) -> None:
    missing = []
    for line, module, name in reach_imports(script):
        loaded = importlib.import_module(module)
        if name is not None and not hasattr(loaded, name):
            try:  # a submodule imported by name
                importlib.import_module(f"{module}.{name}")
            except ModuleNotFoundError:
                missing.append(f"{script.name}:{line}: {module}.{name}")
    assert not missing, missing
