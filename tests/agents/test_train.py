"""Tier 3: tiny end-to-end training runs, checkpoints, resume, bad hyperparameters."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
import pytest
import torch

import reach.training.loop as loop_module
import reach.training.pretrain as pretrain_module
from reach.agents.aux import aux_dim, aux_labels
from reach.agents.ddpg import DDPG, DDPGConfig
from reach.agents.dqn import DQN, DQNConfig
from reach.agents.sac import SACConfig
from reach.cli import main
from reach.runs.checkpoint import CheckpointError, load_checkpoint
from reach.runs.rundir import migrate
from reach.sim import make_env
from reach.training import RunDir, TrainConfig, train
from reach.training.resume import check_agent_hyperparameters, prepare_run

TINY_DQN = DQNConfig(learning_starts=50, buffer_size=600, batch_size=16, target_update_interval=50)
TINY_DDPG = DDPGConfig(learning_starts=50, buffer_size=600, batch_size=16, feature_dim=16, hidden=32)
TINY_SAC = SACConfig(learning_starts=50, buffer_size=600, batch_size=16, feature_dim=16, hidden=32)


def _cfg(tmp_path: Path, agent: str = "dqn", **kw: object) -> TrainConfig:
    base = {
        "out": tmp_path / "run",
        "agent": agent,
        "steps": 160,
        "image_size": 40,
        "eval_every": 80,
        "eval_episodes": 2,
        "checkpoint_every": 80,
        "progress": False,
        "dqn": TINY_DQN,
        "ddpg": TINY_DDPG,
        "sac": TINY_SAC,
    }
    return TrainConfig(**{**base, **kw})


@pytest.mark.parametrize("agent", ["dqn", "ddpg", "sac"])
def test_tiny_run_writes_the_run_directory(tmp_path: Path, agent: str, read_recording) -> None:
    cfg = _cfg(tmp_path, agent)
    last = train(cfg)
    run = cfg.out
    assert {"success_rate", "return_mean", "final_distance_mean", "steps_mean", "train_steps_per_s"} <= set(
        last
    )
    config = json.loads((run / "config.json").read_text())
    assert config["agent"] == agent and config[agent]["batch_size"] == 16
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert records and all("step" in r for r in records)
    assert any("eval/success_rate" in r for r in records)
    assert any(k.startswith("loss/") for r in records for k in r)
    assert {p.name for p in (run / "checkpoints").iterdir()} == {"latest.pt", "step_80.pt", "step_160.pt"}
    assert list((run / "samples").glob("step_*.png"))
    entities, scalars = read_recording(run / "train.rrd")
    loss_key = next(k for r in records for k in r if k.startswith("loss/"))
    for key in ("eval/success_rate", "train/episode_return", loss_key):
        logged = [(r["step"], float(r[key])) for r in records if key in r]
        assert sorted(scalars[key]) == sorted(logged), key
    assert "/samples/observation" in entities


def test_a_frame_stacked_run_trains_resumes_evaluates_and_records(
    tmp_path: Path, capsys: pytest.CaptureFixture, read_recording
) -> None:
    from reach.eval.harness import EvalConfig, evaluate_run
    from reach.eval.record import RecordConfig, record_run

    kw = {"frame_stack": 3, "image_size": 36, "eval_episodes": 1}  # any pixel task: the arm's are short
    cfg = _cfg(tmp_path, "ddpg", steps=120, checkpoint_every=60, eval_every=120, **kw)
    train(cfg)
    config = json.loads((cfg.out / "config.json").read_text())
    assert config["frame_stack"] == 3
    said = capsys.readouterr().out
    assert f"replay {TINY_DDPG.buffer_size} frames = " in said  # one frame per slot, not three
    png = next((cfg.out / "samples").glob("step_*.png"))
    assert cv2.imread(str(png)).shape == (36, 36, 3), "samples show the newest frame"
    ck = cfg.out / "checkpoints"
    (ck / "latest.pt").write_bytes((ck / "step_60.pt").read_bytes())
    train(_cfg(tmp_path, "ddpg", steps=120, checkpoint_every=60, eval_every=120, resume=True, **kw))
    assert load_checkpoint(ck / "latest.pt")["step"] == 120
    with pytest.raises(CheckpointError, match="frame_stack: checkpoint 3, now 1"):
        train(_cfg(tmp_path, "ddpg", steps=120, resume=True, **{**kw, "frame_stack": 1}))
    out = tmp_path / "eval.json"
    evaluate_run(EvalConfig(run=cfg.out, out=out, domains="sim", episodes=1, workers=1, progress=False))
    scored = json.loads(out.read_text())
    assert scored["episodes"] == 1 and scored["checkpoint_step"] == 120 and "sim" in scored["domains"]
    rrd = tmp_path / "rec.rrd"
    record_run(RecordConfig(run=cfg.out, out=rrd, domain="sim", episodes=1))
    entities, _ = read_recording(rrd)
    assert "/agent/input" in entities


def test_state_observations_train_too(tmp_path: Path) -> None:
    train(_cfg(tmp_path, obs_mode="state", steps=120))


@pytest.mark.parametrize("agent", ["dqn", "ddpg", "sac"])
def test_checkpoint_round_trip_gives_identical_actions(tmp_path: Path, agent: str) -> None:
    cfg = _cfg(tmp_path, agent)
    train(cfg)
    state = load_checkpoint(cfg.out / "checkpoints" / "latest.pt")
    env = gym.make("reach/Reach3DoF-v0", image_size=40, action_mode=cfg.action_mode)
    fresh = cfg.build_agent(env.observation_space, env.action_space)
    obs = np.stack([env.reset(seed=s)[0] for s in range(5)])
    before = fresh.act(obs, eval_mode=True)
    fresh.load_state_dict(state["agent_state"])
    again = cfg.build_agent(env.observation_space, env.action_space)
    again.load_state_dict(state["agent_state"])
    np.testing.assert_array_equal(fresh.act(obs, eval_mode=True), again.act(obs, eval_mode=True))
    assert fresh.step == state["step"] == 160
    # exploration RNG restored too: the same noisy actions
    np.testing.assert_array_equal(fresh.act(obs), again.act(obs))
    assert before.shape == (5,) or before.shape == (5, 3)


def test_resume_after_kill_continues_the_step_count(tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = [
        sys.executable,
        "-m",
        "reach.cli",
        "train",
        "--out",
        str(out),
        "--steps",
        "4000",
        "--image-size",
        "40",
        "--eval-every",
        "100000",
        "--checkpoint-every",
        "100",
        "--no-progress",
        "--dqn.learning-starts",
        "50",
        "--dqn.buffer-size",
        "500",
        "--dqn.batch-size",
        "8",
    ]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ})
    deadline = time.time() + 120
    # step_N.pt is written before latest.pt: once a step_N.pt with N >= 300 exists (the
    # oldest are pruned), latest.pt holds step 200 or later.
    while time.time() < deadline and not any(
        int(p.stem.split("_")[1]) >= 300 for p in (out / "checkpoints").glob("step_*.pt")
    ):
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    saved = load_checkpoint(out / "checkpoints" / "latest.pt")["step"]
    assert saved >= 200
    # more metrics than the checkpoint may have been written before the kill
    cfg = TrainConfig(
        out=out,
        steps=saved + 100,
        image_size=40,
        eval_every=100000,
        checkpoint_every=100,
        progress=False,
        resume=True,
        dqn=DQNConfig(learning_starts=50, buffer_size=500, batch_size=8),
    )
    with pytest.raises(CheckpointError, match="steps"):
        train(cfg)  # the configuration must match: --steps differs
    cfg = TrainConfig(
        out=out,
        steps=4000,
        image_size=40,
        eval_every=100000,
        checkpoint_every=100,
        progress=False,
        resume=True,
        dqn=DQNConfig(learning_starts=50, buffer_size=500, batch_size=8),
    )
    # stop soon after resuming: patch steps by killing again is slow; check the restored state instead

    run, state = prepare_run(cfg)
    assert state is not None and state["step"] == saved
    run.truncate_metrics(saved)
    steps = [json.loads(line)["step"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert max(steps) <= saved


def test_resume_runs_to_the_end_without_duplicate_steps(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cfg = _cfg(tmp_path, steps=160, checkpoint_every=80)
    train(cfg)
    assert "resuming" not in capsys.readouterr().out
    metrics = cfg.out / "metrics.jsonl"
    # simulate a run killed after step 80: keep that checkpoint as latest, and stray lines past it
    ck = cfg.out / "checkpoints"
    (ck / "latest.pt").write_bytes((ck / "step_80.pt").read_bytes())
    before = [json.loads(line) for line in metrics.read_text().splitlines()]
    train(_cfg(tmp_path, steps=160, checkpoint_every=80, resume=True))
    said = capsys.readouterr().out
    refill = f"it refills for {cfg.dqn.learning_starts} steps before updates go on"
    assert f"resuming at step 80 without its replay memory (--exact-resume keeps it): {refill}" in said
    after = [json.loads(line) for line in metrics.read_text().splitlines()]
    evals = [r["step"] for r in after if "eval/success_rate" in r]
    assert evals == [80, 160], "one evaluation per eval step, none duplicated"
    assert load_checkpoint(ck / "latest.pt")["step"] == 160
    assert len([r for r in before if r["step"] <= 80]) == len([r for r in after if r["step"] <= 80])


def test_a_resumed_progress_bar_goes_on_from_the_logged_episodes_and_evaluation(tmp_path: Path) -> None:
    run = RunDir(tmp_path)
    assert run.progress_history() == ([], None)  # no metrics yet: the bar shows "-", not 0%
    run.log({"step": 1, "loss/td": 0.5})
    assert run.progress_history() == ([], None)
    for i in range(130):
        run.log({"step": 10 + i, "train/success": i % 3 == 0, "train/final_distance": 0.1})
    run.log({"step": 200, "eval/success_rate": 0.25})
    run.log({"step": 300, "eval/success_rate": 0.4})
    with run.metrics.open("a") as handle:
        handle.write('{"step": 301, "train/succ')  # a line cut by a kill is skipped
    successes, evaluated = run.progress_history()
    assert successes == [i % 3 == 0 for i in range(30, 130)], "the last 100 episodes, in order"
    assert evaluated == 0.4


def test_time_limit_stops_with_a_checkpoint_and_resume_finishes(tmp_path: Path) -> None:
    # A limit that has passed before the first step: the run stops after one step, with the
    # final evaluation and checkpoint it makes at --steps; resuming without a limit finishes.
    train(_cfg(tmp_path, steps=160, time_limit=1e-6))
    ck = tmp_path / "run" / "checkpoints"
    assert load_checkpoint(ck / "latest.pt")["step"] == 1
    assert (ck / "step_1.pt").is_file()
    train(_cfg(tmp_path, steps=160, resume=True))
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records if "eval/success_rate" in r] == [1, 80, 160]
    assert load_checkpoint(ck / "latest.pt")["step"] == 160


def test_a_larger_steps_on_resume_continues_the_run_to_the_new_total(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    train(_cfg(tmp_path, steps=160))
    ck = tmp_path / "run" / "checkpoints"
    with pytest.raises(CheckpointError, match=re.escape("steps: checkpoint 160, now 80")):
        train(_cfg(tmp_path, steps=80, resume=True))  # a run is never cut short
    capsys.readouterr()
    train(_cfg(tmp_path, steps=240, resume=True))
    assert "continuing" in capsys.readouterr().out
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    evals = [r["step"] for r in records if "eval/success_rate" in r]
    assert evals == [80, 160, 240]
    state = load_checkpoint(ck / "latest.pt")
    assert state["step"] == 240 and state["config"]["steps"] == 240
    assert state["agent_state"]["total_steps"] == 160  # exploration keeps its first schedule
    assert json.loads((tmp_path / "run" / "config.json").read_text())["steps"] == 240
    with pytest.raises(CheckpointError, match=re.escape("--dqn.gamma was")):
        train(_cfg(tmp_path, steps=320, resume=True, dqn=dataclasses.replace(TINY_DQN, gamma=0.5)))


def test_resume_names_a_damaged_config_json(tmp_path: Path) -> None:
    train(_cfg(tmp_path, steps=80))
    (tmp_path / "run" / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match=re.escape("config.json is not valid JSON")):
        train(_cfg(tmp_path, steps=160, resume=True))


def test_existing_run_is_not_overwritten(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    cfg = _cfg(tmp_path, steps=80)
    train(cfg)
    stamp = (cfg.out / "metrics.jsonl").read_bytes()
    with pytest.raises(FileExistsError, match="--resume"):
        train(cfg)
    assert (cfg.out / "metrics.jsonl").read_bytes() == stamp


def test_resume_refuses_other_agent_hyperparameters_and_reads_old_runs_as_they_ran() -> None:
    current = {"agent": "dqn", "dqn": {"gamma": 0.99, "munchausen_alpha": 0.9}}
    check_agent_hyperparameters({"dqn": {"gamma": 0.99, "munchausen_alpha": 0.9}}, current, Path("c"))
    with pytest.raises(CheckpointError, match=re.escape("--dqn.gamma was 0.95, now 0.99")):
        check_agent_hyperparameters({"dqn": {"gamma": 0.95, "munchausen_alpha": 0.9}}, current, Path("c"))

    def old(agent: str, values: dict) -> dict:  # a config.json of schema version 1, migrated
        return migrate({"agent": agent, agent: values}, Path("c"))

    # A run saved before Munchausen existed trained without it.
    legacy = old("dqn", {"gamma": 0.99})
    with pytest.raises(CheckpointError, match=re.escape("--dqn.munchausen-alpha was 0.0, now 0.9")):
        check_agent_hyperparameters(legacy, current, Path("c"))
    off = {"agent": "dqn", "dqn": {"gamma": 0.99, "munchausen_alpha": 0.0}}
    check_agent_hyperparameters(legacy, off, Path("c"))
    # ... and without averaged greedy weights, so its checkpoints (no q_ema) still load.
    assert legacy["dqn"]["ema_tau"] == 0.0
    assert DQNConfig().ema_tau > 0
    # ... and on images as rendered: resuming it with standardized inputs is refused.
    normed = {"agent": "dqn", "dqn": {"gamma": 0.99, "munchausen_alpha": 0.0, "input_norm": True}}
    with pytest.raises(CheckpointError, match=re.escape("--dqn.input-norm was False, now True")):
        check_agent_hyperparameters(legacy, normed, Path("c"))
    # An old DDPG run asked to resume with averaged weights is refused by name.
    ddpg = {"agent": "ddpg", "ddpg": {"gamma": 0.95, "ema_tau": 0.001}}
    with pytest.raises(CheckpointError, match=re.escape("--ddpg.ema-tau was 0.0, now 0.001")):
        check_agent_hyperparameters(old("ddpg", {"gamma": 0.95}), ddpg, Path("c"))
    # ... and one saved before ddpg.encoder existed had the conv encoder.
    keypoints = {"agent": "ddpg", "ddpg": {"gamma": 0.95, "encoder": "keypoints"}}
    with pytest.raises(CheckpointError, match=re.escape("--ddpg.encoder was 'conv', now 'keypoints'")):
        check_agent_hyperparameters(old("ddpg", {"gamma": 0.95}), keypoints, Path("c"))
    conv = {"agent": "ddpg", "ddpg": {"encoder": "conv"}}
    check_agent_hyperparameters(old("ddpg", {"gamma": 0.95}), conv, Path("c"))
    # A schema version this reach does not know is refused, naming it.
    with pytest.raises(CheckpointError, match="schema version 99"):
        migrate({"schema_version": 99, "agent": "dqn"}, Path("c"))


def test_corrupt_and_mismatched_checkpoints_are_refused(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, steps=80)
    train(cfg)
    latest = cfg.out / "checkpoints" / "latest.pt"
    with pytest.raises(CheckpointError, match="agent: checkpoint 'dqn', now 'ddpg'"):
        train(_cfg(tmp_path, "ddpg", steps=80, resume=True))
    other = dataclasses.replace(TINY_DQN, gamma=0.5)
    with pytest.raises(CheckpointError, match=re.escape("--dqn.gamma was 0.99, now 0.5")):
        train(_cfg(tmp_path, steps=80, resume=True, dqn=other))
    for path in (latest, *latest.parent.glob("step_*.pt")):
        path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(latest)
    with pytest.raises(CheckpointError, match="no whole checkpoint to resume from"):
        train(_cfg(tmp_path, steps=80, resume=True))
    evil = tmp_path / "evil.pt"
    torch.save({"format": 1, "x": object()}, evil)
    with pytest.raises(CheckpointError, match="corrupt or not a reach checkpoint"):
        load_checkpoint(evil)
    with pytest.raises(CheckpointError, match="nothing to resume"):
        train(_cfg(tmp_path / "other", steps=80, resume=True))


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--dqn.learning-rate", "-0.1"], "dqn.learning_rate"),
        (["--dqn.batch-size", "64", "--dqn.buffer-size", "32"], "larger than dqn.buffer_size"),
        (["--agent", "ddpg", "--ddpg.tau", "0"], "ddpg.tau"),
        (["--steps", "0"], "steps"),
        (["--time-limit", "-5"], "time_limit"),
        (["--task", "reach-9dof"], "valid: dmc-reacher-easy"),
        (["--domain", "mars"], "unknown domain"),
        (["--reward", "dmc"], "reward: one of dense, progress, sparse"),
        (["--action-repeat", "4"], "action_repeat: only for the dm_control tasks"),
        (["--task", "dmc-reacher-easy", "--action-repeat", "0"], "action_repeat: must be at least 1"),
        (["--frame-stack", "0"], "frame_stack: must be at least 1"),
        (["--frame-stack", "3", "--obs-mode", "state"], "frame_stack: stacks image frames"),
        (["--frame-stack", "3", "--dqn.aux-weight", "1", "--dqn.pretrain-episodes", "20"], "fits one frame"),
        (["--demo-fraction", "1.5"], "demo_fraction: in [0, 1]"),
        (["--task", "dmc-reacher-easy", "--demo-fraction", "0.5"], "demo_fraction: the planner's"),
    ],
)
def test_bad_hyperparameters_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture, args: list[str], match: str
) -> None:
    assert main(["train", "--out", str(tmp_path / "r"), *args]) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_unknown_agent_is_refused_by_the_cli(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["train", "--out", str(tmp_path / "r"), "--agent", "ppo"])
    assert exc.value.code != 0


def test_agents_work_on_a_plain_gymnasium_env() -> None:
    env = gym.make("CartPole-v1")
    agent = DQN(env.observation_space, env.action_space, TINY_DQN, 100, torch.device("cpu"), 0)
    obs, _ = env.reset(seed=0)
    assert agent.act(obs[None]).shape == (1,)
    cont = gym.make("Pendulum-v1")
    ddpg = DDPG(cont.observation_space, cont.action_space, TINY_DDPG, 100, torch.device("cpu"), 0)
    obs, _ = cont.reset(seed=0)
    a = ddpg.act(obs[None], eval_mode=True)
    assert a.shape == (1, 1) and cont.action_space.contains(a[0])


def test_parallel_envs_render_while_the_learner_updates(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, num_envs=2, steps=200, eval_every=200, checkpoint_every=200)
    last = train(cfg)
    records = [json.loads(line) for line in (cfg.out / "metrics.jsonl").read_text().splitlines()]
    assert any(k.startswith("loss/") for r in records for k in r)
    assert last["train_steps_per_s"] > 0
    assert load_checkpoint(cfg.out / "checkpoints" / "latest.pt")["step"] == 200


def _metrics_without_timing(run: Path) -> list[dict]:
    out = []
    for line in (run / "metrics.jsonl").read_text().splitlines():
        record = json.loads(line)
        for key in ("train/steps_per_s", "pretrain/render_s", "pretrain/seconds"):  # wall-clock dependent
            record.pop(key, None)
        out.append(record)
    return out


def _tensors(state: object) -> list[torch.Tensor]:
    if isinstance(state, torch.Tensor):
        return [state]
    if isinstance(state, dict):
        return [t for key in sorted(state, key=str) for t in _tensors(state[key])]
    if isinstance(state, (list, tuple)):
        return [t for value in state for t in _tensors(value)]
    return []


@pytest.mark.parametrize(
    ("agent", "domain", "num_envs", "aux_weight", "extra"),
    [
        ("dqn", "randomized", 1, 0.0, {}),
        ("ddpg", "sim", 2, 0.0, {}),
        ("dqn", "sim", 2, 1.0, {}),
        ("ddpg", "sim", 1, 1.0, {}),
        ("ddpg", "sim", 2, 0.0, {"task": "dmc-reacher-easy", "frame_stack": 3, "action_repeat": 4}),
        ("sac", "sim", 1, 0.0, {"task": "dmc-reacher-easy", "frame_stack": 3, "action_repeat": 4}),
        ("dqn", "sim", 2, 0.0, {"demo_fraction": 0.5}),
    ],
)
def test_exact_resume_matches_the_uninterrupted_run(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
    agent: str,
    domain: str,
    num_envs: int,
    aux_weight: float,
    extra: dict[str, object],
) -> None:
    """Interrupted between checkpoints (mid-episode), resumed with --exact-resume: the same
    metrics, evaluations and final weights as a run that was never interrupted (with the
    auxiliary loss too: its labels are part of the replay and loop state; with frame stacks
    too: the envs' stacks come back from the saved observations; with the planner's
    demonstrations too: which episodes are its and its random stream are loop state)."""
    kw = {
        "agent": agent,
        "domain": domain,
        "num_envs": num_envs,
        "steps": 240,
        "eval_every": 120,
        "dqn": dataclasses.replace(TINY_DQN, aux_weight=aux_weight if agent == "dqn" else 0.0),
        "ddpg": dataclasses.replace(TINY_DDPG, aux_weight=aux_weight if agent == "ddpg" else 0.0),
        "sac": dataclasses.replace(TINY_SAC, aux_weight=aux_weight if agent == "sac" else 0.0),
        **extra,
    }
    clean = _cfg(tmp_path / "clean", exact_resume=True, **kw)
    train(clean)

    original = loop_module.ReplayBuffer.add
    calls = {"n": 0}

    def interrupted_add(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 130 // num_envs:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(loop_module.ReplayBuffer, "add", interrupted_add)
    cut = _cfg(tmp_path / "cut", exact_resume=True, **kw)
    with pytest.raises(KeyboardInterrupt):
        train(cut)
    monkeypatch.setattr(loop_module.ReplayBuffer, "add", original)
    assert load_checkpoint(cut.out / "checkpoints" / "latest.pt")["step"] == 80
    assert (cut.out / "checkpoints" / "exact_80.npz").is_file()
    capsys.readouterr()
    train(_cfg(tmp_path / "cut", exact_resume=True, resume=True, **kw))
    assert "resuming at step 80 with its replay memory" in capsys.readouterr().out
    assert _metrics_without_timing(cut.out) == _metrics_without_timing(clean.out)
    a = load_checkpoint(clean.out / "checkpoints" / "latest.pt")["agent_state"]
    b = load_checkpoint(cut.out / "checkpoints" / "latest.pt")["agent_state"]
    assert all(torch.equal(x, y) for x, y in zip(_tensors(a), _tensors(b), strict=True))
    assert [p.name for p in (cut.out / "checkpoints").glob("exact_*.npz")] == ["exact_240.npz"]
    if aux_weight:
        assert any("loss/aux_mse" in m for m in _metrics_without_timing(clean.out))


def test_auxiliary_labels_come_from_the_info_and_are_refused_without_positions() -> None:
    info = {"fingertip": np.array([[0.1, 0.2], [0.3, 0.4]]), "target": np.array([[0.5, 0.6], [0.7, 0.8]])}
    np.testing.assert_allclose(aux_labels(info), [[0.1, 0.2, 0.5, 0.6], [0.3, 0.4, 0.7, 0.8]])
    assert aux_labels(info).dtype == np.float32
    with pytest.raises(ValueError, match="has no 'fingertip'"):
        aux_labels({"distance": np.zeros(2)})
    with pytest.raises(ValueError, match="has no 'joint_angles'"):
        aux_labels(info, links=True)


def test_link_labels_are_the_directions_of_the_arm_links() -> None:
    """``aux_links`` adds (cos, sin) of each link's absolute angle: by hand for one pose, and
    against the link vectors of the simulated arm for another."""
    info = {
        "fingertip": np.zeros((1, 2)),
        "target": np.zeros((1, 2)),
        "joint_angles": np.array([[0.0, np.pi / 2, -np.pi / 2]]),
    }
    np.testing.assert_allclose(aux_labels(info, links=True)[0, 4:], [1, 0, 0, 1, 1, 0], atol=1e-7)
    env = make_env("reach-3dof", obs_mode="state")
    _, info = env.reset(seed=3)
    joints = env.unwrapped.physics.joint_xy()
    links = np.diff(joints, axis=0)
    links /= np.linalg.norm(links, axis=1, keepdims=True)
    batch = {k: np.asarray(info[k])[None] for k in ("fingertip", "target", "joint_angles")}
    labels = aux_labels(batch, links=True)[0]
    np.testing.assert_allclose(labels[:2], joints[-1], atol=1e-6)
    np.testing.assert_allclose(labels[4:].reshape(3, 2), links, atol=1e-6)
    env.close()


def test_link_labels_widen_the_head_and_train_end_to_end(tmp_path: Path) -> None:
    dqn = dataclasses.replace(TINY_DQN, aux_weight=1.0, aux_links=True)
    cfg = _cfg(tmp_path, dqn=dqn, steps=120)
    env = make_env("reach-3dof", obs_mode="pixels", image_size=cfg.image_size)
    assert cfg.build_agent(env.observation_space, env.action_space).aux_dim == 4 + 2 * 3
    env.close()
    train(cfg)
    assert any("loss/aux_mse" in m for m in _metrics_without_timing(cfg.out))
    with pytest.raises(ValueError, match="aux_links: needs an arm task"):
        aux_dim(dqn.aux_weight, dqn.aux_links, 0)


@pytest.mark.parametrize(
    ("task", "dqn", "match"),
    [
        ("dmc-reacher-easy", {"aux_weight": 1.0, "aux_links": True}, "aux_links: needs an arm task"),
        ("reach-3dof", {"aux_links": True}, r"aux_links: .* which is off"),
    ],
)
def test_link_labels_without_an_arm_or_the_loss_are_refused_before_the_run_exists(
    tmp_path: Path, task: str, dqn: dict, match: str
) -> None:
    cfg = _cfg(tmp_path, task=task, dqn=dataclasses.replace(TINY_DQN, **dqn))
    with pytest.raises(ValueError, match=match):
        train(cfg)
    assert not cfg.out.exists(), "nothing is created for a refused configuration"


@pytest.mark.parametrize("agent", ["dqn", "ddpg", "sac"])
def test_auxiliary_loss_on_state_observations_is_refused_before_the_run_exists(
    tmp_path: Path, agent: str
) -> None:
    tiny = {"dqn": TINY_DQN, "ddpg": TINY_DDPG, "sac": TINY_SAC}[agent]
    cfg = _cfg(tmp_path, agent, obs_mode="state", **{agent: dataclasses.replace(tiny, aux_weight=1.0)})
    with pytest.raises(ValueError, match=rf"{agent}\.aux_weight: .*for image observations"):
        train(cfg)
    assert not cfg.out.exists(), "nothing is created for a refused configuration"


def test_resume_without_exact_state_falls_back_to_a_refill(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    train(_cfg(tmp_path, steps=80))
    train(_cfg(tmp_path, steps=80, resume=True, exact_resume=True))
    said = capsys.readouterr().out
    assert "resuming with an empty replay memory" in said
    assert "resuming at step 80 without its replay memory: it refills" in said


def test_a_run_saved_before_the_keypoint_encoder_still_loads(tmp_path: Path) -> None:
    """config.json of a run from before ``encoder`` existed: evaluation builds the conv net
    it trained, not today's default (which would not fit its checkpoint)."""
    from reach.runs.policy import load_agent
    from reach.sim import make_env

    cfg = _cfg(tmp_path, steps=80, dqn=dataclasses.replace(TINY_DQN, encoder="conv"))
    train(cfg)
    path = cfg.out / "config.json"
    saved = json.loads(path.read_text())
    del saved["dqn"]["encoder"]
    del saved["schema_version"]  # as a version-1 run wrote it
    path.write_text(json.dumps(saved))
    env = make_env("reach-3dof", obs_mode="pixels", image_size=40)
    config = RunDir(cfg.out).read_config()
    agent = load_agent(str(cfg.out), str(cfg.out / "checkpoints" / "latest.pt"), config, env)
    assert type(agent.q.encoder).__name__ == "ConvEncoder"
    obs, _ = env.reset(seed=0)
    assert agent.act(obs[None], eval_mode=True).shape == (1,)
    env.close()


