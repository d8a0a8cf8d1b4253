"""Task side of the reaching simulator: configuration, episode sampling, reward, success.

Everything here is pure or takes an explicit ``np.random.Generator``; geometry comes from
:mod:`reach.sim.physics` (dm_control's split between physics and task).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

RewardKind = Literal["dense", "progress", "sparse", "dmc"]
REWARD_KINDS: tuple[str, ...] = ("dense", "progress", "sparse", "dmc")
PROGRESS_SCALE = 10.0
"""``progress`` reward per metre the fingertip moves towards the target."""
OBS_MODES: tuple[str, ...] = ("pixels", "state")
ACTION_MODES: tuple[str, ...] = ("discrete", "continuous")
ARM_REWARD_TERMS: tuple[str, ...] = ("step_cost", "idle_penalty")
"""Optional reward terms of :class:`ArmTaskConfig` (0 in the presets)."""


@dataclass(frozen=True)
class ArmTaskConfig:
    """A reaching task on the planar arm of ``assets/arm.xml``."""

    link_lengths: tuple[float, ...] = (0.36, 0.37, 0.23)
    """Length of each link in metres; the number of links is the number of joints."""
    joint_limits: tuple[tuple[float, float], ...] = ((-2.6, 2.6), (-2.5, 2.5), (-2.5, 2.5))
    """Range of each joint in radians."""
    joint_step: float = 0.1
    """Discrete actions: the increment (radians) one action adds to or removes from a joint."""
    max_joint_change: float = 0.1
    """Continuous actions: the joint change (radians) that an action of 1.0 makes."""
    success_radius: float = 0.07
    """Success when the fingertip is within this distance (metres) of the target centre."""
    max_steps: int = 100
    """Episode length; ``truncated`` is set at this step."""
    reward: RewardKind = "dense"
    """``dense``: minus the fingertip-target distance each step plus the bonus on success;
    ``progress``: 10 per metre of distance closed this step plus the bonus; ``sparse``: the
    bonus on success, 0 otherwise. ``progress`` is shaping with the potential ``-10 *
    distance`` left undiscounted: it keeps the best policy exactly only at ``gamma = 1``. At
    ``gamma < 1`` it equals Ng et al.'s potential-based shaping plus a cost of ``10 * (1 -
    gamma)`` per metre of distance each step (0.1 at ``gamma = 0.99``), which also favours
    being near the target."""
    success_bonus: float = 10.0
    """Reward added on the step that reaches the target."""
    step_cost: float = 0.0
    """Subtracted from the reward of every step. With the ``progress`` reward a loop (back and
    forth between two poses, or standing still) otherwise sums to zero, so its bootstrapped
    value can stay as high as the way to the target; the cost makes every loop lose."""
    idle_penalty: float = 0.0
    """Subtracted from the reward of a step that leaves every joint where it was: a hold
    action, or a push against a joint limit. Such a step loops back to the same state, the
    case DQN's bootstrapped values unlearn slowest (its value decays by ``gamma`` per target
    update); the penalty makes it worse than moving at once."""
    min_target_distance: float = 0.25
    """Targets are sampled at least this far from the initial fingertip (metres)."""
    min_target_radius: float = 0.2
    """Targets are sampled at least this far from the base (metres)."""

    @property
    def n_joints(self) -> int:
        """Number of revolute joints."""
        return len(self.link_lengths)

    @property
    def reach(self) -> float:
        """Maximum distance from the base to the fingertip."""
        return float(sum(self.link_lengths))

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first field that is out of range."""
        if not 1 <= self.n_joints <= 3:
            raise ValueError(f"link_lengths: the arm has 1 to 3 links, got {self.n_joints}")
        if any(length <= 0 for length in self.link_lengths):
            raise ValueError(f"link_lengths: must be positive, got {self.link_lengths}")
        if len(self.joint_limits) != self.n_joints:
            raise ValueError("joint_limits: one (low, high) pair per link is needed")
        if any(lo >= hi for lo, hi in self.joint_limits):
            raise ValueError(f"joint_limits: low must be below high, got {self.joint_limits}")
        for name in ("joint_step", "max_joint_change", "success_radius"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}: must be positive, got {getattr(self, name)}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps: must be at least 1, got {self.max_steps}")
        for name in ARM_REWARD_TERMS:
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")
        if self.reward not in ("dense", "progress", "sparse"):
            raise ValueError(f"reward: one of dense, progress, sparse for the arm, got {self.reward!r}")


