"""Tier 3: the report as a person sees it: report.html opened in a real headless Chromium
renders the summary and decodes every figure, with no external resource; a screenshot is
not blank."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.report import ReportConfig, write_report

BROWSER = next(
    (shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None
)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars"]


@pytest.mark.skipif(BROWSER is None, reason="no Chromium (.ci/run installs the system package)")
def test_the_html_report_renders_its_summary_and_every_figure_in_chromium(
    run_dir: Path, tmp_path: Path
) -> None:
    ev = tmp_path / "e.json"
    evaluate_run(EvalConfig(run=run_dir, out=ev, domains="sim,synthetic", episodes=4, progress=False))
    out = write_report(ReportConfig(inputs=(ev,), out=tmp_path / "report"))
    page = out / "report.html"
    html = page.read_text()
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", html)  # self-contained
    figures = html.count("<img ")
    profile = tmp_path / "profile"
    common = [BROWSER, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=10000"]
    dom = subprocess.run(
        [*common, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120
    ).stdout
    assert "<h2>Summary</h2>" in dom and "in-domain success" in dom
    assert f'data-figures="{figures}"' in dom, "not every figure decoded in the browser"
    shot = tmp_path / "shot.png"
    subprocess.run(
        [*common, f"--screenshot={shot}", "--window-size=1200,900", page.as_uri()],
        capture_output=True,
        timeout=120,
    )
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[0] >= 800
    assert float(image.std()) > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # not blank
