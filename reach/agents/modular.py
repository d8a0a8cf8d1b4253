"""The modular policy: a perception network's keypoints, lifted to the arm's state by
geometry (:func:`reach.agents.perception.lift_keypoints`), fed to a state controller (the
run's teacher), after Zhang et al. 2017's modular deep Q networks.

With ``readings``, as on a real arm: the joint angles come from the arm's own readings
(``info["joint_angles"]``, the simulator's) and the fingertip from forward kinematics of
them, so only the target is found in the camera image: the similarity that carries the
arm's keypoints onto its known joint positions, fitted by consensus over every frame of the
episode so far, carries the target's keypoint onto the table
(:class:`CameraRegistration`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from reach.agents.heatmaps import decode
from reach.agents.perception import (
    PerceptionNet,
    consensus_similarity,
    image_plane,
    lift_keypoints,
    robust_similarity,
    weighted_median,
)
from reach.agents.teachers import state_vector
from reach.sim.task import planar_chain

FUSIONS: tuple[str, ...] = ("median", "maps")
"""How :class:`CameraRegistration` takes the target from an episode's frames."""
LOG_FLOOR = -12.0
"""With ``fusion="maps"``, a frame's target log-probability is read as at least this (natural
log; about the uniform map's ``log(1 / 6400)`` minus three): a frame in which the arm covers
the target lowers the target's cell by a bounded amount instead of vetoing it."""


class CameraRegistration:
    """The camera registered to the arm over an episode's frames, as a real arm with joint
    encoders does it: camera and target do not move in an episode, so every frame so far
    adds the arm's keypoints (image plane) against its joint positions by forward kinematics
    (table plane) to one robust similarity fit (:func:`robust_similarity`, weighted by each
    keypoint's confidence), and the target is carried through that fit from the frames:

    - ``fusion="median"``: the confidence-weighted median of every frame's target keypoint;
    - ``fusion="maps"``: the peak of the sum of every frame's target log-probability map
      (each floored at :data:`LOG_FLOOR`). The camera and the target stay put while the
      image noise is drawn afresh each frame, so the sum is the evidence of all the frames
      together: a faint target that wins in few frames but scores in all of them wins,
      where the median of per-frame peaks scattered over noise does not.

    With ``consensus`` (metres), the fit is :func:`reach.agents.perception.consensus_similarity`
    with that inlier distance, in place of the reweighted least squares alone."""

    def __init__(
        self,
        image_size: int,
        target_depth_ratio: float,
        fusion: str = "median",
        consensus: float | None = None,
    ) -> None:
        if fusion not in FUSIONS:
            raise ValueError(f"fusion: {' or '.join(FUSIONS)}, got {fusion!r}")
        self.image_size, self.depth_ratio, self.fusion = image_size, target_depth_ratio, fusion
        self.consensus = consensus
        self.reset()

    def reset(self) -> None:
        """Forget the episode's frames."""
        self.arm_image: list[np.ndarray] = []  # the arm's keypoints, image plane
        self.arm_table: list[np.ndarray] = []  # its joints by forward kinematics, table plane
        self.arm_weights: list[np.ndarray] = []
        self.targets: list[np.ndarray] = []  # the target keypoint, image plane at table depth
        self.target_weights: list[float] = []
        self.evidence: torch.Tensor | None = None  # the summed target log-probability map
        # the camera fit of the last frame added: scale, rotation, shift (image plane to table)
        self.camera: tuple[float, np.ndarray, np.ndarray] | None = None

    def add(
        self,
        pixels: np.ndarray,
        confidence: np.ndarray,
        arm_xy: np.ndarray,
        target_map: torch.Tensor | None = None,
    ) -> np.ndarray:
        """Add one frame's keypoints ``(n + 2, 2)`` (base, joints, fingertip, target; pixels)
        with their confidences ``(n + 2,)`` and the arm's positions ``(n + 1, 2)`` from the
        readings (with ``fusion="maps"``, also the frame's target logits ``(m, m)``, a map
        spanning the image); returns the target's table position from every frame so far."""
        p = image_plane(pixels, self.image_size)
        n1 = len(arm_xy)
        self.arm_image.append(p[:n1])
        self.arm_table.append(np.asarray(arm_xy, dtype=np.float64))
        self.arm_weights.append(np.asarray(confidence[:n1], dtype=np.float64))
        self.targets.append(p[n1] * self.depth_ratio)
        self.target_weights.append(float(confidence[n1]))
        fit = (
            np.concatenate(self.arm_image),
            np.concatenate(self.arm_table),
            np.concatenate(self.arm_weights),
        )
        if self.consensus is None:
            scale, rotation, shift = robust_similarity(*fit)
        else:
            frames = np.repeat(np.arange(len(self.arm_image)), n1)
            scale, rotation, shift = consensus_similarity(*fit, frames, self.consensus)
        self.camera = (scale, rotation, shift)
        if self.fusion == "maps":
            if target_map is None:
                raise ValueError("fusion 'maps' needs each frame's target map")
            logp = torch.log_softmax(target_map.double().flatten(), dim=0).clamp_min(LOG_FLOOR)
            logp = logp.view_as(target_map)
            self.evidence = logp if self.evidence is None else self.evidence + logp
            cells, _ = decode(self.evidence[None, None])
            fused = (cells[0, 0].numpy() + 0.5) * (self.image_size / target_map.shape[-1])
            return scale * (image_plane(fused, self.image_size) * self.depth_ratio) @ rotation.T + shift
        table = scale * np.asarray(self.targets) @ rotation.T + shift
        return weighted_median(table, np.asarray(self.target_weights))


