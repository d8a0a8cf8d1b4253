"""Frame stacking: the agent sees its last ``k`` frames side by side on the channel axis.

A torque-driven arm (the dm_control reacher) is not Markov in one image: its velocities do
not show. Stacking the last frames, as DrQ does (3 frames), puts them back. The stack is
gymnasium's ``FrameStackObservation`` (padded at reset with copies of the first frame),
laid out channels-last, ``(H, W, k * C)``, oldest frame first, which is the layout
:class:`reach.agents.replay.ReplayBuffer` rebuilds at sample time from one stored frame
per step.

An exact resume (``reach train --exact-resume``) restores the wrapper's frames from the
stacked observation it last returned (:func:`restore_stack`): the stack holds nothing else.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FrameStackObservation, TransformObservation


def _side_by_side(frames: np.ndarray) -> np.ndarray:
    """``(k, H, W, C)`` to ``(H, W, k * C)``, oldest frame first."""
    return np.concatenate(frames, axis=-1)


def stack_frames(env: gym.Env, k: int) -> gym.Env:
    """``env`` with its image observations stacked over its last ``k`` frames (``k`` 1: as is)."""
    if k < 1:
        raise ValueError(f"frame_stack: must be at least 1, got {k}")
    if k == 1:
        return env
    space = env.observation_space
    if not (isinstance(space, spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3):
        raise ValueError(f"frame_stack: needs image observations (H x W x C uint8), got {space}")
    h, w, c = space.shape
    stacked = spaces.Box(0, 255, (h, w, k * c), np.uint8)
    return TransformObservation(FrameStackObservation(env, k, padding_type="reset"), _side_by_side, stacked)


def make_stacked(gym_id: str, kwargs: dict[str, Any]) -> gym.Env:
    """``gymnasium.make(gym_id, **kwargs)``, stacked over ``kwargs["frame_stack"]`` frames if given."""
    kwargs = dict(kwargs)
    k = int(kwargs.pop("frame_stack", 1))
    return stack_frames(gym.make(gym_id, **kwargs), k)


def restore_stack(env: gym.Env, stacked: np.ndarray) -> None:
    """Refill the frame stack inside ``env`` from ``stacked``, an observation it returned, so
    that its next steps return what they would have; nothing to do when ``env`` stacks no
    frames."""
    inner = env
    while not isinstance(inner, FrameStackObservation):
        if not isinstance(inner, gym.Wrapper):
            return
        inner = inner.env
    k = inner.stack_size
    if stacked.shape != env.observation_space.shape:
        raise ValueError(
            f"frame stack: an observation of shape {env.observation_space.shape} needed, got {stacked.shape}"
        )
    inner.obs_queue.clear()
    inner.obs_queue.extend(np.ascontiguousarray(frame) for frame in np.split(stacked, k, axis=-1))