def _pretrain_records(run: Path) -> list[dict]:
    return [m for m in _metrics_without_timing(run) if any(k.startswith("pretrain/") for k in m)]


def test_pretraining_runs_before_rl_is_seeded_logged_and_not_repeated_on_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(pretrain_module, "PRETRAIN_FRAMES", 4)  # short episodes: a quick test
    dqn = dataclasses.replace(
        TINY_DQN, aux_weight=1.0, aux_links=True, pretrain_episodes=10, pretrain_updates=20
    )
    a, b = _cfg(tmp_path / "a", dqn=dqn, steps=80), _cfg(tmp_path / "b", dqn=dqn, steps=80)
    train(a)
    train(b)
    records = _pretrain_records(a.out)
    assert len(records) == 1 and records[0]["step"] == 0
    assert records[0]["pretrain/frames"] == 9 * 4 and records[0]["pretrain/heldout_frames"] == 4
    assert 0 < records[0]["pretrain/heldout_target_m"] < 2
    assert records == _pretrain_records(b.out), "the same seed renders and fits the same"
    step0 = load_checkpoint(a.out / "checkpoints" / "step_0.pt")
    assert step0["step"] == 0
    assert "pretrain: episodes 10" in capsys.readouterr().out
    train(_cfg(tmp_path / "a", dqn=dqn, steps=80, resume=True))
    assert "pretrain:" not in capsys.readouterr().out, "a resumed run keeps its fitted encoder"
    assert len(_pretrain_records(a.out)) == 1


