"""A tiny trained run shared by the evaluation tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from reach.agents.dqn import DQNConfig
from reach.training import TrainConfig, train


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 120-step DQN run on 40x40 pixels with one checkpoint."""
    out = tmp_path_factory.mktemp("eval") / "run"
    train(
        TrainConfig(
            out=out,
            steps=120,
            image_size=40,
            eval_every=60,
            eval_episodes=1,
            checkpoint_every=120,
            progress=False,
            dqn=DQNConfig(learning_starts=40, buffer_size=400, batch_size=8),
        )
    )
    return out
