"""Tier 2: contract tests over every registered task, observation mode and action mode."""

from __future__ import annotations

import gc
import itertools
import json
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from reach.sim import TASKS, make_env
from reach.sim.registry import UnknownNameError
from reach.sim.render import CONTEXTS

SIZE = 32
COMBOS = list(itertools.product(TASKS, ["pixels", "state"], ["discrete", "continuous"]))
IDS = [f"{t}-{o}-{a}" for t, o, a in COMBOS]


def _make(task: str, obs_mode: str, action_mode: str, **kw: object) -> gym.Env:
    return make_env(task, obs_mode=obs_mode, action_mode=action_mode, image_size=SIZE, **kw)


def _rollout(env: gym.Env, seed: int, steps: int) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs.copy()]
    for _ in range(steps):
        obs, *_ = env.step(env.action_space.sample())
        out.append(obs.copy())
    return out


@pytest.mark.parametrize(("task", "obs_mode", "action_mode"), COMBOS, ids=IDS)
def test_spaces_dtypes_finite(task: str, obs_mode: str, action_mode: str) -> None:
    env = _make(task, obs_mode, action_mode)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    if obs_mode == "pixels":
        assert obs.shape == (SIZE, SIZE, 3) and obs.dtype == np.uint8
        assert obs.std() > 0, "a blank image"
    else:
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    if action_mode == "discrete":
        assert isinstance(env.action_space, gym.spaces.Discrete)
        assert env.action_space.n == 3 * len(info["joint_angles"])
    else:
        assert isinstance(env.action_space, gym.spaces.Box)
        assert env.action_space.shape == info["joint_angles"].shape
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward) and isinstance(reward, float)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
    for key in ("distance", "success", "joint_angles", "fingertip", "target"):
        assert key in info
    assert info["distance"] == pytest.approx(np.linalg.norm(info["fingertip"] - info["target"]))
    env.close()


@pytest.mark.parametrize(("task", "obs_mode", "action_mode"), COMBOS, ids=IDS)
def test_check_env_without_warnings(task: str, obs_mode: str, action_mode: str) -> None:
    env = _make(task, obs_mode, action_mode, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("task", list(TASKS))
def test_same_seed_same_images_byte_for_byte(task: str) -> None:
    a = _rollout(_make(task, "pixels", "continuous"), seed=7, steps=6)
    b = _rollout(_make(task, "pixels", "continuous"), seed=7, steps=6)
    c = _rollout(_make(task, "pixels", "continuous"), seed=8, steps=6)
    assert all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))
    assert a[0].tobytes() != c[0].tobytes()


@pytest.mark.parametrize("task", ["reach-3dof", "reach-2dof"])
def test_arm_success_terminates_with_bonus(task: str) -> None:
    env = _make(task, "state", "discrete")
    env.reset(seed=0)
    physics = env.unwrapped.physics
    physics.set_target(physics.fingertip_xy() + np.array([0.01, 0.0]))
    hold = 1  # action 3*0 + 1: joint 0, hold
    _, reward, terminated, truncated, info = env.step(hold)
    assert terminated and not truncated and info["success"]
    assert reward == pytest.approx(-info["distance"] + env.unwrapped.cfg.success_bonus)


@pytest.mark.parametrize("task", ["dmc-reacher-easy", "dmc-reacher-hard"])
def test_dmc_success_terminates_when_asked(task: str) -> None:
    env = _make(task, "state", "continuous", terminate_on_success=True)
    env.reset(seed=0)
    physics = env.unwrapped._physics
    physics.named.model.geom_pos["target", :2] = physics.named.data.geom_xpos["finger", :2]
    physics.forward()
    _, reward, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["success"] and terminated
    assert reward > 0.9  # the suite's tolerance reward, summed over 2 repeats


def test_dmc_action_repeat_keeps_the_suites_episode_length() -> None:
    env = _make("dmc-reacher-easy", "state", "continuous", action_repeat=4)
    cfg = env.unwrapped.cfg
    assert (cfg.action_repeat, cfg.max_steps) == (4, 250)  # 1,000 control steps, as at the preset's 2
    env.reset(seed=0)
    physics = env.unwrapped._physics
    t0 = physics.data.time
    env.step(np.zeros(2, dtype=np.float32))
    assert physics.data.time == pytest.approx(t0 + 4 * env.unwrapped._env.control_timestep())
    assert _make("dmc-reacher-easy", "state", "continuous", action_repeat=3).unwrapped.cfg.max_steps == 334
    explicit = _make("dmc-reacher-easy", "state", "continuous", action_repeat=4, max_steps=7)
    assert explicit.unwrapped.cfg.max_steps == 7
    with pytest.raises(ValueError, match="action_repeat: must be at least 1"):
        _make("dmc-reacher-easy", "state", "continuous", action_repeat=0)


