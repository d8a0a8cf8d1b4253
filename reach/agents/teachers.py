"""Scripted teachers that see the arm's true state: the ceiling every pixel policy is
compared with, and the labels a distilled student imitates.

Both act on the arm tasks' state vector (``obs_mode="state"``: sine and cosine of each
joint angle, fingertip xy, target xy) or on a perception module's estimate of it, so the
same controller serves as a privileged teacher and as the controller of a modular policy.

A greedy step toward the target in the plane gets stuck at the joint limits (the base
joint cannot turn through the back of its range), so both teachers plan in joint space:
of the poses whose fingertip lies on the target (inverse kinematics over the redundant
last-link orientation, elbow up and down, inside the limits) they head for the one
nearest the current pose, and for a target beyond reach (an estimate of one) they stretch
out toward it (:func:`planned_pose`). The joint box is convex, so the straight way there never
leaves the limits.

- :class:`PlannedReachTeacher` (discrete actions): of the joint steps toward that pose,
  the one whose predicted fingertip lies nearest the target (nearest by L1 distance: one
  joint moves per step); once every joint is within half a step of it, the step (or hold)
  that brings the fingertip nearest. The predicted fingertip is the state's fingertip plus
  the step's displacement by forward kinematics at the state's joint angles: exact on the
  true state, and on an estimate it keeps the estimated fingertip (a direct image
  measurement) instead of compounding angle errors down the chain.
- :class:`PlannedReachContinuousTeacher` (continuous actions): every joint toward that pose
  at once (nearest by the largest joint difference), at most ``max_joint_change`` each.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from reach.sim.task import ArmTaskConfig, clip_angles

IK_ORIENTATIONS = 180
"""Orientations of the last link tried by the inverse kinematics of a 3-joint arm."""


def split_state(state: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles, fingertip xy and target xy of one state vector (see the module)."""
    state = np.asarray(state, dtype=np.float64)
    if state.shape != (2 * n_joints + 4,):
        raise ValueError(
            f"state: expected {2 * n_joints + 4} values for {n_joints} joints, got {state.shape}"
        )
    angles = np.arctan2(state[:n_joints], state[n_joints : 2 * n_joints])
    return angles, state[2 * n_joints : 2 * n_joints + 2], state[2 * n_joints + 2 :]