@dataclass(frozen=True)
class DMCTaskConfig:
    """dm_control's suite reacher behind the same interface."""

    suite_task: Literal["easy", "hard"] = "easy"
    """dm_control reacher task: ``easy`` (large target) or ``hard`` (small target)."""
    action_repeat: int = 2
    """Physics control steps per env step (DrQ-v2 uses 2)."""
    max_steps: int = 500
    """Env steps per episode (1000 control steps at action_repeat 2, the suite's length)."""
    reward: RewardKind = "dmc"
    """``dmc``: the suite's own reward summed over the repeats (scores compare with
    published ones); ``dense``/``sparse`` as for the arm."""
    success_bonus: float = 10.0
    """Bonus for ``dense``/``sparse`` rewards."""
    terminate_on_success: bool = False
    """The suite runs full episodes; set True to end an episode at the target as the arm does."""
    discrete_torque: float = 1.0
    """Discrete actions: the torque (of the [-1, 1] range) one action applies to a joint."""

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first field that is out of range."""
        if self.action_repeat < 1:
            raise ValueError(f"action_repeat: must be at least 1, got {self.action_repeat}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps: must be at least 1, got {self.max_steps}")
        if self.reward not in REWARD_KINDS:
            raise ValueError(f"reward: one of {', '.join(REWARD_KINDS)}, got {self.reward!r}")
        if not 0 < self.discrete_torque <= 1:
            raise ValueError(f"discrete_torque: in (0, 1], got {self.discrete_torque}")


@dataclass(frozen=True)
class TaskSpec:
    """A registered task preset."""

    name: str
    gym_id: str
    description: str
    config: ArmTaskConfig | DMCTaskConfig = field(default_factory=ArmTaskConfig)


# --- pure functions ---------------------------------------------------------------------------


def planar_chain(angles: np.ndarray, link_lengths: tuple[float, ...]) -> np.ndarray:
    """Planar forward kinematics: ``(n_joints + 1, 2)`` positions of joints and fingertip.

    Row 0 is the base, row ``i`` the end of link ``i``; each joint angle is relative to the
    previous link, as in ``assets/arm.xml``.
    """
    cumulative = np.cumsum(np.asarray(angles, dtype=np.float64))
    steps = np.stack([np.cos(cumulative), np.sin(cumulative)], axis=1)
    steps *= np.asarray(link_lengths, dtype=np.float64)[:, None]
    return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def sample_angles(rng: np.random.Generator, limits: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Uniform joint angles inside the limits."""
    low = np.array([lo for lo, _ in limits])
    high = np.array([hi for _, hi in limits])
    return rng.uniform(low, high)


def sample_episode(
    rng: np.random.Generator, cfg: ArmTaskConfig, max_tries: int = 1000
) -> tuple[np.ndarray, np.ndarray]:
    """Sample initial joint angles and a reachable target (xy) for one episode.

    The target is the fingertip of a second random pose, so it is reachable by
    construction; poses are redrawn until it lies ``min_target_radius`` from the base and
    ``min_target_distance`` from the initial fingertip.
    """
    for _ in range(max_tries):
        start = sample_angles(rng, cfg.joint_limits)
        goal = planar_chain(sample_angles(rng, cfg.joint_limits), cfg.link_lengths)[-1]
        tip = planar_chain(start, cfg.link_lengths)[-1]
        if (
            np.linalg.norm(goal) >= cfg.min_target_radius
            and np.linalg.norm(goal - tip) >= cfg.min_target_distance
        ):
            return start, goal
    raise RuntimeError("could not sample a target with these min_target_* settings")


def short_way_blocked(start: np.ndarray, target: np.ndarray, cfg: ArmTaskConfig) -> bool:
    """Whether turning the first joint by the bearing from the fingertip to ``target``, the
    short way round, would leave that joint's range: the arm must then go the long way
    round, first away from the target (the episodes a one-step greedy policy stalls on)."""
    tip = planar_chain(start, cfg.link_lengths)[-1]
    turn = np.arctan2(target[1], target[0]) - np.arctan2(tip[1], tip[0])
    turn = (turn + np.pi) % (2 * np.pi) - np.pi
    low, high = cfg.joint_limits[0]
    return not low <= float(start[0]) + turn <= high


def apply_discrete(
    angles: np.ndarray, action: int, step: float, limits: tuple[tuple[float, float], ...]
) -> np.ndarray:
    """Zhang et al.'s action set: action ``3*j + k`` moves joint ``j`` by ``(-step, 0, +step)[k]``.

    So a 3-joint arm has 9 actions (per joint: down, hold, up), joint angles clipped to limits.
    """
    joint, kind = divmod(int(action), 3)
    new = np.array(angles, dtype=np.float64)
    new[joint] += (kind - 1) * step
    return clip_angles(new, limits)


def apply_continuous(
    angles: np.ndarray,
    action: np.ndarray,
    max_change: float,
    limits: tuple[tuple[float, float], ...],
) -> np.ndarray:
    """Add ``clip(action, -1, 1) * max_change`` to the joint angles, clipped to limits."""
    delta = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * max_change
    return clip_angles(np.asarray(angles, dtype=np.float64) + delta, limits)


def clip_angles(angles: np.ndarray, limits: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Clip each angle to its joint's range."""
    low = np.array([lo for lo, _ in limits])
    high = np.array([hi for _, hi in limits])
    return np.clip(angles, low, high)


def reward(
    distance: float, success: bool, kind: RewardKind, bonus: float, previous_distance: float | None = None
) -> float:
    """Reward for one step.

    ``dense`` is ``-distance (+ bonus)``; ``progress`` is
    ``PROGRESS_SCALE * (previous_distance - distance) (+ bonus)``; ``sparse`` is ``bonus`` or 0.
    """
    extra = bonus if success else 0.0
    if kind == "dense":
        return -float(distance) + extra
    if kind == "progress":
        if previous_distance is None:
            raise ValueError("reward: progress needs the previous distance")
        return PROGRESS_SCALE * (float(previous_distance) - float(distance)) + extra
    if kind == "sparse":
        return extra
    raise ValueError(f"reward: unknown kind {kind!r}; valid: dense, progress, sparse")


def is_success(distance: float, radius: float) -> bool:
    """Whether the fingertip is within ``radius`` of the target."""
    return bool(distance <= radius)
