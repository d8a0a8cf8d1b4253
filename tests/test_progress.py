"""Tier 1-3: progress output suits a file: plain lines at an interval, no carriage returns."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

from reach.progress import PlainProgress, progress_bar


def test_plain_progress_prints_lines_with_rate_eta_and_figures() -> None:
    out = io.StringIO()
    bar = PlainProgress(total=100, desc="train", unit="step", interval=0.0, file=out)
    bar.set_postfix(episodes=3, success_100="40%")
    for _ in range(4):
        bar.update(25)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 5 and "\r" not in out.getvalue()
    assert lines[-1].startswith("train: 100/100 step (100%)") and "step/s" in lines[-1]
    assert "episodes=3 success_100=40%" in lines[-1] and "ETA" in lines[1]


def test_a_disabled_bar_says_nothing_and_iterates(capsys) -> None:
    assert list(progress_bar(range(3), disable=True, desc="x", smoothing=0.1)) == [0, 1, 2]
    assert capsys.readouterr().err == ""


def test_a_training_run_logged_to_a_file_holds_plain_lines(tmp_path: Path) -> None:
    log = tmp_path / "train.log"
    argv = [sys.executable, "-m", "reach.cli", "train", "--out", str(tmp_path / "run"), "--steps", "120"]
    argv += ["--image-size", "40", "--eval-every", "60", "--eval-episodes", "1", "--checkpoint-every", "120"]
    argv += ["--dqn.learning-starts", "40", "--dqn.buffer-size", "400", "--dqn.batch-size", "8"]
    with log.open("w") as handle:
        subprocess.run(
            argv,
            stdout=handle,
            stderr=subprocess.STDOUT,
            check=True,
            env={**os.environ, "REACH_PROGRESS_INTERVAL": "0"},
        )
    text = log.read_text()
    assert "\r" not in text
    lines = [line for line in text.splitlines() if line.startswith("train: ")]
    assert lines and lines[-1].startswith("train: 120/120 step (100%)")


def test_quiet_prints_nothing_but_writes_the_files(tmp_path: Path, capsys) -> None:
    from reach.cli import main

    run = tmp_path / "run"
    argv = ["train", "--out", str(run), "--steps", "120", "--image-size", "40", "--eval-every", "60"]
    argv += ["--eval-episodes", "1", "--checkpoint-every", "120", "--dqn.learning-starts", "40"]
    argv += ["--dqn.buffer-size", "400", "--dqn.batch-size", "8", "--quiet"]
    capsys.readouterr()
    assert main(argv) == 0
    assert main(["eval", str(run), "--out", str(tmp_path / "e.json"), "--episodes", "2", "--quiet"]) == 0
    assert main(["record", str(run), "--out", str(tmp_path / "e.rrd"), "--episodes", "1", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    assert (run / "checkpoints" / "latest.pt").exists()
    assert (tmp_path / "e.json").exists() and (tmp_path / "e.rrd").exists()
    # errors still speak
    assert main(["eval", str(run), "--out", "/proc/e.json", "--quiet"]) == 2
    assert capsys.readouterr().err.startswith("reach: error: out: cannot write")
