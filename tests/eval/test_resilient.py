"""Tier 3: ``reach eval`` survives its workers: one killed or stopped is reported by name
within the timeout, the finished episodes are kept, the same command resumes to the result
an uninterrupted evaluation gives; ``--out`` is checked before any episode runs."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from reach.cli import main
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.parallel import Partial

EPISODES, DOMAINS = 100, "sim"  # ten units: work is left for the signalled worker


def _argv(run: Path, out: Path, timeout: float = 600) -> list[str]:
    return [
        sys.executable, "-m", "reach.cli", "eval", str(run), "--out", str(out), "--episodes", str(EPISODES),
        "--domains", DOMAINS, "--workers", "2", "--worker-timeout", str(timeout), "--no-progress",
    ]  # fmt: skip


def _units(partial: Path) -> int:
    return max(0, len(partial.read_text().splitlines()) - 1) if partial.exists() else 0


def _interrupt(
    run: Path, out: Path, signum: int, timeout: float, after: int = 0
) -> tuple[int, str, float, int]:
    """Start the evaluation, send ``signum`` to one worker once a unit more than ``after``
    has finished; the exit code, stderr, seconds from the signal to the exit, the pid."""
    partial = out.with_name(out.name + ".partial.jsonl")
    pipe = subprocess.PIPE
    proc = subprocess.Popen(_argv(run, out, timeout), stdout=pipe, stderr=pipe, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and _units(partial) <= after and proc.poll() is None:
        time.sleep(0.1)
    assert _units(partial) > after, proc.stderr.read() if proc.poll() else "no unit finished"
    workers = [c for c in psutil.Process(proc.pid).children() if "spawn_main" in " ".join(c.cmdline())]
    workers = [w for w in workers if "resource_tracker" not in " ".join(w.cmdline())]
    assert workers
    workers[0].send_signal(signum)
    sent = time.time()
    _, err = proc.communicate(timeout=timeout + 60)
    return proc.returncode, err, time.time() - sent, workers[0].pid


def test_a_killed_then_a_stopped_worker_are_reported_and_the_evaluation_resumes(
    run_dir: Path, tmp_path: Path
) -> None:
    out = tmp_path / "e.json"
    partial = out.with_name(out.name + ".partial.jsonl")
    kept = 0
    for signum, words in ((signal.SIGKILL, "died"), (signal.SIGSTOP, "no progress")):
        code, err, seconds, pid = _interrupt(run_dir, out, signum, timeout=20, after=kept)
        lines = err.strip().splitlines()
        assert code == 1 and len(lines) == 1, err
        assert f"pid {pid}" in lines[0] and words in lines[0] and str(partial) in lines[0], err
        assert seconds < 20 + 20
        assert not out.exists() and _units(partial) > kept  # what finished is kept, each time
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
        kept = _units(partial)
    again = subprocess.run(_argv(run_dir, out), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"resuming from {partial.name}" in again.stdout
    assert not partial.exists()
    cfg = EvalConfig(
        run=run_dir, out=tmp_path / "whole.json", domains=DOMAINS, episodes=EPISODES, progress=False
    )
    whole = evaluate_run(cfg)  # uninterrupted, in this process, one worker
    resumed = json.loads(out.read_text())
    assert resumed["domains"] == json.loads(json.dumps(whole["domains"]))
    assert resumed["paired"] == json.loads(json.dumps(whole["paired"]))


@pytest.mark.parametrize("out", ["/proc/eval.json", "/dev/null/eval.json"])
def test_an_unwritable_out_is_refused_before_any_episode(
    run_dir: Path, out: str, capsys: pytest.CaptureFixture
) -> None:
    capsys.readouterr()
    started = time.time()
    assert main(["eval", str(run_dir), "--out", out, "--episodes", "50", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("reach: error: out: cannot write under") and len(err.splitlines()) == 1, err
    assert time.time() - started < 5  # refused, not evaluated


def test_a_partial_evaluation_of_other_settings_is_refused_not_overwritten(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "e.json"
    partial = out.with_name(out.name + ".partial.jsonl")
    argv = ["eval", str(run_dir), "--out", str(out), "--episodes", "3", "--no-progress"]
    assert main([*argv, "--seed", "1"]) == 0
    foreign = Partial(partial, {"run": "other", "seed": 1}, 1)
    foreign.add(0, [{"episode_seed": 1}])
    before = partial.read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "holds a partial evaluation with other" in err and "run" in err and len(err.splitlines()) == 1
    assert partial.read_bytes() == before


def test_partial_keeps_whole_units_and_skips_a_cut_line(tmp_path: Path) -> None:
    path = tmp_path / "p.jsonl"
    identity = {"run": "r", "seed": 0}
    partial = Partial(path, identity, 3)
    partial.add(2, [{"a": 1}])
    partial.add(0, [{"a": 0}])
    with path.open("a") as handle:
        handle.write('{"unit": 1, "reco')  # a write cut by a kill
    assert Partial(path, identity, 3).load() == {2: [{"a": 1}], 0: [{"a": 0}]}
    with pytest.raises(FileExistsError, match="other seed"):
        Partial(path, {"run": "r", "seed": 1}, 3).load()