def state_vector(angles: np.ndarray, fingertip: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The state vector of joint angles, fingertip xy and target xy (float32); of a batch
    ``(..., 2n + 4)`` when the inputs have leading axes."""
    angles = np.asarray(angles, dtype=np.float64)
    parts = [np.sin(angles), np.cos(angles), np.asarray(fingertip)[..., :2], np.asarray(target)[..., :2]]
    return np.concatenate(parts, axis=-1).astype(np.float32)


def state_of_info(info: dict[str, Any]) -> np.ndarray:
    """The true state vector in an arm env's ``info`` (of every env in a vector env's)."""
    return state_vector(info["joint_angles"], info["fingertip"], info["target"])


def fingertips(poses: np.ndarray, link_lengths: tuple[float, ...]) -> np.ndarray:
    """Planar fingertip positions ``(K, 2)`` of joint-angle rows ``(K, n)`` (the last row of
    :func:`reach.sim.task.planar_chain` for each)."""
    cumulative = np.cumsum(poses, axis=1)
    lengths = np.asarray(link_lengths, dtype=np.float64)
    return np.stack([np.cos(cumulative) @ lengths, np.sin(cumulative) @ lengths], axis=1)


def _wrap(angles: np.ndarray) -> np.ndarray:
    return (angles + np.pi) % (2 * np.pi) - np.pi


def inverse_kinematics(target: np.ndarray, task: ArmTaskConfig) -> np.ndarray:
    """Poses ``(K, n)`` inside the joint limits whose fingertip lies on ``target``: for 3
    joints, one pose per elbow branch for each of :data:`IK_ORIENTATIONS` last-link
    orientations that admit one; for 2, the two branches; for 1, the bearing. Empty when
    the target is out of reach."""
    lengths = np.asarray(task.link_lengths, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    n = task.n_joints
    if n == 1:
        poses = np.array([[np.arctan2(target[1], target[0])]])
    else:
        l1, l2 = lengths[0], lengths[1]
        if n == 3:
            phi = np.linspace(-np.pi, np.pi, IK_ORIENTATIONS, endpoint=False)
            wrist = target[None] - lengths[2] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        else:
            phi, wrist = np.zeros(1), target[None]
        cos2 = (np.sum(wrist**2, axis=1) - l1**2 - l2**2) / (2 * l1 * l2)
        ok = np.abs(cos2) <= 1.0
        wrist, phi, cos2 = wrist[ok], phi[ok], cos2[ok]
        poses = []
        for sign in (1.0, -1.0):
            q2 = sign * np.arccos(cos2)
            q1 = np.arctan2(wrist[:, 1], wrist[:, 0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
            columns = [q1, q2] if n == 2 else [q1, q2, phi - q1 - q2]
            poses.append(np.stack(columns, axis=1))
        poses = np.concatenate(poses) if poses else np.zeros((0, n))
    poses = _wrap(poses)
    low = np.array([lo for lo, _ in task.joint_limits])
    high = np.array([hi for _, hi in task.joint_limits])
    return poses[np.all((poses >= low) & (poses <= high), axis=1)]


def nearest_pose(
    angles: np.ndarray, target: np.ndarray, task: ArmTaskConfig, order: float
) -> np.ndarray | None:
    """The pose reaching ``target`` nearest ``angles`` in the ``order``-norm (1: one joint
    moves per step; ``inf``: all move together), or ``None`` when none is within the limits."""
    poses = inverse_kinematics(target, task)
    if not len(poses):
        return None
    return poses[int(np.argmin(np.linalg.norm(poses - angles[None], ord=order, axis=1)))]


def planned_pose(angles: np.ndarray, target: np.ndarray, task: ArmTaskConfig, order: float) -> np.ndarray:
    """The pose a teacher heads for: :func:`nearest_pose` when a pose reaches ``target``,
    otherwise the arm stretched out along the target's bearing (the base joint clipped to
    its limits), whose fingertip lies nearest a target beyond its reach. A true target is
    always reachable (:func:`reach.sim.task.sample_episode`); an estimate of one may lie a
    few centimetres beyond reach, where a greedy step stalls in a local minimum."""
    goal = nearest_pose(angles, target, task, order)
    if goal is not None:
        return goal
    goal = np.zeros(task.n_joints)
    low, high = task.joint_limits[0]
    goal[0] = np.clip(np.arctan2(target[1], target[0]), low, high)
    return goal


@dataclass(frozen=True)
class PlannedReachTeacher:
    """Discrete actions of Zhang et al.'s set (action ``3*j + k`` moves joint ``j`` by
    ``(-step, 0, +step)[k]``), planned in joint space (see the module)."""

    task: ArmTaskConfig

    @property
    def n_actions(self) -> int:
        """Three per joint."""
        return 3 * self.task.n_joints

    def predicted_distances(self, state: np.ndarray) -> np.ndarray:
        """Distance from the target of the fingertip after each action, ``(n_actions,)``."""
        cfg = self.task
        angles, fingertip, target = split_state(state, cfg.n_joints)
        n = cfg.n_joints
        deltas = np.zeros((3 * n, n))
        deltas[np.arange(3 * n), np.arange(3 * n) // 3] = (np.arange(3 * n) % 3 - 1) * cfg.joint_step
        stepped = np.vstack([angles[None], clip_angles(angles[None] + deltas, cfg.joint_limits)])
        tips = fingertips(stepped, cfg.link_lengths)
        return np.linalg.norm(fingertip[None] + (tips[1:] - tips[0]) - target[None], axis=1)

    def act_one(self, state: np.ndarray) -> int:
        """The action for one state vector."""
        cfg = self.task
        angles, _, target = split_state(state, cfg.n_joints)
        distances = self.predicted_distances(state)
        gap = planned_pose(angles, target, cfg, order=1) - angles
        toward = [3 * j + (2 if gap[j] > 0 else 0) for j in range(cfg.n_joints)]
        toward = [a for a in toward if abs(gap[a // 3]) > cfg.joint_step / 2]
        if toward:
            return int(min(toward, key=lambda a: (distances[a], a)))
        return int(np.argmin(distances))  # at the planned pose: the nearest step or hold

    def act(self, states: np.ndarray) -> np.ndarray:
        """Actions ``(B,)`` for a batch of state vectors ``(B, 2n + 4)``."""
        return np.array([self.act_one(s) for s in np.atleast_2d(states)], dtype=np.int64)


@dataclass(frozen=True)
class PlannedReachContinuousTeacher:
    """Continuous actions in ``[-1, 1]`` per joint, planned in joint space (see the module)."""

    task: ArmTaskConfig

    def act_one(self, state: np.ndarray) -> np.ndarray:
        """The action for one state vector."""
        cfg = self.task
        angles, _, target = split_state(state, cfg.n_joints)
        goal = planned_pose(angles, target, cfg, order=np.inf)
        return np.clip((goal - angles) / cfg.max_joint_change, -1.0, 1.0).astype(np.float32)

    def act(self, states: np.ndarray) -> np.ndarray:
        """Actions ``(B, n)`` for a batch of state vectors ``(B, 2n + 4)``."""
        return np.stack([self.act_one(s) for s in np.atleast_2d(states)])


Teacher = PlannedReachTeacher | PlannedReachContinuousTeacher


def make_teacher(task: ArmTaskConfig, action_mode: str) -> Teacher:
    """The scripted teacher for ``action_mode`` (``discrete`` or ``continuous``)."""
    if action_mode == "discrete":
        return PlannedReachTeacher(task)
    if action_mode == "continuous":
        return PlannedReachContinuousTeacher(task)
    raise ValueError(f"teacher: action_mode must be discrete or continuous, got {action_mode!r}")
