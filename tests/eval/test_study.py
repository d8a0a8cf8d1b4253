"""The study runs end to end on tiny sizes, with either agent, and reuses finished work
when started again."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from reach.agents.ddpg import DDPGConfig
from reach.agents.dqn import DQNConfig
from reach.agents.transfer import POLICIES, TransferConfig
from reach.experiments import study
from reach.experiments.study import StudyConfig, run_study

TINY_TRANSFER = TransferConfig(
    rooms=4,
    frames_per_room=3,
    updates=10,
    batch_size=8,
    dagger_rounds=0,
    channels=(8, 8),
    keypoints=6,
    hidden=16,
)


@pytest.mark.parametrize("agent", ["dqn", "ddpg"])
def test_tiny_study_end_to_end_and_rerun_reuses_it(
    tmp_path: Path, agent: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """DQN's study has the sim-to-real arm (evaluated on two rooms here, to stay tiny);
    DDPG's goes without it."""
    monkeypatch.setattr(study, "TRANSFER_EVAL", ("realistic", "unseen-00"))
    small = {"learning_starts": 20, "buffer_size": 200, "batch_size": 8}
    cfg = StudyConfig(
        out=tmp_path / "study",
        agent=agent,
        steps=60,
        episodes=2,
        train_eval_episodes=1,
        workers=1,
        progress=False,
        dqn=DQNConfig(**small),
        ddpg=DDPGConfig(**small),
        transfer_domain="randomized-broad" if agent == "dqn" else "",
        transfer=TINY_TRANSFER,
    )
    evals = run_study(cfg)
    transfer = [f"eval-transfer-s0-{policy}.json" for policy in POLICIES] if agent == "dqn" else []
    assert [p.name for p in evals] == [
        f"eval-{agent}-synthetic-s0.json",
        f"eval-{agent}-randomized-s0.json",
        *transfer,
    ]
    if transfer:
        data = json.loads(evals[2].read_text())
        assert list(data["domains"]) == ["randomized-broad", "realistic", "unseen-00"]
        assert "perception" in data["domains"]["realistic"]
    config = json.loads((cfg.out / f"{agent}-synthetic-s0" / "config.json").read_text())
    assert config["agent"] == agent
    assert config[agent]["batch_size"] == 8
    syn = json.loads(evals[0].read_text())
    assert list(syn["domains"]) == ["synthetic", "sim", "realistic", "readings:realistic"]
    assert "realistic" in json.loads(evals[1].read_text())["domains"]
    assert (cfg.out / "report" / "report.html").is_file()
    stamp = evals[0].stat().st_mtime_ns
    ckpt = (cfg.out / f"{agent}-synthetic-s0" / "checkpoints" / "latest.pt").stat().st_mtime_ns
    recorded = {p: p.stat().st_mtime_ns for p in cfg.out.glob("*-worst-realistic.rrd")}
    assert recorded  # the tiny runs fail on realistic: their worst episodes are recorded
    run_study(cfg)  # everything finished: nothing retrained, re-evaluated or recorded again
    assert evals[0].stat().st_mtime_ns == stamp
    assert {p: p.stat().st_mtime_ns for p in cfg.out.glob("*-worst-realistic.rrd")} == recorded
    assert (cfg.out / f"{agent}-synthetic-s0" / "checkpoints" / "latest.pt").stat().st_mtime_ns == ckpt


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"steps": 0}, "positive"),
        ({"train_eval_episodes": 0}, "positive"),
        ({"agent": "ppo"}, "unknown agent"),
        ({"agent": "ddpg", "ddpg": DDPGConfig(learning_rate=-1.0)}, "learning_rate"),
        ({"randomized_domain": "nowhere"}, "unknown domain 'nowhere'"),
        ({"image_size": 0}, "image_size"),
    ],
)
def test_bad_study_settings_are_refused_before_anything_is_written(
    tmp_path: Path, change: dict, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        run_study(StudyConfig(out=tmp_path / "study", progress=False, **change))
    assert not (tmp_path / "study").exists()


def test_study_reuses_only_what_matches_its_settings(tmp_path: Path) -> None:
    """A finished study run again with more evaluation episodes is evaluated again without
    retraining; with other agent settings it is refused before anything is written; the
    randomized arm trains on the domain and at the image size given."""
    small = {"learning_starts": 20, "buffer_size": 200, "batch_size": 8}
    cfg = StudyConfig(
        out=tmp_path / "study",
        steps=40,
        episodes=2,
        train_eval_episodes=1,
        workers=1,
        progress=False,
        image_size=32,
        randomized_domain="randomized-wide",
        dqn=DQNConfig(**small),
        transfer_domain="",
    )
    evals = run_study(cfg)
    config = json.loads((cfg.out / "dqn-randomized-s0" / "config.json").read_text())
    assert (config["domain"], config["image_size"]) == ("randomized-wide", 32)
    data = json.loads(evals[1].read_text())
    assert list(data["domains"])[:2] == ["randomized-wide", "randomized"]
    assert data["checkpoint_step"] == 40
    ckpt = cfg.out / "dqn-synthetic-s0" / "checkpoints" / "latest.pt"
    trained = ckpt.stat().st_mtime_ns
    rrd = evals[0].with_name(evals[0].stem + "-worst-realistic.rrd")
    recorded = rrd.stat().st_mtime_ns

    run_study(replace(cfg, episodes=3))  # the evaluations again, not the training
    assert json.loads(evals[0].read_text())["episodes"] == 3
    assert ckpt.stat().st_mtime_ns == trained
    assert rrd.stat().st_mtime_ns > recorded  # recorded again from the new evaluation

    stamp = evals[0].stat().st_mtime_ns
    with pytest.raises(ValueError, match="batch-size was 8, now 16"):
        run_study(replace(cfg, dqn=DQNConfig(**{**small, "batch_size": 16})))
    assert evals[0].stat().st_mtime_ns == stamp
    with pytest.raises(ValueError, match="image_size: checkpoint 32, now 64"):
        run_study(replace(cfg, image_size=64))
    assert ckpt.stat().st_mtime_ns == trained

    # killed before its first checkpoint: config.json and no checkpoints; started again
    shutil.rmtree(ckpt.parent)
    run_study(replace(cfg, episodes=3))
    assert ckpt.is_file() and json.loads(evals[0].read_text())["checkpoint_step"] == 40
