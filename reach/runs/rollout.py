"""The one episode loop: a policy's episodes on given seeds, for training evaluations,
``reach eval``, ``reach record`` and the seed report's baselines alike."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

Act = Callable[[Any, dict[str, Any]], Any]
"""A policy as the loop calls it: ``act(observation, info) -> action``."""
OnStep = Callable[[int, int, Any, dict[str, Any], Any, float | None], None]
"""Called at every state an episode visits: ``(episode, step, observation, info, action,
reward)``; after the reset ``step`` is 0 and ``action`` and ``reward`` are ``None``."""


@dataclass(frozen=True)
class Episode:
    """One finished episode."""

    seed: int | None
    steps: int
    total: float
    """The sum of its rewards."""
    terminated: bool
    info: dict[str, Any]
    """The ``info`` of its last step."""


def greedy(agent: Any) -> Act:
    """A deep agent's greedy policy (``act(batch, eval_mode=True)``) as an :data:`Act`."""
    return lambda obs, info: agent.act(np.asarray(obs)[None], eval_mode=True)[0]


def rollout(
    env: gym.Env,
    act: Act,
    seeds: Iterable[int | None],
    max_steps: int | None = None,
    on_step: OnStep | None = None,
) -> list[Episode]:
    """Run ``act`` for one episode per seed (``None``: reset without a seed), each until it
    terminates, is truncated or has taken ``max_steps`` steps."""
    episodes = []
    for index, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed) if seed is not None else env.reset()
        if on_step is not None:
            on_step(index, 0, obs, info, None, None)
        total, steps, terminated, done = 0.0, 0, False, False
        while not done:
            action = act(obs, info)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated or (max_steps is not None and steps >= max_steps)
            if on_step is not None:
                on_step(index, steps, obs, info, action, float(reward))
        episodes.append(Episode(seed, steps, total, bool(terminated), info))
    return episodes


def arm_record(episode: Episode) -> dict[str, Any]:
    """An episode of the reach tasks as the eval JSON's ``per_episode`` entry."""
    return {
        "episode_seed": episode.seed,
        "success": bool(episode.info["success"]),
        "final_distance": float(episode.info["distance"]),
        "steps": episode.steps,
        "return": episode.total,
    }


def success_summary(episodes: list[Episode]) -> dict[str, float]:
    """Success rate, mean return, final distance and length of reach-task episodes."""
    return {
        "success_rate": float(np.mean([bool(e.info["success"]) for e in episodes])),
        "return_mean": float(np.mean([e.total for e in episodes])),
        "final_distance_mean": float(np.mean([float(e.info["distance"]) for e in episodes])),
        "steps_mean": float(np.mean([e.steps for e in episodes])),
    }
