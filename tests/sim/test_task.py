"""Tier 1: the task's pure functions against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach.sim import task as T
from reach.sim.registry import UnknownNameError, get_task, task_names


def test_planar_chain_hand_computed() -> None:
    pts = T.planar_chain(np.array([math.pi / 2, -math.pi / 2]), (1.0, 2.0))
    np.testing.assert_allclose(pts, [[0, 0], [0, 1], [2, 1]], atol=1e-12)


def test_short_way_blocked_when_the_short_turn_leaves_the_base_range() -> None:
    cfg = T.ArmTaskConfig()  # first joint in [-2.6, 2.6]
    straight = np.array([2.0, 0.0, 0.0])  # the fingertip's bearing is 2.0 rad
    at = lambda bearing: 0.8 * np.array([math.cos(bearing), math.sin(bearing)])  # noqa: E731
    assert T.short_way_blocked(straight, at(-2.8), cfg)  # short way: +1.48 rad, to 3.48
    assert not T.short_way_blocked(straight, at(1.0), cfg)
    assert not T.short_way_blocked(straight, at(2.5), cfg)
    assert not T.short_way_blocked(-straight, at(-2.5), cfg)
    assert T.short_way_blocked(-straight, at(2.8), cfg)


def test_discrete_actions_follow_zhang_layout() -> None:
    limits = ((-1.0, 1.0),) * 3
    q = np.zeros(3)
    np.testing.assert_allclose(T.apply_discrete(q, 0, 0.1, limits), [-0.1, 0, 0])
    np.testing.assert_allclose(T.apply_discrete(q, 1, 0.1, limits), [0, 0, 0])
    np.testing.assert_allclose(T.apply_discrete(q, 5, 0.1, limits), [0, 0.1, 0])
    np.testing.assert_allclose(T.apply_discrete(q, 8, 0.1, limits), [0, 0, 0.1])
    # clipped at the limit
    np.testing.assert_allclose(T.apply_discrete(np.array([1.0, 0, 0]), 2, 0.1, limits), [1.0, 0, 0])


def test_continuous_actions_scale_and_clip() -> None:
    limits = ((-1.0, 1.0),) * 2
    out = T.apply_continuous(np.array([0.0, 0.95]), np.array([0.5, 3.0]), 0.2, limits)
    np.testing.assert_allclose(out, [0.1, 1.0])


def test_reward_kinds() -> None:
    assert T.reward(0.3, False, "dense", 10.0) == pytest.approx(-0.3)
    assert T.reward(0.05, True, "dense", 10.0) == pytest.approx(9.95)
    assert T.reward(0.3, False, "sparse", 10.0) == 0.0
    assert T.reward(0.05, True, "sparse", 10.0) == 10.0
    assert T.reward(0.3, False, "progress", 10.0, previous_distance=0.35) == pytest.approx(0.5)
    assert T.reward(0.05, True, "progress", 10.0, previous_distance=0.1) == pytest.approx(10.5)
    assert T.reward(0.4, False, "progress", 10.0, previous_distance=0.3) == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="dense, progress, sparse"):
        T.reward(0.1, False, "shaped", 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="previous distance"):
        T.reward(0.1, False, "progress", 1.0)


def test_success_radius_is_inclusive() -> None:
    assert T.is_success(0.07, 0.07)
    assert not T.is_success(0.0701, 0.07)


@pytest.mark.parametrize("name", ["reach-3dof", "reach-2dof"])
def test_sampled_targets_are_reachable_and_apart(name: str) -> None:
    cfg = get_task(name).config
    rng = np.random.default_rng(0)
    for _ in range(200):
        start, goal = T.sample_episode(rng, cfg)
        lows, highs = np.array(cfg.joint_limits).T
        assert np.all(start >= lows) and np.all(start <= highs)
        assert cfg.min_target_radius <= np.linalg.norm(goal) <= cfg.reach + 1e-9
        tip = T.planar_chain(start, cfg.link_lengths)[-1]
        assert np.linalg.norm(goal - tip) >= cfg.min_target_distance


def test_sampling_is_seeded() -> None:
    cfg = get_task("reach-3dof").config
    a = T.sample_episode(np.random.default_rng(5), cfg)
    b = T.sample_episode(np.random.default_rng(5), cfg)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_registry_refuses_unknown_with_valid_names() -> None:
    with pytest.raises(
        UnknownNameError, match="valid: dmc-reacher-easy, dmc-reacher-hard, reach-2dof, reach-3dof"
    ):
        get_task("reach-9dof")
    assert task_names() == ["reach-3dof", "reach-2dof", "dmc-reacher-easy", "dmc-reacher-hard"]


@pytest.mark.parametrize(
    ("field", "value"),
    [("joint_step", 0.0), ("max_steps", 0), ("success_radius", -1.0), ("reward", "nope")],
)
def test_bad_config_names_the_field(field: str, value: object) -> None:
    import dataclasses

    cfg = dataclasses.replace(get_task("reach-3dof").config, **{field: value})
    with pytest.raises(ValueError, match=field):
        cfg.validate()
