"""The shape of the code itself: short functions in ``reach/`` and no work-log references
(issue numbers) in code or comments."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_BODY = 60
"""The longest function body allowed in ``reach/``, in lines (docstring included)."""
ISSUE = re.compile(r"\bissues? \d+\b", re.IGNORECASE)


def long_functions(source: str, limit: int = MAX_BODY) -> list[tuple[str, int]]:
    """``(name, lines)`` of each function in ``source`` whose body is over ``limit`` lines."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = node.end_lineno - node.body[0].lineno + 1
            if lines > limit:
                found.append((node.name, lines))
    return found


def test_the_check_finds_a_long_function() -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_BODY + 1))
    assert long_functions(f"def f():\n{body}\ndef g():\n    return 1\n") == [("f", MAX_BODY + 1)]


def test_no_function_body_in_reach_is_over_the_limit() -> None:
    found = {
        f"{path.relative_to(ROOT)}:{name}": lines
        for path in sorted((ROOT / "reach").rglob("*.py"))
        for name, lines in long_functions(path.read_text(encoding="utf-8"))
    }
    assert found == {}


def test_no_code_or_comment_cites_an_issue_number() -> None:
    assert ISSUE.search("as measured in issue 4") and not ISSUE.search("the issues it raises")
    cited = [
        f"{path.relative_to(ROOT)}:{i}"
        for folder in ("reach", "scripts", "tests")
        for path in sorted((ROOT / folder).rglob("*.py"))
        if path.name != "test_codebase.py"
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if ISSUE.search(line)
    ]
    assert cited == []


UTILITIES = {"io", "cores", "lifetime", "progress", "recording", "pretrained", "__init__"}
"""Modules any package may import."""
LAYERS = (
    ("sim",),
    ("vision",),
    ("agents",),
    ("runs",),
    ("training", "eval"),
    ("experiments", "bench", "classic"),
    ("cli",),
)
"""The packages of reach/, lowest first (docs/ARCHITECTURE.md, "Layers"): a package imports
only those on lower floors; the orchestrators (experiments: study, sweep, demo; bench, classic) also each
other."""
SIDE_BY_SIDE = {"training", "eval"}
"""Packages of one floor that import neither each other."""


def package_imports(path: Path) -> set[str]:
    """The packages of reach that a file imports (at the top or inside a function)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else []
        names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
        for name in names:
            parts = name.split(".")
            if parts[0] == "reach":
                found.add(parts[1] if len(parts) > 1 else "__init__")
    return found


def floor(package: str) -> int | None:
    return next((i for i, names in enumerate(LAYERS) if package in names), None)


def climbs(root: Path) -> list[str]:
    """``file -> package`` for every import of a package on a higher floor, or between
    training and eval."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).parts
        here = floor(parts[0].removesuffix(".py"))
        for package in package_imports(path) - UTILITIES:
            there = floor(package)
            apart = {parts[0], package} == SIDE_BY_SIDE
            if here is not None and there is not None and (there > here or apart):
                bad.append(f"{path.relative_to(root)} -> {package}")
    return bad


def test_every_package_of_reach_is_on_a_floor() -> None:
    packages = {
        p.name.removesuffix(".py") for p in (ROOT / "reach").iterdir() if p.suffix == ".py" or p.is_dir()
    }
    packages -= {"__pycache__"}
    assert packages - UTILITIES - {name for names in LAYERS for name in names} == set()


def test_no_import_climbs_a_floor(tmp_path: Path) -> None:
    assert climbs(ROOT / "reach") == []
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "env.py").write_text("def f():\n    from reach.vision.domains import make_renderer\n")
    (tmp_path / "training").mkdir()
    (tmp_path / "training" / "loop.py").write_text("from reach.eval.harness import run_chunk\n")
    assert climbs(tmp_path) == ["sim/env.py -> vision", "training/loop.py -> eval"]  # the check can fail
