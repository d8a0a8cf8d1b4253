"""`reach train --help` says what each field is, in one line, never what a run scored."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = [
    "reach/runs/config.py",
    "reach/agents/config.py",
    "reach/agents/dqn.py",
    "reach/agents/ddpg.py",
    "reach/agents/sac.py",
    "reach/agents/transfer.py",
]


def field_docs(path: Path) -> list[tuple[str, str]]:
    """``(Class.field, docstring)`` of every annotated dataclass field with a docstring."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ClassDef):
            for first, second in zip(node.body, node.body[1:], strict=False):
                if (
                    isinstance(first, ast.AnnAssign)
                    and isinstance(second, ast.Expr)
                    and isinstance(second.value, ast.Constant)
                    and isinstance(second.value.value, str)
                ):
                    found.append((f"{node.name}.{first.target.id}", second.value.value))
    return found


DOCS = [(f"{p}:{name}", doc) for p in CONFIGS for name, doc in field_docs(ROOT / p)]


def test_the_fields_are_found() -> None:
    assert len(DOCS) > 80


@pytest.mark.parametrize(("where", "doc"), DOCS, ids=[w for w, _ in DOCS])
def test_a_field_is_said_in_one_line_without_results(where: str, doc: str) -> None:
    assert "\n" not in doc and len(doc) <= 100, where
    assert not re.search(r"\d\s*%|BENCHMARKS|measured|session", doc), where


def test_the_check_catches_a_result_in_a_docstring(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text('class C:\n    x: int = 1\n    """Gave 86% in a row,\n    then 82%."""\n')
    ((where, doc),) = field_docs(bad)
    assert where == "C.x" and "\n" in doc and re.search(r"\d\s*%", doc)
