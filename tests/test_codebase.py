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
