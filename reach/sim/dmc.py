"""dm_control's suite reacher behind the arm env's interface (``reach/DMCReacherEasy-v0``).

Same arguments, spaces, ``info`` keys and domains as :class:`reach.sim.env.ReachEnv`, so
agents and evaluation treat it as one more task. Pixels are rendered by the domain's
renderer on the suite's own model (camera ``fixed``), with the buffer sized to the image
and shadows and reflections off: ``physics.render`` with its defaults is 20x slower here.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from dm_control import suite
from gymnasium import spaces

from reach.sim import task as T
from reach.sim.common import RenderedEnv, bounded_space, continuous_actions, pixel_space
from reach.sim.registry import get_task
from reach.sim.render import RenderTarget, domains

_REACH = 0.25  # the suite arm's links sum to 0.22 m; positions stay inside this bound


class DMCReacherEnv(RenderedEnv):
    """dm_control reacher (2 torque-driven joints) with the ``reach`` env interface.

    Args:
        task: ``dmc-reacher-easy`` or ``dmc-reacher-hard``.
        obs_mode: ``pixels`` or ``state`` (sin, cos of both joints, joint velocities,
            fingertip xy, target xy).
        action_mode: ``continuous`` (the suite's torques in ``[-1, 1]``) or ``discrete``
            (action ``3*j + k`` applies ``(-t, 0, +t)[k]`` torque to joint ``j`` only,
            ``t = discrete_torque``).
        domain: renderer and appearance.
        image_size: square image size in pixels.
        render_mode: ``None`` or ``rgb_array``.
        config: a whole :class:`reach.sim.task.DMCTaskConfig` in place of the task's preset.
        reward, max_steps, action_repeat, terminate_on_success, success_bonus: keyword
            overrides of the config's fields (:attr:`OVERRIDES`; ``None`` keeps one). An
            ``action_repeat`` without a ``max_steps`` keeps the preset's episode length in
            control steps (the suite's 1,000): ``max_steps = ceil(1000 / action_repeat)``,
            so returns compare with published ones at any repeat (DrQ's PlaNet benchmark
            uses 4 for the reacher).

    Success is the suite's own criterion: the finger within the target's radius plus the
    finger's. By default episodes run their full length as in the suite (``truncated`` at
    ``max_steps``) and the reward is the suite's, so scores compare with published ones.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    OVERRIDES = ("reward", "max_steps", "action_repeat", "terminate_on_success", "success_bonus")

    CONFIG = T.DMCTaskConfig
    KIND = "a dm_control task"
    DEFAULTS = {"task": "dmc-reacher-easy", "action_mode": "continuous"}

    def _build(self, cfg: T.DMCTaskConfig, overrides: dict[str, Any]) -> None:
        if overrides.get("action_repeat") is not None and overrides.get("max_steps") is None:
            # The preset's episode length in control steps (the suite's 1,000), at this repeat.
            preset = get_task(self.task_name).config
            control_steps = preset.max_steps * preset.action_repeat
            cfg = self.cfg = dataclasses.replace(cfg, max_steps=-(-control_steps // cfg.action_repeat))
        # The time limit is ours (max_steps), so the suite never ends an episode by itself.
        self._env = suite.load(
            "reacher", cfg.suite_task, task_kwargs={"random": 0, "time_limit": float("inf")}
        )
        physics = self._env.physics
        self._physics = physics
        self._renderer = domains().renderer(
            self.domain,
            RenderTarget(physics.model.ptr, physics.data.ptr, self.image_size, self.image_size, "fixed"),
        )
        self.action_space = spaces.Discrete(6) if self.action_mode == "discrete" else continuous_actions(2)
        if self.obs_mode == "pixels":
            self.observation_space = pixel_space(self.image_size)
        else:
            inf = float(np.finfo(np.float32).max)
            self.observation_space = bounded_space(
                [-1.0] * 4 + [-inf] * 2 + [-_REACH] * 4, [1.0] * 4 + [inf] * 2 + [_REACH] * 4
            )
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; the suite's own sampler draws from a state seeded by ours."""
        super().reset(seed=seed)
        self._env.task._random = np.random.RandomState(int(self.np_random.integers(2**31)))
        appearance_rng = self._appearance_rng()
        self._env.reset()
        self._renderer.reset(appearance_rng)
        self._steps = 0
        self._frame = None
        return self._observe(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply the torque for ``action_repeat`` control steps."""
        if self.action_mode == "discrete":
            joint, kind = divmod(self._check_discrete(action), 3)
            torque = np.zeros(2)
            torque[joint] = (kind - 1) * self.cfg.discrete_torque
        else:
            torque = np.clip(self._check_continuous(action), -1.0, 1.0)
        previous = float(self._physics.finger_to_target_dist())
        suite_reward = 0.0
        for _ in range(self.cfg.action_repeat):
            suite_reward += float(self._env.step(torque).reward or 0.0)
        self._steps += 1
        self._frame = None
        info = self._info()
        if self.cfg.reward == "dmc":
            reward = suite_reward
        else:
            reward = T.reward(
                info["distance"], info["success"], self.cfg.reward, self.cfg.success_bonus, previous
            )
        terminated = bool(self.cfg.terminate_on_success and info["success"])
        truncated = not terminated and self._steps >= self.cfg.max_steps
        return self._observe(), reward, terminated, truncated, info

    def _mj(self) -> tuple[Any, Any]:
        return self._physics.model.ptr, self._physics.data.ptr

    def _model_state(self) -> dict[str, list[float]]:
        return {"target_pos": self._physics.named.model.geom_pos["target"].tolist()}

    def _set_model_state(self, state: dict[str, list[float]]) -> None:
        self._physics.named.model.geom_pos["target"] = state["target_pos"]

    def _observe(self) -> np.ndarray:
        if self.obs_mode == "pixels":
            return self._image()
        p = self._physics
        q = p.position()
        parts = [np.sin(q), np.cos(q), p.velocity(), self._finger(), self._target()]
        return np.clip(np.concatenate(parts), self.observation_space.low, self.observation_space.high).astype(
            np.float32
        )

    def _finger(self) -> np.ndarray:
        return self._physics.named.data.geom_xpos["finger", :2].copy()

    def _target(self) -> np.ndarray:
        return self._physics.named.data.geom_xpos["target", :2].copy()

    def _info(self) -> dict[str, Any]:
        p = self._physics
        distance = float(p.finger_to_target_dist())
        radius = float(p.named.model.geom_size[["target", "finger"], 0].sum())
        return {
            "distance": distance,
            "success": T.is_success(distance, radius),
            "joint_angles": p.position().copy(),
            "fingertip": self._finger(),
            "target": self._target(),
        }
