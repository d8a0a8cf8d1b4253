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

import gymnasium as gym
import numpy as np

from reach.lifetime import die_with_parent
from reach.sim import make_env

Episode = tuple[int, list[Any]]
"""An episode seed and the actions stepped after each of its recorded frames (ints for
discrete actions, arrays for continuous ones)."""


def play_episodes(
    task: str,
    env_kwargs: dict[str, Any],
    seeds: Sequence[int],
    frames: int,
    choose: Callable[[np.ndarray, gym.Env], Any],
) -> tuple[list[Episode], list[list[dict[str, Any]]], list[list[np.ndarray]]]:
    """Play each seed for at most ``frames`` frames in ``obs_mode="state"``, stepping
    ``choose(state, env)`` after every frame until the episode ends: each episode's
    ``(seed, actions)``, the ``info`` of each of its frames and the state vector of each."""
    env = make_env(task, **{**env_kwargs, "obs_mode": "state"})
    episodes, infos, states = [], [], []
    try:
        for seed in seeds:
            state, info = env.reset(seed=int(seed))
            actions, seen, observed = [], [], []
            for _ in range(frames):
                seen.append(info)
                observed.append(state)
                actions.append(choose(state, env))
                state, _, terminated, truncated, info = env.step(actions[-1])
                if terminated or truncated:
                    break
            episodes.append((int(seed), actions))
            infos.append(seen)
            states.append(observed)
    finally:
        env.close()
    return episodes, infos, states


def _render(env: Any, episodes: Sequence[Episode], keep: Sequence[Sequence[int]] | None) -> np.ndarray:
    sizes = [len(a) for _, a in episodes] if keep is None else [len(k) for k in keep]
    shape = env.observation_space.shape if keep is None else env.render_shape
    images = np.empty((sum(sizes), *shape), dtype=np.uint8)
    n = 0
    for e, (seed, actions) in enumerate(episodes):
        obs, _ = env.reset(seed=seed)
        if keep is None:  # a pixel env: every frame is its observation
            for i, action in enumerate(actions):
                images[n] = obs
                n += 1
                if i + 1 < len(actions):
                    obs = env.step(action)[0]
            continue
        wanted = set(keep[e])
        for i in range(max(keep[e], default=-1) + 1):  # a state env renders only the kept frames
            if i in wanted:
                images[n] = env.render()
                n += 1
            if i < max(keep[e]):
                env.step(actions[i])
    return images


_ENVS: dict[str, Any] = {}


def _env(task: str, env_kwargs: dict[str, Any], keep: bool) -> Any:
    kwargs = {**env_kwargs, "obs_mode": "state", "render_mode": "rgb_array"} if keep else env_kwargs
    env = make_env(task, **kwargs)
    env.render_shape = (kwargs["image_size"], kwargs["image_size"], 3) if keep else None
    return env


def render_episodes(
    task: str,
    env_kwargs: dict[str, Any],
    episodes: Sequence[Episode],
    keep: Sequence[Sequence[int]] | None = None,
) -> np.ndarray:
    """The frames of ``episodes`` (one per action: the reset's, then one after each action
    but the last), stacked; with ``keep``, only frames ``keep[e]`` (ascending; frame ``i`` is
    the one after ``i`` actions) of episode ``e``, rendered by a state env on request. A
    worker process's task: it keeps its env for the next call."""
    key = repr((task, sorted(env_kwargs.items()), keep is not None))
    if key not in _ENVS:
        _ENVS[key] = _env(task, env_kwargs, keep is not None)
    return _render(_ENVS[key], episodes, keep)


def render_in_workers(
    task: str,
    env_kwargs: dict[str, Any],
    episodes: Sequence[Episode],
    workers: int,
    out: np.ndarray,
    done: Callable[[int], None] = lambda n: None,
    keep: Sequence[Sequence[int]] | None = None,
) -> None:
    """Render ``episodes`` (or their ``keep`` frames, see :func:`render_episodes`) into ``out``
    in episode order, in ``workers`` spawned processes when more than one, calling
    ``done(episodes)`` as chunks finish (of at most 25 episodes, and a few per worker at
    least). Each chunk's frames are copied into ``out`` as it arrives and then dropped."""
    chunk = max(1, min(25, len(episodes) // (4 * workers)))
    starts = range(0, len(episodes), chunk)
    chunks = [list(episodes[i : i + chunk]) for i in starts]
    kept = [None if keep is None else list(keep[i : i + chunk]) for i in starts]
    n = 0

    def put(images: np.ndarray, count: int) -> None:
        nonlocal n
        out[n : n + len(images)] = images
        n += len(images)
        done(count)

    if workers <= 1:
        env = _env(task, env_kwargs, keep is not None)
        try:
            for part, frames in zip(chunks, kept, strict=True):
                put(_render(env, part, frames), len(part))
        finally:
            env.close()
        return
    with ProcessPoolExecutor(
        workers, mp_context=mp.get_context("spawn"), initializer=die_with_parent
    ) as pool:
        futures = [
            pool.submit(render_episodes, task, env_kwargs, p, f) for p, f in zip(chunks, kept, strict=True)
        ]
        for future, part in zip(futures, chunks, strict=True):  # in order: placement fixed
            put(future.result(), len(part))


__all__ = ["Episode", "play_episodes", "render_episodes", "render_in_workers"]
