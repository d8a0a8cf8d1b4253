"""The perception network of the sim-to-real pipeline: one camera image in, the arm's state
out (the sine and cosine of each joint angle, fingertip xy and target xy: the state vector
of ``obs_mode="state"``), and, for the distilled student, the teacher's action.

Trained by supervised learning on rendered frames labelled by the simulator
(:mod:`reach.training.distill`), so the same network serves two policies: the modular one
(its state estimate feeds a state controller, :mod:`reach.agents.modular`) and the pixel
student (its action head alone, :mod:`reach.agents.student`).

Besides the state, the network places named keypoints (the base, each joint, the fingertip
and the target) on the image, supervised with their pixel positions: a local signal that
trains the convolutions faster than the state's global regression alone. Each image is
standardized first (:func:`reach.agents.encoders.standardize`), so the room's overall
brightness and colour cast do not reach the convolutions.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from reach.agents.encoders import SpatialSoftmax, standardize
from reach.agents.heatmaps import gaussian_cross_entropy

POSITION_WEIGHT = 10.0
"""Weight of the fingertip and target coordinates (metres) against the joint sines and
cosines in the state loss: a centimetre of position counts as 0.1 of a sine."""
KEYPOINT_WEIGHT = 10.0
"""Weight of the named keypoints' squared error (in the soft-argmax's [-1, 1] units, where
a pixel of a 64-pixel image is about 0.03) in the perception loss."""


@dataclass(frozen=True)
class PerceptionConfig:
    """The perception network's shape (``reach train --transfer.*``)."""

    channels: tuple[int, int] = (32, 64)
    """Widths of the half-resolution stem and of the quarter-resolution layers."""
    keypoints: int = 16
    """Soft-argmax keypoints; the first ``n_joints + 2`` are named (base, each further joint,
    fingertip, target) and supervised with their pixel positions, the rest are free."""
    hidden: int = 256
    """Units of the heads' hidden layers."""

    def validate(self, prefix: str = "transfer") -> None:
        """Refuse shapes that cannot be built, naming the field."""
        if len(self.channels) != 2 or min(self.channels) < 1:
            raise ValueError(f"{prefix}.channels: two positive widths, got {self.channels}")
        if self.hidden < 1:
            raise ValueError(f"{prefix}.hidden: must be at least 1, got {self.hidden}")
        if self.keypoints < 5:
            raise ValueError(f"{prefix}.keypoints: at least 5 (the named ones), got {self.keypoints}")


def state_size(n_joints: int) -> int:
    """Length of the arm's state vector: sine and cosine per joint, fingertip and target xy."""
    return 2 * n_joints + 4


