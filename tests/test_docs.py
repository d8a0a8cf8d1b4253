"""The ``reach`` commands that README.md, BENCHMARKS.md and the guides give in code blocks
parse as written: every flag exists, takes the value shown, and no required option is missing (a
renamed or removed flag, or one made required, fails here before a reader finds it)."""

from __future__ import annotations

import runpy
import shlex
from pathlib import Path

import pytest

from reach.cli import parse

ROOT = Path(__file__).resolve().parents[1]
# The placeholders the documents use, and what each stands for here.
PLACEHOLDERS = {"RUN": "runs/x", "S": "0", "D": "sim", "CKPT": "runs/x/checkpoints/latest.pt"}


def code_commands(text: str) -> list[tuple[int, str]]:
    """``(line, command)`` for each ``reach ...`` line of a fenced or indented code block,
    with its backslash continuations joined."""
    lines = text.splitlines()
    found, fenced, i = [], False, 0
    while i < len(lines):
        stripped = lines[i].strip()
        if stripped.startswith("```"):
            fenced = not fenced
        elif (fenced or lines[i].startswith("    ")) and stripped.startswith("reach "):
            start, command = i + 1, stripped
            while command.endswith("\\") and i + 1 < len(lines):
                i += 1
                command = command[:-1].rstrip() + " " + lines[i].strip()
            found.append((start, command))
        i += 1
    return found


def argv(command: str) -> list[str]:
    """The command's arguments after ``reach``: comments, an elided ``...`` tail and the
    brackets of optional parts dropped, placeholders filled in."""
    words = [w for w in shlex.split(command, comments=True)[1:] if w != "..."]
    return [PLACEHOLDERS.get(w.strip("[]"), w.strip("[]")) for w in words]


DOCUMENTS = ("README.md", "BENCHMARKS.md", "docs/guide.md", "docs/ARCHITECTURE.md")
DOCS = [(name, line, cmd) for name in DOCUMENTS for line, cmd in code_commands((ROOT / name).read_text())]


def test_the_documents_give_commands() -> None:
    names = {name for name, _, _ in DOCS}
    assert names == {"README.md", "BENCHMARKS.md", "docs/guide.md"}
    assert len(DOCS) >= 30


@pytest.fixture(scope="module")
def results_table() -> dict:
    """scripts/results_table.py's names: it is a script, not part of the package."""
    return runpy.run_path(str(ROOT / "scripts" / "results_table.py"))


def test_readme_results_table_is_the_generated_one(results_table: dict) -> None:
    """README.md's results table is what scripts/results_table.py makes of the eval JSONs."""
    assert results_table["readme_table"]((ROOT / "README.md").read_text()) == results_table["table"]()


def test_every_recipe_is_scored_on_five_seeds_on_held_out_episodes(results_table: dict) -> None:
    """Each named recipe has a results-table row on ``reach eval --seed 100``'s episodes, on
    which no setting was chosen, and each such row covers at least 5 training seeds."""
    from reach.training.recipes import RECIPES

    seeds: dict[str, list[int]] = {}
    for row in results_table["ROWS"]:
        cells = results_table["row_cells"](row)
        if cells[3] == "100":
            seeds.setdefault(row.recipe, []).append(int(cells[4]))
    assert set(RECIPES) <= set(seeds), set(RECIPES) - set(seeds)
    assert {r: min(n) for r, n in seeds.items() if min(n) < 5} == {}


def test_readme_first_training_command_is_a_recipe() -> None:
    from reach.training.recipes import RECIPES

    first = next(cmd for name, _, cmd in DOCS if name == "README.md" and cmd.startswith("reach train "))
    assert shlex.split(first)[2] in RECIPES


def test_no_document_refers_to_a_design_file_outside_the_repository() -> None:
    for path in [ROOT / "README.md", ROOT / "BENCHMARKS.md", *(ROOT / "docs").glob("*.md")]:
        assert "DESIGN.md" not in path.read_text(), path


@pytest.mark.parametrize(("name", "line", "command"), DOCS, ids=[f"{n}:{line}" for n, line, _ in DOCS])
def test_documented_command_parses(name: str, line: int, command: str, capsys: pytest.CaptureFixture) -> None:
    args = argv(command)
    try:
        parse(args)
    except SystemExit as exc:
        err = capsys.readouterr()
        if "--help" in args and exc.code == 0:
            return
        pytest.fail(f"{name}:{line}: `{command}` does not parse (exit {exc.code}):\n{err.out}{err.err}")


def test_a_command_missing_a_required_option_fails_the_check(capsys: pytest.CaptureFixture) -> None:
    """The check can fail: ``reach eval`` without ``--out`` (as BENCHMARKS.md once gave it)."""
    with pytest.raises(SystemExit) as exc:
        parse(argv("reach eval RUN --domains sim --episodes 100"))
    assert exc.value.code == 2
    assert "--out" in capsys.readouterr().err


def test_code_commands_join_continuations_and_skip_prose() -> None:
    text = (
        "Run `reach eval RUN` later.\n\n"
        "    reach train --steps 10 \\\n        --seed S --out runs/a\n\n"
        "```bash\nreach frames --out f.png  # grid\n```\nreach demo\n"
    )
    assert code_commands(text) == [
        (3, "reach train --steps 10 --seed S --out runs/a"),
        (7, "reach frames --out f.png  # grid"),
    ]
    assert argv("reach eval RUN [--checkpoint CKPT] --seed S ...") == [
        "eval",
        "runs/x",
        "--checkpoint",
        "runs/x/checkpoints/latest.pt",
        "--seed",
        "0",
    ]