@pytest.mark.parametrize("task", list(TASKS))
def test_step_limit_truncates(task: str) -> None:
    env = _make(task, "state", "discrete", max_steps=4)
    env.reset(seed=3)
    flags = []
    for _ in range(4):
        _, _, terminated, truncated, _ = env.step(1)
        flags.append((terminated, truncated))
    assert flags[:3] == [(False, False)] * 3 or any(t for t, _ in flags)
    assert flags[-1][1] or any(t for t, _ in flags)


def test_sparse_reward_option() -> None:
    env = _make("reach-3dof", "state", "discrete", reward="sparse")
    env.reset(seed=0)
    _, reward, terminated, _, _ = env.step(1)
    assert reward == (10.0 if terminated else 0.0)


@pytest.mark.parametrize("task", ["reach-3dof", "reach-2dof"])
def test_idle_penalty_costs_holds_and_pushes_against_limits_only(task: str) -> None:
    plain = _make(task, "state", "discrete", reward="progress")
    env = _make(task, "state", "discrete", reward="progress", idle_penalty=0.5)
    n = env.unwrapped.cfg.n_joints
    for e in (plain, env):
        e.reset(seed=3)
    # action 3*j + 1 holds joint j; moving joint 0 down (action 0) changes the pose
    assert env.step(1)[1] == pytest.approx(plain.step(1)[1] - 0.5) == pytest.approx(-0.5)
    moved_plain, moved = plain.step(0)[1], env.step(0)[1]
    assert moved == pytest.approx(moved_plain) and moved != pytest.approx(-0.5)
    # drive the last joint to its upper limit, then push once more
    low, high = env.unwrapped.cfg.joint_limits[n - 1]
    for _ in range(int(np.ceil((high - low) / env.unwrapped.cfg.joint_step)) + 1):
        _, _, terminated, _, info = env.step(3 * (n - 1) + 2)
        assert not terminated, "seed 3 reaches no target on the way"
    assert info["joint_angles"][n - 1] == pytest.approx(high)
    assert env.step(3 * (n - 1) + 2)[1] == pytest.approx(-0.5)


@pytest.mark.parametrize("name", ["step_cost", "idle_penalty"])
def test_reward_terms_are_refused_when_negative(name: str) -> None:
    with pytest.raises(ValueError, match=f"{name}: must be >= 0"):
        _make("reach-3dof", "state", "discrete", **{name: -0.1})


def test_step_cost_is_taken_from_every_step() -> None:
    plain = _make("reach-3dof", "state", "discrete", reward="progress")
    env = _make("reach-3dof", "state", "discrete", reward="progress", step_cost=0.2, idle_penalty=0.5)
    for e in (plain, env):
        e.reset(seed=3)
    assert env.step(0)[1] == pytest.approx(plain.step(0)[1] - 0.2)  # a move
    assert env.step(1)[1] == pytest.approx(-0.7)  # a hold: step cost and idle penalty


def test_episode_is_the_same_in_every_obs_mode() -> None:
    a = _make("reach-3dof", "pixels", "discrete")
    b = _make("reach-3dof", "state", "discrete")
    _, ia = a.reset(seed=11)
    _, ib = b.reset(seed=11)
    np.testing.assert_array_equal(ia["joint_angles"], ib["joint_angles"])
    np.testing.assert_array_equal(ia["target"], ib["target"])


