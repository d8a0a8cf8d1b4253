"""Vector envs: gymnasium's sync/async and ours agree step for step, autoreset included."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from reach.sim import make_env
from reach.sim.vector import get_env_states, make_vector_env, set_env_states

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


def test_frame_stack_pads_with_the_first_frame_and_shifts_each_step() -> None:
    plain = make_env("dmc-reacher-easy", obs_mode="pixels", image_size=24)
    stacked = make_env("dmc-reacher-easy", obs_mode="pixels", image_size=24, frame_stack=3)
    assert stacked.observation_space.shape == (24, 24, 9)
    first = plain.reset(seed=3)[0]
    frames = [first, first, first]  # the padding
    obs, _ = stacked.reset(seed=3)
    assert obs.shape == (24, 24, 9) and stacked.observation_space.contains(obs)
    assert np.array_equal(obs, np.concatenate(frames, axis=-1)), "padded with the first frame"
    rng = np.random.default_rng(0)
    for _ in range(4):
        action = rng.uniform(-1, 1, 2)
        frames.append(plain.step(action)[0])
        obs = stacked.step(action)[0]
        assert np.array_equal(obs, np.concatenate(frames[-3:], axis=-1)), "oldest first, newest last"
    plain.close()
    stacked.close()


def test_frame_stack_is_the_same_in_worker_processes_and_refuses_bad_input() -> None:
    kw = {"obs_mode": "pixels", "image_size": 24, "frame_stack": 2, "max_steps": 3}
    sync = make_vector_env("reach-3dof", 2, "sync", **kw)
    batched = make_vector_env("reach-3dof", 2, "async", num_workers=2, **kw)
    assert batched.single_observation_space.shape == (24, 24, 6)
    a, b = sync.reset(seed=5)[0], batched.reset(seed=5)[0]
    assert np.array_equal(a, b)
    for step in range(8):  # across episode ends (3 steps) and their autoresets
        actions = np.array([step % 9, (step * 5) % 9])
        assert np.array_equal(sync.step(actions)[0], batched.step(actions)[0])
    sync.close()
    batched.close()
    with pytest.raises(ValueError, match="image observations"):
        make_env("reach-3dof", obs_mode="state", frame_stack=2)
    with pytest.raises(ValueError, match="at least 1"):
        make_env("reach-3dof", frame_stack=0)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_env_states_with_frame_stacks_continue_exactly(mode: str) -> None:
    """States read mid-episode, written into fresh envs with the last observations: the next
    steps' stacks (and autoresets) are those of the envs that were never stopped."""
    kw = {"obs_mode": "pixels", "image_size": 24, "frame_stack": 3, "max_steps": 5}
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-1, 1, (2, 2)) for _ in range(9)]
    first = make_vector_env("dmc-reacher-easy", 2, mode, **kw)
    obs = first.reset(seed=7)[0]
    for a in actions[:3]:
        obs = first.step(a)[0]
    states = get_env_states(first)
    fresh = make_vector_env("dmc-reacher-easy", 2, mode, **kw)
    fresh.reset(seed=99)  # other episodes, other stacks, until the states come in
    set_env_states(fresh, states, obs)
    for a in actions[3:]:  # across the episode end at step 5 and its autoreset
        assert np.array_equal(first.step(a)[0], fresh.step(a)[0])
    with pytest.raises(ValueError, match="2 observations needed"):
        set_env_states(fresh, states, obs[:1])
    first.close()
    fresh.close()