def test_a_run_killed_before_its_first_checkpoint_starts_again_on_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setattr(pretrain_module, "PRETRAIN_FRAMES", 4)
    dqn = dataclasses.replace(
        TINY_DQN, aux_weight=1.0, aux_links=True, pretrain_episodes=10, pretrain_updates=20
    )
    clean, killed = _cfg(tmp_path / "clean", dqn=dqn, steps=80), _cfg(tmp_path / "killed", dqn=dqn, steps=80)
    train(clean)

    def interrupted(*args: object, **kwargs: object) -> None:
        with (killed.out / "metrics.jsonl").open("a") as f:
            f.write('{"step": 0, "pretrain/epis')  # a line cut by the kill
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(loop_module, "pretrain", interrupted)
        with pytest.raises(KeyboardInterrupt):
            train(killed)
    assert not (killed.out / "checkpoints" / "latest.pt").exists()
    with pytest.raises(CheckpointError, match=re.escape("--dqn.gamma was 0.99, now 0.5")):
        train(_cfg(tmp_path / "killed", dqn=dataclasses.replace(dqn, gamma=0.5), steps=80, resume=True))
    capsys.readouterr()
    train(_cfg(tmp_path / "killed", dqn=dqn, steps=80, resume=True))
    assert "has no checkpoint yet; starting it again from step 0" in capsys.readouterr().out
    assert _metrics_without_timing(killed.out) == _metrics_without_timing(clean.out)


