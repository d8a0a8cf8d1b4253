"""Pieces shared by the arm env and the dm_control adapter: argument checks and spaces."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from reach.sim.registry import refuse_unknown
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