def test_renderer_is_lazy_and_pickles_without_context() -> None:
    env = _make("reach-3dof", "pixels", "discrete")
    renderer = env.unwrapped._renderer
    assert renderer._renderer is None, "a GL context was made before the first render"
    env.reset(seed=0)
    assert renderer._renderer is not None
    clone = pickle.loads(pickle.dumps(renderer))
    assert clone._renderer is None
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"image_size": 0}, "image_size"),
        ({"image_size": -3}, "image_size"),
        ({"obs_mode": "depth"}, "valid: pixels, state"),
        ({"action_mode": "torque"}, "valid: continuous, discrete"),
        ({"domain": "mars"}, "unknown domain 'mars'; valid: synthetic, sim, randomized"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"max_steps": 0}, "max_steps"),
    ],
)
@pytest.mark.parametrize("task", ["reach-3dof", "dmc-reacher-easy"])
# gymnasium.make warns about an unknown render_mode before our env refuses it
@pytest.mark.filterwarnings("ignore:.*render_mode='ansi'.*:UserWarning")
def test_bad_arguments_are_refused_clearly(task: str, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_env(task, **kwargs)


def test_unknown_task_is_refused_with_valid_names() -> None:
    with pytest.raises(UnknownNameError, match="valid: dmc-reacher-easy"):
        make_env("reach-7dof")


@pytest.mark.parametrize("task", ["reach-3dof", "dmc-reacher-easy"])
def test_bad_actions_are_refused(task: str) -> None:
    env = _make(task, "state", "discrete")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside"):
        env.step(99)
    env = _make(task, "state", "continuous")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan] * env.action_space.shape[0]))


STATE_CASES = [
    ("reach-3dof", "sim"),
    ("reach-3dof", "randomized"),
    ("reach-3dof", "realistic"),
    ("reach-3dof", "readings:realistic"),
    ("reach-2dof", "synthetic"),
    ("dmc-reacher-easy", "sim"),
]


@pytest.mark.parametrize(("task", "domain"), STATE_CASES, ids=[f"{t}-{d}" for t, d in STATE_CASES])
def test_env_state_continues_the_episode_exactly(task: str, domain: str) -> None:
    """get_state in one env, set_state in a fresh one: the same steps, resets and images."""
    kw: dict[str, object] = {"domain": domain}
    if task.startswith("dmc"):
        kw["max_steps"] = 60  # so that the rollout crosses a reset
    a = _make(task, "pixels", "discrete", **kw).unwrapped
    a.reset(seed=3)
    for t in range(7):
        a.step(t % a.action_space.n)
    a.reset()  # a history of episodes behind the saved one
    a.step(0)
    state = json.loads(json.dumps(a.get_state()))  # JSON-safe
    b = _make(task, "pixels", "discrete", **kw).unwrapped
    b.reset(seed=99)
    b.set_state(state)
    steps = 0
    for t in range(150):  # crosses at least one reset for every task here
        ra, rb = a.step(t % a.action_space.n), b.step(t % a.action_space.n)
        assert np.array_equal(ra[0], rb[0]), f"image differs at step {t}"
        assert ra[1:4] == rb[1:4]
        if ra[2] or ra[3]:
            steps += 1
            assert np.array_equal(a.reset()[0], b.reset()[0])
    assert steps >= 1
    a.close()
    b.close()


def test_randomized_images_do_not_depend_on_earlier_episodes() -> None:
    """A plain-coloured episode after a patterned one renders as in a fresh env (this failed
    when plain colours unbound the texture: MuJoCo's context kept drawing the old one)."""
    a = _make("reach-3dof", "pixels", "discrete", domain="randomized").unwrapped
    a.reset(seed=0)
    for seed in range(1, 13):
        a.reset(seed=seed)
        fresh = _make("reach-3dof", "pixels", "discrete", domain="randomized").unwrapped
        fresh.reset(seed=seed)
        assert np.array_equal(a.step(0)[0], fresh.step(0)[0]), f"episode seed {seed}"
        fresh.close()
    a.close()


def test_set_state_refuses_another_model() -> None:
    state = _make("reach-3dof", "state", "discrete").unwrapped
    state.reset(seed=0)
    other = _make("dmc-reacher-easy", "state", "discrete").unwrapped
    other.reset(seed=0)
    with pytest.raises(ValueError, match="physics state"):
        other.set_state(state.get_state())


def _frames_of(envs: list[gym.Env], steps: int) -> np.ndarray:
    """Every env's frames, the envs stepped in turn (as a vector env's worker steps them)."""
    frames = [np.stack([env.reset(seed=10 + i)[0] for i, env in enumerate(envs)])]
    for i, env in enumerate(envs):
        env.action_space.seed(i)
    for _ in range(steps):
        row = []
        for env in envs:
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
            row.append(env.reset()[0] if terminated or truncated else obs)
        frames.append(np.stack(row))
    return np.stack(frames)