def test_pretraining_without_the_auxiliary_loss_is_refused_before_the_run_exists(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, dqn=dataclasses.replace(TINY_DQN, pretrain_episodes=10))
    with pytest.raises(ValueError, match=r"dqn\.pretrain_episodes"):
        train(cfg)
    assert not cfg.out.exists(), "nothing is created for a refused configuration"


def _pretrain_data_stepping_one_env(task, env_kwargs, episodes, frames, seed, links):
    """The supervised start's frames as one pixel env renders them, stepping the random
    actions as it goes (how pretrain_data made them before it rendered in workers)."""
    env = make_env(task, **env_kwargs)
    rng = np.random.default_rng([seed, 0x5052])
    seeds = rng.integers(pretrain_module.PRETRAIN_SEED_LOW, 2**32, size=episodes)
    images, labels, owner = [], [], []
    for ep in range(episodes):
        obs, info = env.reset(seed=int(seeds[ep]))
        for _ in range(frames):
            images.append(obs)
            labels.append(aux_labels({k: np.asarray(v)[None] for k, v in info.items()}, links)[0])
            owner.append(ep)
            obs, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
            if terminated or truncated:
                break
    env.close()
    return np.stack(images), np.array(labels, dtype=np.float32), np.array(owner)


def test_pretraining_frames_are_those_one_env_renders_for_any_number_of_workers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # long episodes against a short step limit, so some end early and the random actions
    # of the next ones must still follow on; a randomized domain, so appearance matters
    kwargs = {"obs_mode": "pixels", "domain": "randomized", "image_size": 32, "max_steps": 3}
    want = _pretrain_data_stepping_one_env("reach-3dof", kwargs, 6, 5, 7, True)
    assert len(want[2]) == 6 * 3, "every episode was cut by the step limit"
    monkeypatch.setattr(pretrain_module, "PRETRAIN_PROCESSES_FROM", 1)  # spawn even for 6 episodes
    for workers in (1, 2):
        got = pretrain_module.pretrain_data("reach-3dof", kwargs, 6, 5, 7, True, False, workers)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_version_2_run_with_a_removed_switch_evaluates_but_is_not_resumed(tmp_path: Path) -> None:
    """Version 3 dropped ``dqn.freeze_encoder`` and ``dqn.lr_end_factor``, version 4
    ``step_cost``, ``idle_penalty`` and ``dqn.shift_pad``, version 5 five DQN switches and
    its trunk: a run that set one is still evaluated with its own network (a trunk's network
    is refused by name), and refused by name on --resume; a run that left them at their
    neutral values resumes as before."""
    from reach.runs.checkpoint import load_checkpoint, save_checkpoint
    from reach.runs.policy import load_agent
    from reach.sim import make_env
    from reach.training.resume import resume_state

    cfg = _cfg(tmp_path, steps=80)
    train(cfg)
    latest = cfg.out / "checkpoints" / "latest.pt"
    state = load_checkpoint(latest)
    neutral = {**state["config"], "schema_version": 2}
    neutral["dqn"] = {**neutral["dqn"], "freeze_encoder": False, "lr_end_factor": 1.0}
    save_checkpoint({**state, "config": neutral}, latest)
    again = dataclasses.replace(cfg, resume=True, steps=80)
    assert resume_state(again)["step"] == state["step"]

    changed = {**neutral, "dqn": {**neutral["dqn"], "freeze_encoder": True}}
    save_checkpoint({**state, "config": changed}, latest)
    with pytest.raises(CheckpointError, match=r"--dqn\.freeze-encoder True.*not resumed"):
        resume_state(again)
    config = migrate(changed, latest)
    assert "freeze_encoder" not in config["dqn"] and config["removed"] == {"dqn.freeze_encoder": True}
    # version 4 dropped the arm's extra reward terms and DQN's random shift the same way
    v3 = {**neutral, "schema_version": 3, "step_cost": 0.05, "idle_penalty": None}
    v3["dqn"] = {k: v for k, v in neutral["dqn"].items() if k not in ("freeze_encoder", "lr_end_factor")}
    v3["dqn"]["shift_pad"] = 4
    save_checkpoint({**state, "config": v3}, latest)
    with pytest.raises(CheckpointError, match=r"--step-cost 0\.05, --dqn\.shift-pad 4.*not resumed"):
        resume_state(again)
    assert migrate(v3, latest)["removed"] == {"step_cost": 0.05, "dqn.shift_pad": 4}
    assert "step_cost" not in migrate(v3, latest) and "shift_pad" not in migrate(v3, latest)["dqn"]
    # version 5 dropped five DQN switches fixed where the field fixes them, and the trunk
    v4 = {**state["config"], "schema_version": 4}
    v4["dqn"] = {**v4["dqn"], "eps_start": 0.5, "double": True, "pretrain_lr": 5e-4, "feature_dim": 0}
    save_checkpoint({**state, "config": v4}, latest)
    with pytest.raises(CheckpointError, match=r"--dqn\.eps-start 0\.5, which.*not resumed"):
        resume_state(again)
    assert migrate(v4, latest)["removed"] == {"dqn.eps_start": 0.5}
    env = make_env("reach-3dof", obs_mode="pixels", image_size=cfg.image_size)
    agent = load_agent(str(cfg.out), str(latest), config, env)
    obs, _ = env.reset(seed=0)
    assert agent.act(obs[None], eval_mode=True).shape == (1,)
    trunk = migrate({**v4, "dqn": {**v4["dqn"], "eps_start": 1.0, "feature_dim": 50}}, latest)
    assert "feature_dim" not in trunk["dqn"]
    with pytest.raises(CheckpointError, match=r"built with --dqn\.feature-dim 50"):
        load_agent("with-a-trunk", str(latest), trunk, env)
    env.close()


def test_loop_state_round_trips_through_json() -> None:
    from reach.training.loop import LoopState

    state = LoopState(
        rng=np.random.default_rng(3), autoreset=np.array([True, False]), ep_return=np.array([1.5, -2.0])
    )
    state.recent_success.extend([True, False, True])
    state.next_update = 42
    state.rng.random(5)
    saved = json.loads(json.dumps(state.state_dict()))
    other = LoopState(rng=np.random.default_rng(0))
    other.load_state_dict(saved)
    assert other.autoreset.tolist() == [True, False] and other.ep_return.tolist() == [1.5, -2.0]
    assert list(other.recent_success) == [True, False, True] and other.next_update == 42
    assert other.rng.random() == state.rng.random()  # the same stream from here on
