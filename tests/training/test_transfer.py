"""Tier 3: a tiny sim-to-real run end to end through the CLI (teacher frames, the fit, a
DAgger round, checkpoints), its three policies through ``reach eval``, resume after the last
finished stage, and bad input refused in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from reach.cli import main

TINY = [
    "--agent",
    "transfer",
    "--image-size",
    "48",
    "--eval-episodes",
    "2",
    "--pretrain-workers",
    "1",
    "--no-progress",
    "--transfer.rooms",
    "6",
    "--transfer.frames-per-room",
    "4",
    "--transfer.updates",
    "30",
    "--transfer.batch-size",
    "8",
    "--transfer.dagger-rounds",
    "1",
    "--transfer.dagger-rooms",
    "3",
    "--transfer.dagger-frames",
    "4",
    "--transfer.dagger-updates",
    "20",
    "--transfer.channels",
    "8",
    "16",
    "--transfer.keypoints",
    "8",
    "--transfer.hidden",
    "32",
]


@pytest.fixture(scope="module")
def transfer_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("transfer") / "run"
    assert main(["train", "--out", str(out), *TINY]) == 0
    return out


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_a_tiny_transfer_run_logs_each_stage_and_checkpoints(transfer_run: Path) -> None:
    metrics = _metrics(transfer_run)
    keys = set().union(*metrics)
    assert {"collect/teacher_frames", "collect/dagger1_frames", "dagger/student_success"} <= keys
    assert {"eval/student_success_rate", "eval/modular_success_rate"} <= keys
    teacher = next(m["collect/teacher_frames"] for m in metrics if "collect/teacher_frames" in m)
    assert 6 <= teacher <= 24
    assert (transfer_run / "checkpoints" / "latest.pt").is_file()
    assert json.loads((transfer_run / "config.json").read_text())["agent"] == "transfer"


def _without_timings(run: Path) -> list[dict]:
    return [{k: v for k, v in m.items() if not k.endswith("seconds")} for m in _metrics(run)]


def test_the_same_seed_gives_the_same_run_with_two_render_workers(transfer_run: Path, tmp_path: Path) -> None:
    """Frames, fits and evaluations depend on the seed alone, not on how many workers render
    the frames: a second run with two workers equals the fixture's (one), weight by weight."""
    args = list(TINY)
    args[args.index("--pretrain-workers") + 1] = "2"
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), *args]) == 0
    assert _without_timings(out) == _without_timings(transfer_run)
    nets = [
        torch.load(r / "checkpoints" / "latest.pt", weights_only=True)["agent_state"]["net"]
        for r in (transfer_run, out)
    ]
    assert nets[0].keys() == nets[1].keys()
    for name in nets[0]:
        assert torch.equal(nets[0][name], nets[1][name]), name


@pytest.mark.parametrize("policy", ["student", "modular", "modular-readings"])
def test_each_policy_of_a_transfer_run_evaluates_through_reach_eval(
    transfer_run: Path, tmp_path: Path, policy: str
) -> None:
    out = tmp_path / f"{policy}.json"
    args = ["eval", str(transfer_run), "--out", str(out), "--domains", "sim,realistic"]
    assert main([*args, "--episodes", "2", "--policy", policy, "--no-progress"]) == 0
    data = json.loads(out.read_text())
    for entry in data["domains"].values():
        assert len(entry["per_episode"]) == 2 and 0.0 <= entry["success_rate"] <= 1.0
        perception = entry["perception"]
        assert perception["fingertip_px"] >= 0 and perception["target_m"] >= 0


def test_resume_after_the_last_stage_adds_nothing(transfer_run: Path) -> None:
    before = (transfer_run / "metrics.jsonl").read_text()
    assert main(["train", "--out", str(transfer_run), "--resume", *TINY]) == 0
    after = _metrics(transfer_run)
    # the finished stages are not fitted again: no later update step appears
    assert max(m["step"] for m in after) == max(json.loads(x)["step"] for x in before.splitlines())


def test_bad_transfer_input_is_refused_in_one_line(
    transfer_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    def refused(argv: list[str], words: str) -> None:
        capsys.readouterr()
        assert main(argv) != 0
        err = capsys.readouterr().err.strip()
        assert words in err and "Traceback" not in err, err

    state = tmp_path / "state"
    refused(["train", "--out", str(tmp_path / "a"), *TINY, "--transfer.teacher", str(state)], "holds no run")
    assert not (tmp_path / "a").exists()
    assert (
        main(
            [
                "train",
                "--out",
                str(state),
                "--agent",
                "ddpg",
                "--obs-mode",
                "state",
                "--steps",
                "50",
                "--eval-every",
                "50",
                "--checkpoint-every",
                "50",
                "--eval-episodes",
                "1",
                "--no-progress",
                "--ddpg.learning-starts",
                "20",
                "--ddpg.buffer-size",
                "100",
                "--ddpg.batch-size",
                "8",
            ]
        )
        == 0
    )
    refused(
        ["train", "--out", str(tmp_path / "b"), *TINY, "--transfer.teacher", str(state)], "continuous actions"
    )
    refused(["train", "--out", str(tmp_path / "c"), *TINY, "--frame-stack", "2"], "single pixel frames")
    # a checkpoint of this run scored as another run's (another image size) is refused by name
    other = tmp_path / "other"
    assert (
        main(["train", "--out", str(other), *TINY, "--image-size", "40", "--transfer.dagger-rounds", "0"])
        == 0
    )
    checkpoint = str(transfer_run / "checkpoints" / "latest.pt")
    refused(
        ["eval", str(other), "--checkpoint", checkpoint, "--out", str(tmp_path / "e.json"), "--no-progress"],
        "image_size",
    )
    refused(["eval", str(transfer_run), "--policy", "greedy", "--out", str(tmp_path / "f.json")], "offers")


def test_sigterm_during_a_fit_leaves_a_checkpoint_at_that_batch(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    from reach.runs.checkpoint import load_checkpoint

    out = tmp_path / "run"
    argv = [sys.executable, "-m", "reach.cli", "train", "--out", str(out), *TINY]
    argv[argv.index("--transfer.updates") + 1] = "300"
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    metrics = out / "metrics.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and "collect/teacher" not in (
        metrics.read_text() if metrics.exists() else ""
    ):
        time.sleep(0.05)
    time.sleep(0.5)  # into the fit, which starts once the teacher's frames are in
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "stopped by SIGTERM in fit after batch" in lines[0], err
    state = load_checkpoint(out / "checkpoints" / "latest.pt")
    done = state["agent_state"]["fit"]["done"]
    assert f"after batch {done} of 300" in lines[0] and state["step"] == done >= 1
    assert state["agent_state"]["stage"] == 0
    # --resume goes on from that batch to the end, logging nothing twice
    assert subprocess.run([*argv, "--resume"], capture_output=True, timeout=300).returncode == 0
    state = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert state["agent_state"]["stage"] == 2 and "fit" not in state["agent_state"]
    assert state["step"] == 300 + 20
    records = _metrics(out)
    assert [r["step"] for r in records] == sorted(r["step"] for r in records)
    assert (
        sum("dagger/round" in r for r in records) == 1 and sum("fit/fit_seconds" in r for r in records) == 1
    )
