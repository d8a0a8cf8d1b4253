"""The planner's demonstrations in the replay (``--demo-fraction``): the pure part, and a
tiny run in which they fill the replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reach.agents.dqn import DQNConfig
from reach.agents.teachers import PlannedReachTeacher, state_of_info
from reach.sim import get_task, make_env
from reach.training import RunDir, TrainConfig, train
from reach.training.demos import Demonstrations

TASK = get_task("reach-3dof").config


def _info(seeds: list[int]) -> dict[str, np.ndarray]:
    envs = [make_env("reach-3dof", obs_mode="state") for _ in seeds]
    infos = [env.reset(seed=s)[1] for env, s in zip(envs, seeds, strict=True)]
    return {k: np.stack([i[k] for i in infos]) for k in ("joint_angles", "fingertip", "target")}


def test_states_are_the_state_observations_of_the_same_poses() -> None:
    """A vector env's info gives each env's state vector, as one env's info gives its own."""
    info = _info([1, 2])
    for e, seed in enumerate([1, 2]):
        observation, one = make_env("reach-3dof", obs_mode="state").reset(seed=seed)
        np.testing.assert_allclose(state_of_info(info)[e], observation, atol=1e-6)
        np.testing.assert_array_equal(state_of_info(info)[e], state_of_info(one))


def test_the_planner_acts_only_in_its_episodes_and_each_ending_draws_again() -> None:
    demos = Demonstrations(TASK, "discrete", 0.5, 16, seed=0, step=0)
    assert 0 < demos.active.sum() < 16  # 16 draws at one half: neither none nor all
    info = _info(list(range(16)))
    demos.observe(info)
    agent = np.full(16, 99, dtype=np.int64)
    acted = demos.actions(agent)
    teacher = PlannedReachTeacher(TASK).act(state_of_info(info))
    np.testing.assert_array_equal(acted, np.where(demos.active, teacher, 99))
    assert (agent == 99).all()  # the agent's array is not changed in place
    draws = []
    for _ in range(200):
        demos.episode_ended(3)
        draws.append(bool(demos.active[3]))
    assert 60 < sum(draws) < 140
    none = Demonstrations(TASK, "discrete", 0.0, 4, seed=0, step=0)
    none.observe(_info([0, 1, 2, 3]))
    kept = agent[:4]
    assert none.actions(kept) is kept


def test_a_run_of_demonstrations_only_logs_the_planners_successes_apart(tmp_path: Path) -> None:
    """Every episode the planner's: each is logged as a demonstration and succeeds (the
    planner reaches every target), and none counts toward the agent's recent success."""
    cfg = TrainConfig(
        out=tmp_path / "run",
        obs_mode="state",
        steps=400,
        eval_every=400,
        eval_episodes=2,
        checkpoint_every=400,
        progress=False,
        demo_fraction=1.0,
        dqn=DQNConfig(learning_starts=50, buffer_size=600, batch_size=16),
    )
    train(cfg)
    episodes = [r for r in RunDir(cfg.out).read_metrics() if "train/success" in r]
    assert len(episodes) >= 5
    assert all(r["train/demo"] and r["train/success"] for r in episodes)
    assert RunDir(cfg.out).progress_history()[0] == []
