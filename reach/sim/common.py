"""Pieces shared by the arm env and the dm_control adapter: argument checks, spaces and
the lazily rendered frame."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reach.sim.registry import get_task, refuse_unknown
from reach.sim.render import Renderer
from reach.sim.task import ACTION_MODES, OBS_MODES


def check_modes(obs_mode: str, action_mode: str, image_size: int) -> None:
    """Refuse an unknown observation or action mode, or an image size below 1."""
    if obs_mode not in OBS_MODES:
        raise refuse_unknown("obs_mode", obs_mode, list(OBS_MODES))
    if action_mode not in ACTION_MODES:
        raise refuse_unknown("action_mode", action_mode, list(ACTION_MODES))
    if isinstance(image_size, bool) or not isinstance(image_size, (int, np.integer)) or image_size < 1:
        raise ValueError(f"image_size must be a positive integer, got {image_size!r}")


def pixel_space(size: int) -> spaces.Box:
    """``(size, size, 3)`` uint8 images."""
    return spaces.Box(0, 255, shape=(size, size, 3), dtype=np.uint8)


def bounded_space(low: list[float], high: list[float]) -> spaces.Box:
    """A float32 Box from per-dimension bounds."""
    return spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32))


def continuous_actions(n: int) -> spaces.Box:
    """``[-1, 1]`` per joint."""
    return spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)


def overrides(**values: object) -> dict[str, object]:
    """The keyword overrides a caller actually gave (``None`` means keep the preset)."""
    return {key: value for key, value in values.items() if value is not None}


class RenderedEnv(gym.Env):
    """Base of the reach envs: the preset with the caller's overrides, checked arguments,
    and one rendered frame per step, drawn only when the observation or ``render`` asks."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    _renderer: Renderer

    def _configure(
        self,
        task: str,
        config_type: type,
        kind: str,
        obs_mode: str,
        action_mode: str,
        domain: str,
        image_size: int,
        render_mode: str | None,
        **preset_overrides: Any,
    ) -> Any:
        """Check the arguments and return the task's config with the overrides applied."""
        from reach.vision.domains import check_domain  # vision builds on sim, not the reverse

        spec = get_task(task)
        if not isinstance(spec.config, config_type):
            raise ValueError(f"task {task!r} is not {kind}; use gymnasium.make({spec.gym_id!r})")
        check_modes(obs_mode, action_mode, image_size)
        check_domain(domain)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        cfg = dataclasses.replace(spec.config, **overrides(**preset_overrides))
        cfg.validate()
        self.cfg = cfg
        self.task_name = task
        self.obs_mode, self.action_mode, self.domain = obs_mode, action_mode, domain
        self.image_size = int(image_size)
        self.render_mode = render_mode
        self._frame: np.ndarray | None = None
        return cfg

    def _check_discrete(self, action: Any) -> int:
        """The action as an int, refusing one outside the action space."""
        if not self.action_space.contains(np.int64(action) if np.ndim(action) == 0 else action):
            raise ValueError(f"action {action!r} is outside {self.action_space}")
        return int(action)

    def _check_continuous(self, action: Any) -> np.ndarray:
        """The action as float64, refusing a wrong shape or non-finite values."""
        out = np.asarray(action, dtype=np.float64)
        if out.shape != self.action_space.shape or not np.all(np.isfinite(out)):
            raise ValueError(f"action must be finite with shape {self.action_space.shape}")
        return out

    def render(self) -> np.ndarray | None:
        """The camera image (``rgb_array``), or ``None`` without a render mode."""
        if self.render_mode is None:
            return None
        return self._image().copy()

    def close(self) -> None:
        """Free the renderer's GL context."""
        self._renderer.close()

    def _image(self) -> np.ndarray:
        if self._frame is None:
            self._frame = self._renderer.render()
        return self._frame