class PerceptionNet(nn.Module):
    """uint8 ``(B, H, W, 3)`` images to state estimates ``(B, 2n + 4)``, keypoints ``(B, K, 2)``
    (x, y in [-1, 1]) and, with ``actions > 0``, action outputs ``(B, actions)`` (logits
    over discrete actions, or pre-tanh continuous actions).

    A stride-2 stem (a link is one to two cells wide at half resolution) and three layers
    at quarter resolution give the keypoint maps; the heads read the keypoints and the
    quarter-resolution features' means. Channels-last layout: the faster convolution kernels on a CPU."""

    def __init__(
        self, image_size: int, n_joints: int, cfg: PerceptionConfig, actions: int = 0, norm: str = "none"
    ) -> None:
        super().__init__()
        cfg.validate()
        if image_size < 32:
            raise ValueError(f"image_size: {image_size} is too small for perception (32 at least)")
        c1, c2 = cfg.channels
        self.image_size, self.n_joints, self.n_outputs = image_size, n_joints, actions
        self.named = n_joints + 2

        def normed(c: int) -> nn.Module:
            return nn.GroupNorm(8, c) if norm == "group" else nn.Identity()

        self.conv = nn.Sequential(
            nn.Conv2d(3, c1, 4, stride=2, padding=1),
            normed(c1),
            nn.ReLU(),
            nn.Conv2d(c1, c2, 3, stride=2, padding=1),
            normed(c2),
            nn.ReLU(),
            nn.Conv2d(c2, c2, 3, padding=1),
            normed(c2),
            nn.ReLU(),
        )
        self.maps = nn.Conv2d(c2, cfg.keypoints, 3, padding=1)
        self.keypoints = SpatialSoftmax()
        features = 2 * cfg.keypoints + c2

        def head(out: int) -> nn.Sequential:
            return nn.Sequential(
                nn.Linear(features, cfg.hidden),
                nn.ReLU(),
                nn.Linear(cfg.hidden, cfg.hidden),
                nn.ReLU(),
                nn.Linear(cfg.hidden, out),
            )

        self.state_head = head(state_size(n_joints))
        self.action_head = head(actions) if actions else None
        with torch.no_grad():
            self.map_size = int(self.conv(torch.zeros(1, 3, image_size, image_size)).shape[-1])
        self.to(memory_format=torch.channels_last)

    def encode(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Keypoints ``(B, K, 2)`` (x, y) and head features of uint8 HWC images."""
        x = standardize(images.permute(0, 3, 1, 2).float().div_(255.0))
        features = self.conv(x.contiguous(memory_format=torch.channels_last))
        maps = self.maps(features)
        self.last_maps = maps
        yx = self.keypoints(maps)
        k = maps.shape[1]
        points = torch.stack([yx[:, k:], yx[:, :k]], dim=2)
        return points, torch.cat([yx, features.mean(dim=(2, 3))], dim=1)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """State estimates, action outputs (``None`` without an action head) and keypoints."""
        points, h = self.encode(images)
        actions = self.action_head(h) if self.action_head is not None else None
        return self.state_head(h), actions, points

    def to_pixels(self, points: torch.Tensor | np.ndarray) -> np.ndarray:
        """Keypoints in the soft-argmax's units as pixel positions (the inverse of
        :meth:`to_keypoint_units`), as float64."""
        cell = self.image_size / self.map_size
        p = np.asarray(points, dtype=np.float64)
        return ((p + 1.0) * (self.map_size - 1) / 2.0 + 0.5) * cell

    @torch.no_grad()
    def _outputs(self, images: np.ndarray, which: int, chunk: int = 256) -> torch.Tensor | None:
        """Output ``which`` of :meth:`forward` over uint8 images in chunks (``None`` for none)."""
        out = [
            self.forward(torch.from_numpy(images[i : i + chunk]))[which] for i in range(0, len(images), chunk)
        ]
        return torch.cat(out) if out else None

    def named_pixels(self, images: np.ndarray) -> np.ndarray:
        """Pixel positions ``(N, n + 2, 2)`` of the named keypoints of uint8 images."""
        points = self._outputs(images, 2)
        if points is None:
            return np.zeros((0, self.named, 2))
        return self.to_pixels(points[:, : self.named].numpy())

    def to_keypoint_units(self, pixels: torch.Tensor) -> torch.Tensor:
        """Pixel positions (x right, y down, pixel ``i`` covering ``[i, i + 1)``) in the
        soft-argmax's units: -1 and 1 at the centres of the first and last map cells."""
        cell = self.image_size / self.map_size
        return -1.0 + 2.0 * (pixels / cell - 0.5) / (self.map_size - 1)

    def estimate(self, images: np.ndarray) -> np.ndarray:
        """State estimates ``(N, 2n + 4)`` of uint8 images ``(N, H, W, 3)``, as float64."""
        states = self._outputs(images, 0)
        return states.double().numpy() if states is not None else np.zeros((0, state_size(self.n_joints)))


