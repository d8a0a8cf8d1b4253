"""The seed report's maze env: gymnasium contract, rewards, walls."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from reach.sim.maze import MazeEnv


@pytest.mark.parametrize("layout", ["report", "cliff"])
def test_maze_env_contract(layout: str) -> None:
    env = gym.make("reach/Maze-v0", layout=layout, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (
        env.layout.height * 40,
        env.layout.width * 40,
        3,
    )


def test_maze_rewards_and_walls() -> None:
    env = MazeEnv("report")
    env.reset(seed=0)
    assert env.step(0)[:3] == (0, 0.0, False)  # up into the wall: stays
    env.step(3)  # right -> (1, 0)
    env.step(3)  # -> (2, 0)
    s, r, terminated, _, _ = env.step(1)  # down -> (2, 1): a hell
    assert (r, terminated) == (-1.0, True) and env.cell_of(s) == (2, 1)
    env.reset()
    for a in (3, 3, 3, 1, 1):
        env.step(a)
    s, r, terminated, _, _ = env.step(2)  # (3, 2) -> (2, 2): heaven
    assert (r, terminated) == (1.0, True)


def test_unknown_layout_is_refused() -> None:
    with pytest.raises(ValueError, match="valid: cliff, report"):
        MazeEnv("spiral")
