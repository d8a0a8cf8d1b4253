"""The evaluation harness: eval JSON schema, worker-count independence, shared seeds,
confidence intervals on known inputs, clear refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reach.cli import main
from reach.eval.harness import EvalConfig, episode_seeds, evaluate_run
from reach.eval.stats import paired_difference, wilson_interval
from reach.runs.checkpoint import load_checkpoint


def test_eval_json_follows_the_design_schema(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "e.json"
    result = evaluate_run(
        EvalConfig(run=run_dir, out=out, domains="sim,synthetic", episodes=3, progress=False)
    )
    data = json.loads(out.read_text())
    assert data == json.loads(json.dumps(result))
    assert {"run", "checkpoint", "seed", "episodes", "domains"} <= set(data)
    assert isinstance(data["run"], str) and isinstance(data["checkpoint"], str)
    assert data["seed"] == 0 and data["episodes"] == 3
    # the step of the checkpoint it scored (docs/ARCHITECTURE.md, eval JSON)
    assert data["checkpoint_step"] == load_checkpoint(Path(data["checkpoint"]))["step"]
    for entry in data["domains"].values():
        assert {"success_rate", "ci95", "final_distance_mean", "steps_mean", "per_episode"} <= set(entry)
        lo, hi = entry["ci95"]
        assert 0.0 <= lo <= entry["success_rate"] <= hi <= 1.0
        assert len(entry["per_episode"]) == 3
        for rec in entry["per_episode"]:
            assert set(rec) == {"episode_seed", "success", "final_distance", "steps", "return"}
            assert isinstance(rec["success"], bool) and isinstance(rec["steps"], int)
    assert set(data["paired"]) == {"sim - synthetic"}


def test_same_results_for_one_and_two_workers(run_dir: Path, tmp_path: Path) -> None:
    common = {"run": run_dir, "domains": "sim,synthetic", "episodes": 12, "progress": False}
    one = evaluate_run(EvalConfig(out=tmp_path / "1.json", workers=1, **common))
    two = evaluate_run(EvalConfig(out=tmp_path / "2.json", workers=2, **common))
    assert one["domains"] == two["domains"] and one["paired"] == two["paired"]


def test_the_same_episode_seeds_in_every_domain(run_dir: Path, tmp_path: Path) -> None:
    data = evaluate_run(
        EvalConfig(
            run=run_dir, out=tmp_path / "e.json", domains="sim,randomized", episodes=4, seed=5, progress=False
        )
    )
    lists = [[r["episode_seed"] for r in e["per_episode"]] for e in data["domains"].values()]
    assert lists[0] == lists[1] == episode_seeds(5, 4)
    assert episode_seeds(5, 4) != episode_seeds(6, 4)


def test_appearance_files_and_noisy_readings_are_domains_of_the_cli(run_dir: Path, tmp_path: Path) -> None:
    """``reach eval`` takes an appearance file and ``readings:WORLD:NOISE`` as domains, on the
    same episodes as the rest; with no reading noise the agent gets the synthetic images."""
    room = tmp_path / "green.toml"
    room.write_text("[colors]\ntarget = [0.1, 0.9, 0.1]\n")
    out = tmp_path / "e.json"
    domains = f"synthetic,readings:realistic,readings:realistic:0.05,{room}"
    assert (
        main(
            [
                "eval",
                str(run_dir),
                "--domains",
                domains,
                "--episodes",
                "3",
                "--no-progress",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    data = json.loads(out.read_text())
    assert list(data["domains"]) == ["synthetic", "readings:realistic", "readings:realistic:0.05", str(room)]
    seeds = {tuple(r["episode_seed"] for r in d["per_episode"]) for d in data["domains"].values()}
    assert seeds == {tuple(episode_seeds(0, 3))}
    assert data["domains"]["readings:realistic"]["per_episode"] == data["domains"]["synthetic"]["per_episode"]


def test_wilson_interval_on_known_inputs() -> None:
    lo, hi = wilson_interval(7, 10)
    assert lo == pytest.approx(0.3968, abs=1e-4) and hi == pytest.approx(0.8922, abs=1e-4)
    lo, hi = wilson_interval(0, 20)
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.1611, abs=1e-4)
    lo, hi = wilson_interval(20, 20)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.8389, abs=1e-4)


def test_paired_difference() -> None:
    a = np.array([1, 1, 0, 1, 0, 1, 1, 1, 0, 1] * 3, dtype=float)
    b = np.array([0, 1, 0, 0, 0, 1, 0, 1, 0, 0] * 3, dtype=float)
    out = paired_difference(a, b, seed=0)
    assert out["mean"] == pytest.approx(0.4)
    lo, hi = out["ci95"]
    assert lo < 0.4 < hi and lo > 0.0
    assert paired_difference(a, b, seed=0) == out
    assert paired_difference(a, a, seed=0) == {"mean": 0.0, "ci95": [0.0, 0.0]}
    with pytest.raises(ValueError, match="equal-length"):
        paired_difference(a, b[:5], seed=0)


def test_bad_inputs_are_refused_clearly(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["eval", str(tmp_path / "nothing"), "--out", str(tmp_path / "e.json")]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert main(["eval", str(run_dir), "--domains", "sim,mars", "--out", str(tmp_path / "e.json")]) == 2
    assert "unknown domain 'mars'" in capsys.readouterr().err
    assert main(["eval", str(run_dir), "--out", str(tmp_path / "e.txt")]) == 2
    assert (
        main(
            ["eval", str(run_dir), "--checkpoint", str(tmp_path / "x.pt"), "--out", str(tmp_path / "e.json")]
        )
        == 2
    )
    assert "checkpoint not found" in capsys.readouterr().err
    assert not (tmp_path / "e.json").exists()


def test_recording_verifies_and_holds_the_expected_entities(
    run_dir: Path, tmp_path: Path, read_recording
) -> None:
    import shutil
    import subprocess

    from reach.eval.record import RecordConfig, record_run

    out = record_run(
        RecordConfig(run=run_dir, out=tmp_path / "r.rrd", domain="readings:realistic", episodes=2)
    )
    entities, _ = read_recording(out)
    expected = {
        "/agent/input",
        "/world/camera",
        "/metrics/distance",
        "/metrics/reward",
        "/metrics/success",
        "/scene/arm",
        "/scene/target",
        "/state/joint_angles/joint1",
        "/state/action/0",
        "/episode/seed",
    }
    assert expected <= entities, expected - entities
    rerun = shutil.which("rerun")
    if rerun is not None:
        proc = subprocess.run(
            [rerun, "rrd", "verify", str(out)],
            capture_output=True,
            text=True,
            timeout=120,
            env={**__import__("os").environ, "RERUN_ANALYTICS": "false"},
        )
        assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size < 2 * 2**20  # JPEG frames: two 100-step episodes stay small


def test_record_refuses_bad_input(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["record", str(run_dir), "--domain", "mars", "--out", str(tmp_path / "r.rrd")]) == 2
    assert "unknown domain" in capsys.readouterr().err
    assert main(["record", str(run_dir), "--out", str(tmp_path / "r.mp4")]) == 2
    assert not (tmp_path / "r.rrd").exists()