def keypoint_loss(net: PerceptionNet, points: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """Squared error of the named keypoints against the labels' pixel positions."""
    return ((points[:, : net.named] - net.to_keypoint_units(pixels)) ** 2).mean()


def heatmap_loss(
    net: PerceptionNet, maps: torch.Tensor, pixels: torch.Tensor, sigma: float = 0.75
) -> torch.Tensor:
    """Cross-entropy of the named keypoints' maps (logits ``(B, K, h, w)``) against a
    Gaussian of ``sigma`` cells around each label (:func:`gaussian_cross_entropy`)."""
    cell = net.image_size / net.map_size
    return gaussian_cross_entropy(maps[:, : net.named], pixels / cell - 0.5, sigma)


def state_loss(predicted: torch.Tensor, labels: torch.Tensor, n_joints: int) -> torch.Tensor:
    """Mean squared error of state estimates, positions weighted by :data:`POSITION_WEIGHT`."""
    weights = torch.ones(predicted.shape[1], dtype=predicted.dtype)
    weights[2 * n_joints :] = POSITION_WEIGHT
    return (((predicted - labels) ** 2) * weights).mean()


def state_errors(estimates: np.ndarray, states: np.ndarray, n_joints: int) -> dict[str, np.ndarray]:
    """Per-frame errors of state estimates: fingertip and target distance (m) and the largest
    joint-angle error (radians)."""
    n = n_joints
    est, true = np.asarray(estimates, dtype=np.float64), np.asarray(states, dtype=np.float64)
    angle = np.arctan2(est[:, :n], est[:, n : 2 * n]) - np.arctan2(true[:, :n], true[:, n : 2 * n])
    angle = np.abs((angle + np.pi) % (2 * np.pi) - np.pi)
    return {
        "fingertip_m": np.linalg.norm(est[:, 2 * n : 2 * n + 2] - true[:, 2 * n : 2 * n + 2], axis=1),
        "target_m": np.linalg.norm(est[:, 2 * n + 2 :] - true[:, 2 * n + 2 :], axis=1),
        "joint_rad": angle.max(axis=1),
    }


def image_plane(pixels: np.ndarray, image_size: int) -> np.ndarray:
    """Pixel positions ``(..., 2)`` (x right, y down) as plane coordinates about the image
    centre with y up: the table plane up to scale, rotation and shift under the overhead
    camera (its perspective across the table is a few per cent of the depth)."""
    p = np.asarray(pixels, dtype=np.float64) - image_size / 2
    return np.stack([p[..., 0], -p[..., 1]], axis=-1)


def lift_keypoints(
    pixels: np.ndarray, image_size: int, link_lengths: tuple[float, ...], target_depth_ratio: float = 1.0
) -> np.ndarray:
    """State vectors ``(N, 2n + 4)`` of named keypoints ``(N, n + 2, 2)`` (base, each further
    joint, fingertip, target; pixels) by geometry alone.

    The base is the origin, and the scale is the one that gives the arm's links their known
    total length in the image; so a camera moved, raised or zoomed costs nothing. A turn of
    the camera about its axis turns the arm and the target together, which leaves the
    controller's choice unchanged (apart from the base joint's limits). Joint angles are the
    turns between successive links; fingertip and target are their own keypoints, the
    target's scaled about the image centre by ``target_depth_ratio`` (its depth over the
    arm's: the disc lies on the table, below the links)."""
    p = image_plane(pixels, image_size)
    n = len(link_lengths)
    p[:, n + 1] *= target_depth_ratio
    p = p - p[:, :1]
    arm = p[:, : n + 1]
    drawn = np.linalg.norm(np.diff(arm, axis=1), axis=2).sum(axis=1)
    scale = float(sum(link_lengths)) / np.maximum(drawn, 1e-6)
    world = p * scale[:, None, None]
    links = np.diff(world[:, : n + 1], axis=1)
    absolute = np.arctan2(links[..., 1], links[..., 0])
    angles = np.diff(absolute, axis=1, prepend=0.0)
    angles = (angles + np.pi) % (2 * np.pi) - np.pi
    return np.concatenate([np.sin(angles), np.cos(angles), world[:, n], world[:, n + 1]], axis=1).astype(
        np.float64
    )


def similarity(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """The 2-D similarity (scale, rotation, shift) that best maps ``source`` points onto
    ``target`` points in (weighted) least squares (Umeyama 1991)."""
    w = np.ones(len(source)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / max(float(w.sum()), 1e-12)
    mu_s, mu_t = w @ source, w @ target
    s, t = source - mu_s, target - mu_t
    u, sigma, vt = np.linalg.svd((t * w[:, None]).T @ s)
    d = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    scale = float(np.trace(np.diag(sigma) @ d) / max(float(w @ (s**2).sum(axis=1)), 1e-12))
    return scale, rotation, mu_t - scale * rotation @ mu_s


HUBER = 1.345
"""Huber's constant (95% efficiency under Gaussian noise) for the robust camera fit, in
units of the residuals' robust spread."""


def robust_similarity(
    source: np.ndarray,
    target: np.ndarray,
    weights: np.ndarray | None = None,
    iterations: int = 10,
    floor: float = 1e-3,
) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`similarity` by iteratively reweighted least squares with Huber weights: a
    point whose residual exceeds :data:`HUBER` times the residuals' spread (1.4826 times
    their median absolute deviation, at least ``floor``, in ``target``'s units) weighs in
    inversely to its residual, so a few wrong keypoints (a missed joint, a peak on a
    distractor) barely move the fit."""
    prior = np.ones(len(source)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = prior.copy()
    fit = similarity(source, target, w)
    for _ in range(iterations):
        scale, rotation, shift = fit
        residual = np.linalg.norm(target - (scale * source @ rotation.T + shift), axis=1)
        spread = max(1.4826 * float(np.median(residual)), floor)
        r = residual / (HUBER * spread)
        w = prior * np.where(r <= 1.0, 1.0, 1.0 / np.maximum(r, 1e-12))
        fit = similarity(source, target, w)
    return fit


def consensus_similarity(
    source: np.ndarray,
    target: np.ndarray,
    weights: np.ndarray,
    groups: np.ndarray,
    threshold: float,
    recent: int = 32,
) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`robust_similarity` on the consensus set of a hypothesise-and-verify search
    (RANSAC, exhaustive): every pair of points within one of the ``recent`` latest groups
    (frames; ``groups`` labels each point) fixes a similarity; the one under which the points
    within ``threshold`` of their targets weigh most wins, and the fit is taken on those
    points alone. Where two of a frame's four keypoints are wrong, half the points are off,
    more than a reweighted least-squares fit survives; a pair of right ones still finds
    the camera, and the frames agree on it."""
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    groups = np.asarray(groups)
    w_src, w_dst = source @ np.array([1.0, 1j]), target @ np.array([1.0, 1j])  # points as complex numbers
    firsts, seconds = [], []
    for g in np.unique(groups)[-recent:]:
        members = np.flatnonzero(groups == g)
        i, j = np.triu_indices(len(members), k=1)
        firsts.append(members[i])
        seconds.append(members[j])
    i, j = np.concatenate(firsts), np.concatenate(seconds)
    apart = np.abs(w_src[j] - w_src[i]) > 1e-9
    i, j = i[apart], j[apart]
    if not len(i):
        return robust_similarity(source, target, weights)
    a = (w_dst[j] - w_dst[i]) / (w_src[j] - w_src[i])  # scale and rotation, z -> a z + b
    b = w_dst[i] - a * w_src[i]
    inside = np.abs(a[:, None] * w_src[None] + b[:, None] - w_dst[None]) < threshold
    best = inside[int(np.argmax(inside @ weights))]
    if best.sum() < 2:
        return robust_similarity(source, target, weights)
    return robust_similarity(source[best], target[best], weights[best])


def weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-coordinate weighted median of ``values`` ``(N, D)`` with ``weights`` ``(N,)``: the
    first value, in sorted order, at which the cumulative weight reaches half the total."""
    values = np.asarray(values, dtype=np.float64)
    w = np.maximum(np.asarray(weights, dtype=np.float64), 0.0)
    if w.sum() <= 0:
        w = np.ones(len(values))
    out = np.empty(values.shape[1])
    for d in range(values.shape[1]):
        order = np.argsort(values[:, d], kind="stable")
        cumulative = np.cumsum(w[order])
        out[d] = values[order[np.searchsorted(cumulative, 0.5 * cumulative[-1])], d]
    return out


@functools.cache
def arm_radius(task: str) -> float:
    """The radius of the arm's thickest part (links, joints and fingertip; metres), from the
    task's scene as built: a keypoint within it of its joint still lies on the arm there,
    the inlier distance of the camera's consensus fit (:func:`consensus_similarity`)."""
    import mujoco

    from reach.sim import make_env
    from reach.sim.model import ARM_PREFIX

    env = make_env(task, obs_mode="state")
    try:
        model = env.unwrapped.physics.model
        arm = [
            float(model.geom_size[g, 0])
            for g in range(model.ngeom)
            if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(ARM_PREFIX)
            and int(model.geom_type[g])
            in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_SPHERE))
        ]
    finally:
        env.close()
    return max(arm)


@functools.cache
def target_depth_ratio(task: str) -> float:
    """The target disc's depth below the nominal camera over the arm links' depth, from the
    task's scene as built (no room's camera: a moved camera changes it by a fraction of a
    per cent)."""
    from reach.sim import make_env

    env = make_env(task, obs_mode="state")
    try:
        env.reset(seed=0)
        physics = env.unwrapped.physics
        from reach.sim.model import CAMERA

        cam_z = float(physics.model.camera(CAMERA).pos[2])
        arm_z = float(physics.data.site_xpos[physics._fingertip, 2])
        target_z = float(physics.data.geom_xpos[physics._target_geom, 2])
    finally:
        env.close()
    return (cam_z - target_z) / (cam_z - arm_z)
