"""Pretrained policies: the export of a run, loading by name, and each shipped policy scoring
as recorded."""

from __future__ import annotations

import json
import runpy
import shlex
import sys
from pathlib import Path

import pytest
from scipy import stats

import reach.pretrained
from reach.cli import main, parse
from reach.pretrained import PREFIX, available, resolve
from reach.runs.checkpoint import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = available()
EPISODES = 20


def _eval(run: str, out: Path, seed: int, episodes: int, domain: str = "sim") -> dict:
    args = ["eval", run, "--domains", domain, "--episodes", str(episodes), "--seed", str(seed)]
    assert main([*args, "--workers", "1", "--out", str(out), "--quiet"]) == 0
    return json.loads(out.read_text())


def test_a_run_exported_loads_by_name_acts_the_same_and_is_marked_shipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    run, root = tmp_path / "run", tmp_path / "shipped"
    short = "--steps 200 --eval-every 200 --eval-episodes 1 --checkpoint-every 200 --time-limit 0"
    assert main(["train", "dqn-sim", "--out", str(run), *short.split(), "--quiet"]) == 0
    scored = _eval(str(run), tmp_path / "run.json", seed=3, episodes=6)
    script = ROOT / "scripts" / "export_pretrained.py"
    argv = [str(script), str(run), "tiny", "--recipe", "dqn-sim", "--eval", str(tmp_path / "run.json")]
    monkeypatch.setattr(sys, "argv", [*argv, "--overrides", short, "--root", str(root)])
    runpy.run_path(str(script), run_name="__main__")
    monkeypatch.setattr(reach.pretrained, "ROOT", root)

    shipped = available()["tiny"]
    assert shipped.size_bytes < (run / "checkpoints" / "latest.pt").stat().st_size  # weights only
    assert shipped.meta["recorded"]["success_rate"] == scored["domains"]["sim"]["success_rate"]
    assert main(["pretrained"]) == 0
    listing = capsys.readouterr().out
    assert "pretrained:tiny" in listing and shipped.meta["command"] in listing
    parse(shlex.split(shipped.meta["command"])[1:])  # the command it names still parses

    again = _eval("pretrained:tiny", tmp_path / "shipped.json", seed=3, episodes=6)
    assert again["domains"]["sim"]["per_episode"] == scored["domains"]["sim"]["per_episode"]
    # the JSON names the policy, not this install's folder, and the name reads back
    assert (again["run"], again["checkpoint"]) == ("pretrained:tiny", "pretrained:tiny/checkpoints/latest.pt")
    assert load_checkpoint(resolve(again["checkpoint"]))["step"] == again["checkpoint_step"]
    elsewhere = dict(again, run="pretrained:other", checkpoint="pretrained:other/checkpoints/latest.pt")
    (tmp_path / "elsewhere.json").write_text(json.dumps(elsewhere))  # shipped by another install
    assert main(["report", str(tmp_path / "elsewhere.json"), "--out", str(tmp_path / "r2")]) == 0
    assert "shipped pretrained:other" in (tmp_path / "r2" / "report.md").read_text()
    assert main(["report", str(tmp_path / "shipped.json"), "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "report.md").read_text()
    assert "shipped pretrained:tiny" in report and "*shipped*" in report
    assert "`reach record pretrained:tiny --domain sim --episode-seeds " in report  # worst episodes


def test_an_unknown_pretrained_name_is_refused_in_one_line(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    out = tmp_path / "e.json"
    assert main(["eval", "pretrained:no-such", "--domains", "sim", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no-such" in err and err.count("\n") == 0 and not out.exists()
    assert resolve("runs/x") == Path("runs/x")


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_a_shipped_policy_scores_as_recorded(name: str, tmp_path: Path) -> None:
    """A few episodes on other seeds than the recorded ones: the successes lie inside the
    99% binomial interval of the recorded rate for that many episodes."""
    shipped = SHIPPED[name]
    rec = shipped.meta["recorded"]
    assert shipped.size_bytes < 3e6
    assert sum(p.size_bytes for p in SHIPPED.values()) < 6e6  # a few MB for all of them together
    assert load_checkpoint(shipped.path / "checkpoints" / "latest.pt")["step"] == shipped.meta["step"]
    data = _eval(PREFIX + name, tmp_path / "eval.json", rec["seed"] + 1, EPISODES, rec["domain"])
    successes = round(data["domains"][rec["domain"]]["success_rate"] * EPISODES)
    low, high = stats.binom.interval(0.99, EPISODES, rec["success_rate"])
    assert low <= successes <= high, (name, successes, rec["success_rate"])
