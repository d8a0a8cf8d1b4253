"""Tier 1-2: the scripted teachers (pure functions), and their success on state observations."""

from __future__ import annotations

import numpy as np
import pytest

from reach.agents.teachers import (
    PlannedReachContinuousTeacher,
    PlannedReachTeacher,
    fingertips,
    inverse_kinematics,
    make_teacher,
    split_state,
    state_vector,
)
from reach.eval.harness import episode_seeds
from reach.runs.rollout import rollout
from reach.sim import get_task, make_env
from reach.sim.task import apply_discrete, planar_chain

ARM = get_task("reach-3dof").config


def test_state_vectors_round_trip_and_refuse_the_wrong_length() -> None:
    angles = np.array([0.3, -1.2, 2.0])
    state = state_vector(angles, [0.1, 0.2], [0.5, -0.4])
    back, tip, target = split_state(state, 3)
    np.testing.assert_allclose(back, angles, atol=1e-6)
    np.testing.assert_allclose(tip, [0.1, 0.2], atol=1e-7)
    np.testing.assert_allclose(target, [0.5, -0.4], atol=1e-7)
    with pytest.raises(ValueError, match="expected 10 values for 3 joints"):
        split_state(state[:-1], 3)


def test_fingertips_are_the_chains_last_point() -> None:
    poses = np.random.default_rng(0).uniform(-2, 2, (5, 3))
    expected = np.array([planar_chain(q, ARM.link_lengths)[-1] for q in poses])
    np.testing.assert_allclose(fingertips(poses, ARM.link_lengths), expected, atol=1e-12)
    # hand-computed: stretched along x, then the last link turned a right angle
    np.testing.assert_allclose(
        fingertips(np.array([[0.0, 0.0, np.pi / 2]]), (1.0, 1.0, 0.5)), [[2.0, 0.5]], atol=1e-12
    )


def test_inverse_kinematics_poses_reach_the_target_inside_the_limits() -> None:
    target = np.array([0.4, -0.5])
    poses = inverse_kinematics(target, ARM)
    assert len(poses) > 10
    np.testing.assert_allclose(
        fingertips(poses, ARM.link_lengths), np.repeat(target[None], len(poses), 0), atol=1e-9
    )
    low, high = np.array(ARM.joint_limits).T
    assert np.all((poses >= low) & (poses <= high))
    assert len(inverse_kinematics(np.array([2.0, 0.0]), ARM)) == 0  # out of reach


def test_the_discrete_teacher_steps_toward_a_pose_on_the_target() -> None:
    teacher = PlannedReachTeacher(ARM)
    angles = np.zeros(3)
    tip = planar_chain(angles, ARM.link_lengths)[-1]
    target = planar_chain(np.array([0.3, 0.0, 0.0]), ARM.link_lengths)[-1]  # joint 1 up by 0.3
    action = teacher.act(state_vector(angles, tip, target)[None])[0]
    assert action == 2  # joint 0, +step
    # on the target itself it holds (or steps no further away)
    d = teacher.predicted_distances(state_vector(angles, tip, tip))
    assert d[teacher.act(state_vector(angles, tip, tip)[None])[0]] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("start", [(-2.0, 2.0, 1.5), (2.5, -2.0, 0.5), (0.0, 2.4, 2.4)])
def test_the_discrete_teacher_stretches_toward_an_estimate_beyond_reach(start: tuple[float, ...]) -> None:
    """An estimated target 3 cm beyond reach: the arm stretches out along its bearing and
    ends 3 cm from it, within the success radius, where a greedy step stalls farther off."""
    teacher = PlannedReachTeacher(ARM)
    target = np.array([np.cos(-0.5), np.sin(-0.5)]) * (sum(ARM.link_lengths) + 0.03)
    angles = np.array(start)
    for _ in range(100):
        tip = planar_chain(angles, ARM.link_lengths)[-1]
        action = teacher.act(state_vector(angles, tip, target)[None])[0]
        angles = apply_discrete(angles, int(action), ARM.joint_step, ARM.joint_limits)
    distance = np.linalg.norm(planar_chain(angles, ARM.link_lengths)[-1] - target)
    assert distance == pytest.approx(0.03, abs=1e-6)


def test_the_continuous_teacher_moves_every_joint_at_most_one_full_action() -> None:
    teacher = PlannedReachContinuousTeacher(ARM)
    angles = np.array([0.0, 0.5, -0.5])
    goal = np.array([0.05, 0.45, -0.2])
    target = planar_chain(goal, ARM.link_lengths)[-1]
    action = teacher.act(state_vector(angles, planar_chain(angles, ARM.link_lengths)[-1], target)[None])[0]
    assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
    assert np.max(np.abs(action)) == pytest.approx(1.0)  # the largest gap is more than one step


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_teachers_reach_nearly_every_target_on_state_observations(mode: str) -> None:
    """The ceiling of the pixel policies (BENCHMARKS.md records 1,000 episodes)."""
    teacher = make_teacher(ARM, mode)
    env = make_env("reach-3dof", obs_mode="state", action_mode=mode)
    episodes = rollout(env, lambda obs, info: teacher.act(obs[None])[0], episode_seeds(0, 60))
    env.close()
    assert np.mean([e.info["success"] for e in episodes]) >= 0.98


def test_an_unknown_action_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="discrete or continuous"):
        make_teacher(ARM, "torque")