@pytest.mark.parametrize("task", TASKS)
def test_sim_envs_share_one_context_and_render_as_alone(task: str) -> None:
    """Envs of equal models in one process render through one GL context, with the images
    each would render through a context of its own."""
    before = len(CONTEXTS)
    shared = [_make(task, "pixels", "continuous", max_steps=30) for _ in range(3)]
    own = [_make(task, "pixels", "continuous", max_steps=30) for _ in range(3)]
    for env in own:
        env.unwrapped._renderer.share_context = False
    a = _frames_of(shared, 70)
    contexts = {id(env.unwrapped._renderer._renderer) for env in shared}
    if task.startswith("reach-"):  # dm_control writes each episode's target into its model
        assert len(contexts) == 1
    b = _frames_of(own, 70)
    assert len({id(env.unwrapped._renderer._renderer) for env in own}) == 3
    assert a.std() > 0
    np.testing.assert_array_equal(a, b)
    for env in shared + own:
        env.close()
    assert len(CONTEXTS) == before, "the last env to close frees the shared context"


def test_contexts_are_shared_only_between_equal_models_and_settings() -> None:
    before = len(CONTEXTS)
    envs = [
        _make("reach-3dof", "pixels", "discrete"),
        _make("reach-3dof", "pixels", "discrete"),
        make_env("reach-3dof", obs_mode="pixels", image_size=SIZE + 8),
        _make("reach-2dof", "pixels", "discrete"),
        _make("reach-3dof", "pixels", "discrete", domain="realistic"),
    ]
    for env in envs:
        env.reset(seed=0)
    # the two equal reach-3dof envs share; the realistic domain keeps a context of its own
    assert len(CONTEXTS) == before + 3
    envs[0].close()
    assert len(CONTEXTS) == before + 3
    assert envs[1].reset(seed=1)[0].std() > 0  # the remaining user still renders
    for env in envs[1:]:
        env.close()
    assert len(CONTEXTS) == before


def test_an_env_dropped_without_close_gives_its_context_back() -> None:
    before = len(CONTEXTS)
    env = _make("reach-3dof", "pixels", "discrete")
    env.reset(seed=0)
    assert len(CONTEXTS) == before + 1
    del env
    gc.collect()
    assert len(CONTEXTS) == before


def _render_after_fork(conn) -> None:  # type: ignore[no-untyped-def]
    a, b = _FORKED
    try:
        a.reset(seed=2)
        b.reset(seed=3)
        a.close()
        _FORKED.clear()
        del a
        gc.collect()
        conn.send(bool(b.reset(seed=4)[0].std() > 0))
    except Exception as exc:  # report to the parent rather than die silently
        conn.send(repr(exc))


_FORKED: list[gym.Env] = []


def test_envs_rendered_before_a_fork_render_in_the_child() -> None:
    """The child makes its own contexts; what the parent's renderers registered to release
    at collection does not free the child's context under a remaining env."""
    import multiprocessing as mp

    _FORKED[:] = [_make("reach-3dof", "pixels", "discrete") for _ in range(2)]
    for env in _FORKED:  # the only reference, so that the child can drop one
        env.reset(seed=0)
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_render_after_fork, args=(child,))
    proc.start()
    result = parent.recv() if parent.poll(60) else "no answer"
    proc.join(10)
    for env in _FORKED:
        env.close()
    _FORKED.clear()
    assert result is True, result


@pytest.mark.parametrize("task", ["reach-3dof", "dmc-reacher-easy"])
def test_an_env_takes_a_whole_task_config_and_refuses_an_unknown_option(task: str) -> None:
    import dataclasses

    from reach.sim import get_task

    preset = get_task(task).config
    config = dataclasses.replace(preset, max_steps=7)
    env = make_env(task, obs_mode="state", config=config)
    try:
        assert env.unwrapped.cfg.max_steps == 7
        env.reset(seed=0)
        steps = 0
        while not any(env.step(env.action_space.sample())[2:4]):
            steps += 1
        assert steps + 1 == 7
    finally:
        env.close()
    with pytest.raises(TypeError, match="unknown option 'max_step'; valid: "):
        make_env(task, obs_mode="state", max_step=3)
    with pytest.raises(ValueError, match="config: expected"):
        make_env(
            task,
            obs_mode="state",
            config=get_task(
                "reach-2dof" if task.startswith("dmc") else task.replace("reach-3dof", "dmc-reacher-easy")
            ).config,
        )
