"""The gymnasium env of the planar reaching arm (``reach/Reach3DoF-v0``, ``reach/Reach2DoF-v0``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from reach.sim import task as T
from reach.sim.common import RenderedEnv, bounded_space, continuous_actions, pixel_space
from reach.sim.model import CAMERA, build_model
from reach.sim.physics import ArmPhysics
from reach.sim.render import Renderer, RenderTarget, domains


class ReachEnv(RenderedEnv):
    """A planar arm reaching a target on a table, seen by a fixed overhead camera.

    Args:
        task: registered arm preset (``reach-3dof``, ``reach-2dof``).
        obs_mode: ``pixels`` (``image_size`` square uint8 RGB from the camera) or ``state``
            (sin and cos of each joint angle, fingertip xy, target xy; float32).
        action_mode: ``discrete`` (Zhang et al.'s set: action ``3*j + k`` moves joint ``j``
            by ``(-joint_step, 0, +joint_step)[k]``; 9 actions for 3 joints) or
            ``continuous`` (``[-1, 1]`` per joint times ``max_joint_change`` radians).
        domain: renderer and appearance (see :mod:`reach.vision.domains`).
        image_size: observation height and width in pixels.
        render_mode: ``None`` or ``rgb_array`` (the camera image at ``image_size``).
        config: a whole :class:`reach.sim.task.ArmTaskConfig` in place of the task's preset.
        reward, max_steps, joint_step, max_joint_change, success_radius, success_bonus,
        step_cost, idle_penalty: keyword overrides of the config's field of that name
            (:attr:`OVERRIDES`; ``None`` keeps it).

    Episodes end with ``terminated`` when the fingertip comes within ``success_radius``
    (0.07 m by default: the radius of the target disc)
    of the target centre, and ``truncated`` at ``max_steps``. ``info`` carries
    ``distance``, ``success``, ``joint_angles``, ``fingertip``, ``target`` and
    ``target_color`` (the target's nominal RGB in the episode's room: how the task names its
    goal, :func:`reach.vision.domains.nominal_target_color`) and ``step`` (0 after a reset).
    """

    OVERRIDES = (
        "reward",
        "max_steps",
        "joint_step",
        "max_joint_change",
        "success_radius",
        "success_bonus",
        "step_cost",
        "idle_penalty",
    )

    CONFIG = T.ArmTaskConfig
    KIND = "an arm task"
    DEFAULTS = {"task": "reach-3dof", "action_mode": "discrete"}

    def _build(self, cfg: T.ArmTaskConfig, overrides: dict[str, Any]) -> None:
        self.physics = ArmPhysics(build_model(cfg, self.image_size, self.image_size))
        self._renderer: Renderer = domains().renderer(
            self.domain,
            RenderTarget(
                self.physics.model,
                self.physics.data,
                self.image_size,
                self.image_size,
                CAMERA,
                self.physics,
            ),
        )
        n = cfg.n_joints
        self.action_space = (
            spaces.Discrete(3 * n) if self.action_mode == "discrete" else continuous_actions(n)
        )
        if self.obs_mode == "pixels":
            self.observation_space = pixel_space(self.image_size)
        else:
            r = cfg.reach
            self.observation_space = bounded_space([-1.0] * 2 * n + [-r] * 4, [1.0] * 2 * n + [r] * 4)
        self._steps = 0

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Sample initial joint angles and a reachable target from the env's generator."""
        super().reset(seed=seed)
        start, goal = T.sample_episode(self.np_random, self.cfg)
        # The appearance gets its own stream, drawn after the episode: the same seed gives
        # the same pose and target in every domain, whatever a domain samples.
        appearance_rng = self._appearance_rng()
        self.physics.set_target(goal)
        self.physics.set_joint_angles(start)
        self._renderer.reset(appearance_rng)
        self._steps = 0
        self._frame = None
        return self._observe(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply one joint command; see the class docstring for the action sets."""
        q = before = self.physics.joint_angles()
        previous = self.physics.fingertip_to_target()
        if self.action_mode == "discrete":
            q = T.apply_discrete(q, self._check_discrete(action), self.cfg.joint_step, self.cfg.joint_limits)
        else:
            q = T.apply_continuous(
                q, self._check_continuous(action), self.cfg.max_joint_change, self.cfg.joint_limits
            )
        idle = bool(np.array_equal(q, before))
        self.physics.set_joint_angles(q)
        self._steps += 1
        self._frame = None
        distance = self.physics.fingertip_to_target()
        success = T.is_success(distance, self.cfg.success_radius)
        reward = T.reward(distance, success, self.cfg.reward, self.cfg.success_bonus, previous)
        reward -= self.cfg.step_cost + (self.cfg.idle_penalty if idle else 0.0)
        terminated = success
        truncated = not terminated and self._steps >= self.cfg.max_steps
        return self._observe(), reward, terminated, truncated, self._info(distance, success)

    # -- helpers ------------------------------------------------------------------------------
    def _mj(self) -> tuple[Any, Any]:
        return self.physics.model, self.physics.data

    def _observe(self) -> np.ndarray:
        if self.obs_mode == "pixels":
            return self._image()
        q = self.physics.joint_angles()
        parts = [np.sin(q), np.cos(q), self.physics.fingertip_xy(), self.physics.target_xy()]
        return np.concatenate(parts).astype(np.float32)

    def _info(self, distance: float | None = None, success: bool | None = None) -> dict[str, Any]:
        if distance is None:
            distance = self.physics.fingertip_to_target()
            success = T.is_success(distance, self.cfg.success_radius)
        return {
            "distance": distance,
            "success": bool(success),
            "joint_angles": self.physics.joint_angles(),
            "fingertip": self.physics.fingertip_xy(),
            "target": self.physics.target_xy(),
            "target_color": domains().target_color(self._renderer),
            "step": self._steps,
        }