READINGS = ("joint_angles", "target_color", "step")
"""What a modular policy reads of ``info``: the arm's joint readings, the target's colour as
the task names it, and the episode's step (0 after a reset). Nothing else of the room."""


class ModularPolicy:
    """``act(obs, info)``: find the keypoints in the image, lift them to a state, ask the
    controller. ``last_keypoints`` and ``last_estimate`` keep the last frame's.

    ``net`` is a :class:`PerceptionNet` (keypoints without confidences) or a
    :class:`reach.agents.heatmaps.HeatmapNet` (told the target's colour, with a confidence
    per keypoint). With ``readings`` the camera is registered to the arm over the episode's
    frames (:class:`CameraRegistration`, taking the target by ``fusion``, ``maps`` needing a
    heatmaps network, and fitting the camera by consensus within ``consensus`` metres)."""

    def __init__(
        self,
        net: Any,
        controller: Callable[[np.ndarray], np.ndarray],
        link_lengths: tuple[float, ...],
        target_depth_ratio: float,
        readings: bool = False,
        fusion: str = "median",
        consensus: float | None = None,
    ) -> None:
        if fusion == "maps" and isinstance(net, PerceptionNet):
            raise ValueError("fusion 'maps' needs a heatmaps network (this one has no target map)")
        self.net, self.controller, self.readings = net.eval(), controller, readings
        self.link_lengths, self.depth_ratio = link_lengths, target_depth_ratio
        self.registration = CameraRegistration(net.image_size, target_depth_ratio, fusion, consensus)
        self.last_estimate: np.ndarray | None = None
        self.last_keypoints: np.ndarray | None = None
        self.last_target_map: torch.Tensor | None = None

    @torch.no_grad()
    def keypoints(self, obs: np.ndarray, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """The named keypoints' pixels ``(n + 2, 2)`` and confidences ``(n + 2,)`` of one image."""
        image = np.asarray(obs)[None]
        if isinstance(self.net, PerceptionNet):
            pixels = self.net.named_pixels(image)[0]
            return pixels, np.ones(len(pixels))
        color = np.asarray(info["target_color"], dtype=np.float32)[None]
        if self.registration.fusion != "maps":
            pixels, confidence = self.net.locate(image, color)
            return pixels[0], confidence[0]
        logits = self.net(torch.from_numpy(image), torch.from_numpy(color))
        cells, confidence = decode(logits)
        self.last_target_map = logits[0, -1]
        return self.net.to_pixels(cells)[0], confidence[0].double().numpy()

    @torch.no_grad()
    def estimate(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The state vector the controller acts on."""
        pixels, confidence = self.keypoints(obs, info)
        self.last_keypoints = pixels
        size = self.net.image_size
        if not self.readings:
            return lift_keypoints(pixels[None], size, self.link_lengths, self.depth_ratio)[0]
        if int(info.get("step", 0)) == 0:
            self.registration.reset()
        angles = np.asarray(info["joint_angles"], dtype=np.float64)
        arm = planar_chain(angles, self.link_lengths)
        target = self.registration.add(pixels, confidence, arm, self.last_target_map)
        return state_vector(angles, arm[-1], target).astype(np.float64)

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        self.last_estimate = self.estimate(obs, {k: info[k] for k in READINGS if k in info})
        return self.controller(self.last_estimate[None].astype(np.float32))[0]
