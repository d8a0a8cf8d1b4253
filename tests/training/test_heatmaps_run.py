"""Tier 3: a tiny run of the heatmaps perception network end to end through the CLI (teacher
frames in rooms under the solvability rule, the fit, a checkpoint), its two policies through
``reach eval``, a run with a student and a DAgger round, and a perception checkpoint of
another set-up refused in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from reach.cli import main

TINY = [
    "--agent",
    "transfer",
    "--domain",
    "randomized-broad",
    "--image-size",
    "64",
    "--eval-episodes",
    "2",
    "--pretrain-workers",
    "1",
    "--no-progress",
    "--transfer.network",
    "heatmaps",
    "--transfer.rooms",
    "6",
    "--transfer.frames-per-room",
    "4",
    "--transfer.updates",
    "20",
    "--transfer.batch-size",
    "8",
    "--transfer.dagger-rounds",
    "0",
]


@pytest.fixture(scope="module")
def heatmaps_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("heatmaps") / "run"
    assert main(["train", "--out", str(out), *TINY]) == 0
    return out


def test_a_tiny_heatmaps_run_checkpoints_what_its_weights_were_made_for(heatmaps_run: Path) -> None:
    state = torch.load(heatmaps_run / "checkpoints" / "latest.pt", weights_only=True)["agent_state"]
    assert state["perception"] == {
        "network": "heatmaps",
        "image_size": 64,
        "n_joints": 3,
        "conditioning": "target_color",
    }
    metrics = [json.loads(line) for line in (heatmaps_run / "metrics.jsonl").read_text().splitlines()]
    keys = set().union(*metrics)
    assert {"eval/modular-readings_success_rate", "eval/modular_success_rate", "loss/heatmap"} & keys


@pytest.mark.parametrize("policy", ["modular-readings", "modular", "modular-readings-maps"])
def test_each_policy_of_a_heatmaps_run_evaluates_through_reach_eval(
    heatmaps_run: Path, tmp_path: Path, policy: str
) -> None:
    out = tmp_path / f"{policy}.json"
    args = ["eval", str(heatmaps_run), "--out", str(out), "--domains", "sim,validation-00"]
    assert main([*args, "--episodes", "2", "--policy", policy, "--no-progress"]) == 0
    data = json.loads(out.read_text())
    for entry in data["domains"].values():
        assert len(entry["per_episode"]) == 2 and 0.0 <= entry["success_rate"] <= 1.0
        assert entry["perception"]["target_px"] >= 0


def test_a_heatmaps_student_trains_by_dagger_and_evaluates_through_reach_eval(tmp_path: Path) -> None:
    out = tmp_path / "student"
    student = ["--transfer.student", "--transfer.dagger-rooms", "2", "--transfer.dagger-updates", "5"]
    assert main(["train", "--out", str(out), *TINY[:-1], "1", *student]) == 0
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    keys = set().union(*metrics)
    assert {"eval/student_success_rate", "eval/modular-readings_success_rate", "dagger/round"} <= keys
    state = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["agent_state"]
    assert state["stage"] == 2 and len(state["round_nets"]) == 1
    assert any(k.startswith("action_head.") for k in state["net"])
    result = tmp_path / "student.json"
    args = ["eval", str(out), "--out", str(result), "--domains", "validation-00", "--episodes", "2"]
    assert main([*args, "--policy", "student", "--no-progress"]) == 0
    data = json.loads(result.read_text())
    assert data["policy"] == "student"
    entry = data["domains"]["validation-00"]
    assert len(entry["per_episode"]) == 2 and entry["perception"]["target_px"] >= 0


def test_a_perception_checkpoint_of_another_set_up_is_refused_in_one_line(
    heatmaps_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    def refused(argv: list[str], words: str) -> None:
        capsys.readouterr()
        assert main(argv) != 0
        err = capsys.readouterr().err.strip()
        assert words in err and "Traceback" not in err and "\n" not in err, err

    checkpoint = str(heatmaps_run / "checkpoints" / "latest.pt")
    # another image size whose weights have the very same shapes (80 px: three stages too)
    other = tmp_path / "other"
    assert main(["train", "--out", str(other), *TINY, "--image-size", "80"]) == 0
    argv = [
        "eval",
        str(other),
        "--checkpoint",
        checkpoint,
        "--out",
        str(tmp_path / "e.json"),
        "--no-progress",
    ]
    refused(argv, "image_size 64, run 80")
    # another target conditioning: weights saved without it
    state = torch.load(checkpoint, weights_only=True)
    state["agent_state"]["perception"]["conditioning"] = "none"
    bad = tmp_path / "bad.pt"
    torch.save(state, bad)
    argv = [
        "eval",
        str(heatmaps_run),
        "--checkpoint",
        str(bad),
        "--out",
        str(tmp_path / "f.json"),
        "--no-progress",
    ]
    refused(argv, "conditioning 'none', not 'target_color'")
    refused(["eval", str(heatmaps_run), "--policy", "student", "--out", str(tmp_path / "g.json")], "offers")
    refused(["train", "--out", str(tmp_path / "h"), *TINY[:-1], "1"], "or add --transfer.student")
    assert not (tmp_path / "h").exists()
