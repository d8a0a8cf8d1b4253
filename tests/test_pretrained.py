"""Pretrained policies shipped in the package: each loads, scores as recorded, stays small."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from scipy import stats

from reach.cli import main, parse
from reach.pretrained import PREFIX, available, resolve
from reach.training.checkpoint import load_checkpoint

SHIPPED = available()
EPISODES = 20
# every recipe whose recorded result a pretrained policy should stand for
EXPECTED = {"dqn-sim"}


def test_the_recorded_recipes_are_shipped_and_small() -> None:
    assert set(SHIPPED) >= EXPECTED
    assert sum(p.size_bytes for p in SHIPPED.values()) < 6e6


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_pretrained_scores_as_recorded(name: str, tmp_path: Path) -> None:
    """A few episodes on other seeds than the recorded ones: the successes lie inside the
    99% binomial interval of the recorded rate for that many episodes."""
    shipped = SHIPPED[name]
    rec = shipped.meta["recorded"]
    out = tmp_path / "eval.json"
    args = ["eval", PREFIX + name, "--domains", rec["domain"], "--episodes", str(EPISODES)]
    assert main([*args, "--seed", str(rec["seed"] + 1), "--workers", "1", "--out", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["checkpoint_step"] == shipped.meta["step"]
    successes = round(data["domains"][rec["domain"]]["success_rate"] * EPISODES)
    low, high = stats.binom.interval(0.99, EPISODES, rec["success_rate"])
    assert low <= successes <= high, (name, successes, rec["success_rate"])
    # a report of it says which rows come from a shipped policy
    assert main(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "report.md").read_text()
    assert f"shipped pretrained:{name}" in report and "*shipped*" in report


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_pretrained_loads_safely_and_names_its_command(name: str) -> None:
    shipped = SHIPPED[name]
    state = load_checkpoint(shipped.path / "checkpoints" / "latest.pt")  # weights_only, verified
    assert state["step"] == shipped.meta["step"]
    words = shlex.split(shipped.meta["command"])
    assert words[:3] == ["reach", "train", shipped.meta["recipe"]]
    parse(words[1:])  # the command it was trained by still parses


def test_pretrained_list_and_unknown_name(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    assert main(["pretrained"]) == 0
    listing = capsys.readouterr().out
    for name, shipped in SHIPPED.items():
        assert PREFIX + name in listing and shipped.meta["command"] in listing
    out = tmp_path / "e.json"
    assert main(["eval", "pretrained:no-such", "--domains", "sim", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no-such" in err and err.count("\n") == 0 and not out.exists()
    assert resolve("runs/x") == Path("runs/x")
