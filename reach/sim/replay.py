"""Episodes played once without images, then rendered from their actions, in worker processes.

The pose, the target and every joint step depend on the episode seed and the actions only,
never on the domain's images (see ``ReachEnv.reset``). So a pass in ``obs_mode="state"``
fixes each episode's actions, its ``info`` per frame and its length, and the frames can be
rendered afterwards from ``(seed, actions)`` in any number of processes: the images are
those a single pixel env would have rendered stepping the same actions, byte for byte.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from reach.sim import make_env

Episode = tuple[int, list[int]]
"""An episode seed and the discrete actions stepped after each of its recorded frames."""


def play_episodes(
    task: str,
    env_kwargs: dict[str, Any],
    seeds: Sequence[int],
    frames: int,
    choose: Callable[[int], int],
) -> tuple[list[Episode], list[list[dict[str, Any]]]]:
    """Play each seed for at most ``frames`` frames in ``obs_mode="state"``, stepping
    ``choose(number_of_actions)`` after every frame until the episode ends: each episode's
    ``(seed, actions)`` and the ``info`` of each of its frames."""
    env = make_env(task, **{**env_kwargs, "obs_mode": "state"})
    episodes, infos = [], []
    try:
        for seed in seeds:
            _, info = env.reset(seed=int(seed))
            actions, seen = [], []
            for _ in range(frames):
                seen.append(info)
                actions.append(int(choose(int(env.action_space.n))))
                _, _, terminated, truncated, info = env.step(actions[-1])
                if terminated or truncated:
                    break
            episodes.append((int(seed), actions))
            infos.append(seen)
    finally:
        env.close()
    return episodes, infos


def _render(env: Any, episodes: Sequence[Episode]) -> np.ndarray:
    images = np.empty((sum(len(a) for _, a in episodes), *env.observation_space.shape), dtype=np.uint8)
    n = 0
    for seed, actions in episodes:
        obs, _ = env.reset(seed=seed)
        for i, action in enumerate(actions):
            images[n] = obs
            n += 1
            if i + 1 < len(actions):
                obs = env.step(action)[0]
    return images


_ENVS: dict[str, Any] = {}


def render_episodes(task: str, env_kwargs: dict[str, Any], episodes: Sequence[Episode]) -> np.ndarray:
    """The frames of ``episodes`` (one per action: the reset's, then one after each action
    but the last), stacked. A worker process's task: it keeps its env for the next call."""
    key = repr((task, sorted(env_kwargs.items())))
    if key not in _ENVS:
        _ENVS[key] = make_env(task, **env_kwargs)
    return _render(_ENVS[key], episodes)


def render_in_workers(
    task: str,
    env_kwargs: dict[str, Any],
    episodes: Sequence[Episode],
    workers: int,
    out: np.ndarray,
    done: Callable[[int], None] = lambda n: None,
) -> None:
    """Render ``episodes`` into ``out`` (frames in episode order), in ``workers`` spawned
    processes when more than one, calling ``done(episodes)`` as chunks finish (of at most
    25 episodes, and a few per worker at least)."""
    chunk = max(1, min(25, len(episodes) // (4 * workers)))
    chunks = [list(episodes[i : i + chunk]) for i in range(0, len(episodes), chunk)]
    n = 0

    def put(images: np.ndarray, count: int) -> None:
        nonlocal n
        out[n : n + len(images)] = images
        n += len(images)
        done(count)

    if workers <= 1:
        env = make_env(task, **env_kwargs)
        try:
            for part in chunks:
                put(_render(env, part), len(part))
        finally:
            env.close()
        return
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(render_episodes, task, env_kwargs, part) for part in chunks]
        for future, part in zip(futures, chunks, strict=True):  # in order: placement fixed
            put(future.result(), len(part))


__all__ = ["Episode", "play_episodes", "render_episodes", "render_in_workers"]
