"""Pieces shared by the arm env and the dm_control adapter: argument checks, spaces and
the lazily rendered frame."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from reach.sim.registry import get_task, refuse_unknown
from reach.sim.render import Renderer, domains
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
    OVERRIDES: tuple[str, ...] = ()
    """The task-config fields a caller may override by keyword."""
    CONFIG: type
    """The task-config class of the env's tasks."""
    KIND: str
    """Those tasks in words (for the refusal of another task)."""
    DEFAULTS: dict[str, str] = {}
    """The env's default ``task`` and ``action_mode``."""

    def __init__(
        self,
        task: str | None = None,
        obs_mode: str = "pixels",
        action_mode: str | None = None,
        domain: str = "sim",
        image_size: int = 64,
        render_mode: str | None = None,
        config: Any = None,
        **overrides: Any,
    ) -> None:
        cfg = self._configure(
            task or self.DEFAULTS["task"],
            obs_mode,
            action_mode or self.DEFAULTS["action_mode"],
            domain,
            image_size,
            render_mode,
            config,
            overrides,
        )
        self._build(cfg, overrides)

    def _build(self, cfg: Any, overrides: dict[str, Any]) -> None:
        """Make the simulation, renderer and spaces of the checked config ``cfg``."""
        raise NotImplementedError

    def _configure(
        self,
        task: str,
        obs_mode: str,
        action_mode: str,
        domain: str,
        image_size: int,
        render_mode: str | None,
        config: Any,
        preset_overrides: dict[str, Any],
    ) -> Any:
        """Check the arguments and return the task's config (``config`` when given, else the
        task's preset) with the keyword overrides applied (``None`` keeps a field)."""
        config_type = self.CONFIG
        spec = get_task(task)
        if not isinstance(spec.config, config_type):
            raise ValueError(f"task {task!r} is not {self.KIND}; use gymnasium.make({spec.gym_id!r})")
        if config is not None and not isinstance(config, config_type):
            raise ValueError(f"config: expected a {config_type.__name__}, got {type(config).__name__}")
        unknown = sorted(set(preset_overrides) - set(self.OVERRIDES))
        if unknown:
            raise TypeError(
                f"{type(self).__name__}: unknown option {unknown[0]!r}; valid: {', '.join(self.OVERRIDES)}"
            )
        check_modes(obs_mode, action_mode, image_size)
        domains().check(domain)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        cfg = dataclasses.replace(config or spec.config, **overrides(**preset_overrides))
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
            self._renders += 1
        return self._frame

    # -- exact resume -------------------------------------------------------------------------
    _renders = 0
    _appearance_seed = 0

    def _appearance_rng(self) -> np.random.Generator:
        """The episode's appearance stream, drawn from the env's generator (after the pose)."""
        self._appearance_seed = int(self.np_random.integers(2**63))
        self._renders = 0
        return np.random.default_rng(self._appearance_seed)

    def _mj(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        raise NotImplementedError

    def _model_state(self) -> dict[str, list[float]]:
        """Model fields an episode changes (none for the arm: its target is a mocap body)."""
        return {}

    def _set_model_state(self, state: dict[str, list[float]]) -> None:
        """Restore :meth:`_model_state`."""

    def get_state(self) -> dict[str, Any]:
        """The episode's full state as JSON-safe values; :meth:`set_state` continues it exactly.

        MuJoCo's integration state (positions, velocities, mocap, warm start, time), the
        env's generator, the step count and the episode's appearance seed. Frames already
        drawn are counted, so per-frame camera noise continues from the same point.
        """
        model, data = self._mj()
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, physics, spec)
        return {
            "physics": physics.tolist(),
            "model": self._model_state(),
            "np_random": self.np_random.bit_generator.state,
            "steps": self._steps,
            "appearance_seed": self._appearance_seed,
            "renders": self._renders,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output (the env must have been made with the same arguments)."""
        model, data = self._mj()
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.asarray(state["physics"], dtype=np.float64)
        if physics.shape != (mujoco.mj_stateSize(model, spec),):
            raise ValueError("env state: the physics state does not fit this env's model")
        generator = np.random.Generator(np.random.PCG64())
        generator.bit_generator.state = state["np_random"]
        self._np_random = generator
        self._set_model_state(state["model"])
        mujoco.mj_setState(model, data, physics, spec)
        mujoco.mj_forward(model, data)
        self._appearance_seed = int(state["appearance_seed"])
        self._renderer.reset(np.random.default_rng(self._appearance_seed))
        for _ in range(int(state["renders"])):  # advance per-frame noise to where it was
            self._renderer.render()
        self._renders = int(state["renders"])
        self._steps = int(state["steps"])
        self._frame = None
