"""Vector envs: gymnasium's sync/async and ours agree step for step, autoreset included."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from reach.sim import make_env
from reach.sim.vector import make_vector_env

KW = {"obs_mode": "pixels", "image_size": 24, "max_steps": 3}


def _trace(envs: gym.vector.VectorEnv, steps: int = 8) -> list[tuple]:
    obs, info = envs.reset(seed=[10, 11, 12, 13][: envs.num_envs])
    out = [(obs.copy(), info["target"].copy())]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        actions = rng.integers(0, 9, size=envs.num_envs)
        obs, reward, terminated, truncated, info = envs.step(actions)
        out.append(
            (
                obs.copy(),
                reward.copy(),
                terminated.copy(),
                truncated.copy(),
                info["distance"].copy(),
            )
        )
    envs.close()
    return out


def _assert_same(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)


def test_gymnasium_make_vec_sync_and_async_agree() -> None:
    # Render in this process first: a forked worker must not reuse the parent's GL context.
    parent = make_env("reach-3dof", image_size=24)
    parent.reset(seed=0)
    sync = gym.make_vec("reach/Reach3DoF-v0", num_envs=2, vectorization_mode="sync", **KW)
    asyn = gym.make_vec("reach/Reach3DoF-v0", num_envs=2, vectorization_mode="async", **KW)
    _assert_same(_trace(sync), _trace(asyn))
    parent.close()


@pytest.mark.parametrize("workers", [1, 2])
def test_batched_async_matches_sync_with_autoreset(workers: int) -> None:
    sync = make_vector_env("reach-3dof", 4, "sync", **KW)
    ours = make_vector_env("reach-3dof", 4, "async", num_workers=workers, **KW)
    a, b = _trace(sync), _trace(ours)
    _assert_same(a, b)
    # max_steps=3: every env truncates at step 3, then the next step is its reset (reward 0).
    assert a[3][3].all() and (a[4][1] == 0).all()


def test_batched_async_reports_worker_errors() -> None:
    envs = make_vector_env("reach-3dof", 2, "async", obs_mode="state")
    envs.reset(seed=0)
    with pytest.raises(RuntimeError, match="outside"):
        envs.step(np.array([99, 0]))
    envs.close()


def test_bad_vector_arguments() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        make_vector_env("reach-3dof", 0)
    with pytest.raises(ValueError, match="mode"):
        make_vector_env("reach-3dof", 2, "threads")  # type: ignore[arg-type]
