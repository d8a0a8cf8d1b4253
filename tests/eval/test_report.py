"""reach report: every section and figure from a tiny run; bad inputs named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from reach.cli import main
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.report import ReportConfig, write_report


def test_report_has_every_section_and_figure(run_dir: Path, tmp_path: Path) -> None:
    ev = tmp_path / "e.json"
    evaluate_run(EvalConfig(run=run_dir, out=ev, domains="sim,synthetic", episodes=4, progress=False))
    out = write_report(ReportConfig(inputs=(ev,), out=tmp_path / "report"))
    md = (out / "report.md").read_text()
    for section in (
        "## Transfer matrix",
        "## Learning curves",
        "## Final distance per domain",
        "## Example frames per evaluation domain",
        "## Worst episodes",
    ):
        assert section in md
    assert "| dqn on sim (seed 0) |" in md
    for fig in ("transfer_matrix.png", "learning_curves.png", "final_distance.png", "frames.png"):
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 4 and "<table>" in page
    assert 'src="transfer_matrix.png' not in page  # self-contained


def test_report_names_missing_and_malformed_inputs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["report", str(tmp_path / "missing.json"), "--out", str(tmp_path / "r")]) == 2
    assert "missing.json" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["report", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "bad.json is not valid JSON" in capsys.readouterr().err
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"run": "x", "seed": 0}))
    assert main(["report", str(partial), "--out", str(tmp_path / "r")]) == 2
    assert "missing checkpoint, domains, episodes" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
