"""The modular policy: a perception network's keypoints, lifted to the arm's state by
geometry (:func:`reach.agents.perception.lift_keypoints`), fed to a state controller (the
run's teacher), after Zhang et al. 2017's modular deep Q networks.

With ``readings``, as on a real arm: the joint angles come from the arm's own readings
(``info["joint_angles"]``, the simulator's) and the fingertip from forward kinematics of
them, so only the target is found in the camera image: the similarity that carries the
arm's keypoints onto its known joint positions carries the target's keypoint onto the table
(:func:`reach.agents.perception.target_from_readings`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from reach.agents.perception import PerceptionNet, lift_keypoints, target_from_readings
from reach.agents.teachers import state_vector
from reach.sim.task import planar_chain


class ModularPolicy:
    """``act(obs, info)``: find the keypoints in the image, lift them to a state, ask the
    controller. ``last_keypoints`` and ``last_estimate`` keep the last frame's."""

    def __init__(
        self,
        net: PerceptionNet,
        controller: Callable[[np.ndarray], np.ndarray],
        link_lengths: tuple[float, ...],
        target_depth_ratio: float,
        readings: bool = False,
    ) -> None:
        self.net, self.controller, self.readings = net.eval(), controller, readings
        self.link_lengths, self.depth_ratio = link_lengths, target_depth_ratio
        self.last_estimate: np.ndarray | None = None
        self.last_keypoints: np.ndarray | None = None

    @torch.no_grad()
    def estimate(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The state vector the controller acts on."""
        pixels = self.net.named_pixels(np.asarray(obs)[None])
        self.last_keypoints = pixels[0]
        size = self.net.image_size
        if not self.readings:
            return lift_keypoints(pixels, size, self.link_lengths, self.depth_ratio)[0]
        angles = np.asarray(info["joint_angles"], dtype=np.float64)
        arm = planar_chain(angles, self.link_lengths)
        target = target_from_readings(pixels[0], size, arm, self.depth_ratio)
        return state_vector(angles, arm[-1], target).astype(np.float64)

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        self.last_estimate = self.estimate(obs, info)
        return self.controller(self.last_estimate[None].astype(np.float32))[0]
