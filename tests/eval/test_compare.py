"""reach compare: two eval JSONs paired episode by episode."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from reach.cli import main
from reach.eval.compare import CompareConfig, compare, run
from reach.eval.harness import EvalConfig, evaluate_run


@pytest.fixture(scope="module")
def evals(run_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The tiny run evaluated twice on the same episodes and once on other ones."""
    folder = tmp_path_factory.mktemp("compare")
    out = {}
    for name, seed in (("a", 0), ("b", 0), ("other", 1)):
        out[name] = folder / f"{name}.json"
        cfg = EvalConfig(run=run_dir, out=out[name], domains="sim,synthetic", episodes=3, seed=seed)
        evaluate_run(dataclasses.replace(cfg, progress=False))
    return out


def test_a_run_against_itself_differs_by_nothing(evals: dict[str, Path]) -> None:
    diffs = run(CompareConfig(a=evals["a"], b=evals["b"]))["domains"]
    assert list(diffs) == ["sim", "synthetic"]
    for entry in diffs.values():
        assert entry["success_rate"] == {"mean": 0.0, "ci95": [0.0, 0.0]}
        assert entry["final_distance"] == {"mean": 0.0, "ci95": [0.0, 0.0]}


def test_differences_on_known_inputs(evals: dict[str, Path]) -> None:
    a, b = (json.loads(evals[k].read_text()) for k in ("a", "b"))
    for i, success in enumerate((True, True, False)):
        a["domains"]["sim"]["per_episode"][i].update(success=success, final_distance=0.1)
    for i, success in enumerate((False, True, False)):
        b["domains"]["sim"]["per_episode"][i].update(success=success, final_distance=0.4)
    entry = compare(a, b, ["sim"])["sim"]
    assert entry["success_rate"]["mean"] == pytest.approx(1 / 3)
    lo, hi = entry["success_rate"]["ci95"]
    assert 0.0 <= lo <= 1 / 3 <= hi <= 1.0
    assert entry["final_distance"] == {"mean": pytest.approx(-0.3), "ci95": [pytest.approx(-0.3)] * 2}


def test_other_episodes_an_unknown_domain_and_bad_paths_are_refused(
    evals: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(ValueError, match="different episodes"):
        run(CompareConfig(a=evals["a"], b=evals["other"]))
    with pytest.raises(ValueError, match="'realistic' is not in A"):
        run(CompareConfig(a=evals["a"], b=evals["b"], domains="sim,realistic"))
    with pytest.raises(ValueError, match="each domain once"):
        run(CompareConfig(a=evals["a"], b=evals["b"], domains="sim,sim"))
    before = evals["a"].read_bytes()
    assert main(["compare", str(evals["a"]), str(evals["b"]), "--out", str(evals["a"])]) == 2
    assert "is one of the inputs" in capsys.readouterr().err
    assert evals["a"].read_bytes() == before
    bad = tmp_path / "bad.json"
    bad.write_text('{"run": "x"}')
    assert main(["compare", str(bad), str(evals["b"])]) == 2
    assert "not an eval JSON" in capsys.readouterr().err
    out = tmp_path / "diff.json"
    assert main(["compare", str(evals["a"]), str(evals["b"]), "--domains", "sim", "--out", str(out)]) == 0
    assert list(json.loads(out.read_text())["domains"]) == ["sim"]
