"""The keypoint network that sees the whole arm: an encoder-decoder (a small U-Net) from a
camera image and the target's nominal colour to one heatmap per named keypoint (the base,
each further joint, the fingertip and the target), each with a confidence.

Why this shape:

- the encoder halves the image until it is at most :data:`BOTTLENECK` cells a side, so the
  bottleneck's 3x3 convolutions see the whole scene (the arm spans most of the image, the
  target may lie anywhere);
- the decoder climbs back with skip connections to maps at half the input's resolution,
  so a peak is placed to a fraction of a pixel, not to a stride-4 cell;
- a map is decoded at its argmax, refined by a soft-argmax over the cells around it only,
  so two competing peaks give one of them, never their mean;
- the confidence is the probability mass the map puts around that peak;
- the target's nominal colour (what the task names, ``info["target_color"]``) enters as
  three constant input planes, so the network is told which disc to find;
- with ``actions``, an action head (the distilled pixel student) reads the decoded keypoints,
  their confidences, the bottleneck's mean features and the target's colour: what the
  network knows of the arm and the target, with the gradient of the imitation loss reaching
  the maps through the local soft-argmax.

Trained by cross-entropy of each map against a Gaussian around its label
(:func:`heatmap_loss`). Its input resolution is its own: a perception camera may render
larger frames than the RL agents' 64 pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

BOTTLENECK = 10
"""The encoder halves the image until its side is at most this many cells."""
WINDOW = 2
"""Cells on each side of the argmax that the local soft-argmax weighs (a 5x5 window)."""
SIGMA = 1.0
"""Standard deviation, in map cells, of the Gaussian a label's map is trained towards."""


@dataclass(frozen=True)
class HeatmapConfig:
    """The keypoint network's shape."""

    channels: tuple[int, int, int] = (16, 32, 64)
    """Widths of the encoder's last three stages (the decoder mirrors them); the stages
    before them, which only larger inputs have, take the first width."""

    def validate(self, field: str = "heatmaps.channels") -> None:
        """Refuse shapes that cannot be built, naming the field (as the caller's option calls it)."""
        if len(self.channels) != 3 or min(self.channels) < 1:
            raise ValueError(f"{field}: three positive widths, got {self.channels}")


def levels_for(image_size: int) -> int:
    """Stride-2 encoder stages for an input side: halved until at most :data:`BOTTLENECK`."""
    levels, side = 0, image_size
    while side > BOTTLENECK:
        side, levels = side // 2, levels + 1
    return levels


def _block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1),
        nn.GroupNorm(min(8, c_out), c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1),
        nn.GroupNorm(min(8, c_out), c_out),
        nn.ReLU(inplace=True),
    )


STUDENT_HIDDEN = 256
"""Units of the action head's two hidden layers (the keypoints network's student uses as many)."""


class HeatmapNet(nn.Module):
    """uint8 images ``(B, S, S, 3)`` and target colours ``(B, 3)`` in [0, 1] to keypoint
    logits ``(B, K, M, M)`` (``M`` = :attr:`map_size`), ``K = n_joints + 2``; with
    ``actions > 0`` also action outputs (:meth:`act_outputs`: logits over discrete actions,
    or pre-tanh continuous actions)."""

    def __init__(
        self, image_size: int, n_joints: int, cfg: HeatmapConfig = HeatmapConfig(), actions: int = 0
    ) -> None:
        super().__init__()
        cfg.validate()
        levels = levels_for(image_size)
        if image_size < 64 or image_size % 2**levels:
            raise ValueError(f"image_size: at least 64 and a multiple of {2**levels}, got {image_size}")
        self.image_size, self.n_joints, self.cfg = image_size, n_joints, cfg
        self.keypoints = n_joints + 2
        widths = (cfg.channels[0],) * (levels - 3) + tuple(cfg.channels)
        self.down = nn.ModuleList(
            _block(c_in, c_out, stride=2) for c_in, c_out in zip((6, *widths[:-1]), widths, strict=True)
        )
        # The decoder climbs back to the first stage: maps at half the input's resolution.
        self.up = nn.ModuleList(
            _block(widths[i + 1] + widths[i], widths[i]) for i in range(levels - 2, -1, -1)
        )
        self.head = nn.Conv2d(widths[0], self.keypoints, 1)
        self.map_size = image_size // 2
        self.action_head = (
            nn.Sequential(
                nn.Linear(3 * self.keypoints + widths[-1] + 3, STUDENT_HIDDEN),
                nn.ReLU(),
                nn.Linear(STUDENT_HIDDEN, STUDENT_HIDDEN),
                nn.ReLU(),
                nn.Linear(STUDENT_HIDDEN, actions),
            )
            if actions
            else None
        )
        self.to(memory_format=torch.channels_last)

    def forward(self, images: torch.Tensor, colors: torch.Tensor) -> torch.Tensor:
        """Keypoint logits of uint8 HWC images given each image's target colour."""
        return self._maps(images, colors)[0]

    def act_outputs(
        self, images: torch.Tensor, colors: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Keypoint logits, their decoded cell positions (:func:`decode`) and the action
        head's outputs (refused without an action head)."""
        if self.action_head is None:
            raise ValueError("this heatmaps network has no action head (it was built without a student)")
        logits, bottleneck = self._maps(images, colors)
        cells, confidence = decode(logits)
        units = 2.0 * cells / (self.map_size - 1) - 1.0  # [-1, 1] across the map
        features = torch.cat(
            [units.flatten(1), confidence, bottleneck.mean(dim=(2, 3)), colors.float()], dim=1
        )
        return logits, cells, self.action_head(features)

    def _maps(self, images: torch.Tensor, colors: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Keypoint logits and the bottleneck's features."""
        x = images.permute(0, 3, 1, 2).float().div(255.0).sub(0.5)
        b, _, h, w = x.shape
        planes = (colors.float() - 0.5)[:, :, None, None].expand(b, 3, h, w)
        x = torch.cat([x, planes], dim=1).contiguous(memory_format=torch.channels_last)
        skips = []
        for block in self.down:
            x = block(x)
            skips.append(x)
        for block, skip in zip(self.up, reversed(skips[:-1]), strict=True):
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = block(torch.cat([x, skip], dim=1))
        return self.head(x), skips[-1]

    @property
    def cell(self) -> float:
        """Input pixels per map cell."""
        return self.image_size / self.map_size

    def to_pixels(self, cells: torch.Tensor) -> np.ndarray:
        """Cell positions of :func:`decode` as pixel positions of the input image (float64)."""
        return (cells.double().numpy() + 0.5) * self.cell

    @torch.no_grad()
    def locate(
        self, images: np.ndarray, colors: np.ndarray, chunk: int = 128
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pixel positions ``(N, K, 2)`` (x right, y down, of the input image) and confidences
        ``(N, K)`` of the keypoints of uint8 images ``(N, S, S, 3)`` with target colours
        ``(N, 3)``."""
        was = self.training
        self.eval()
        pixels, confidence = [], []
        try:
            for i in range(0, len(images), chunk):
                logits = self.forward(
                    torch.from_numpy(images[i : i + chunk]), torch.from_numpy(colors[i : i + chunk])
                )
                cells, conf = decode(logits)
                pixels.append(self.to_pixels(cells))
                confidence.append(conf.double().numpy())
        finally:
            self.train(was)
        if not pixels:
            return np.zeros((0, self.keypoints, 2)), np.zeros((0, self.keypoints))
        return np.concatenate(pixels), np.concatenate(confidence)


def decode(logits: torch.Tensor, window: int = WINDOW) -> tuple[torch.Tensor, torch.Tensor]:
    """Cell positions ``(B, K, 2)`` (x, y; cell centres at integers) and confidences ``(B, K)``
    of keypoint logits ``(B, K, h, w)``: the argmax, refined by the soft-argmax of the
    ``(2 window + 1)`` square around it; the confidence is the softmax mass in that square."""
    b, k, h, w = logits.shape
    prob = torch.softmax(logits.flatten(2), dim=-1).view(b, k, h, w)
    peak = prob.flatten(2).argmax(dim=-1)
    py, px = torch.div(peak, w, rounding_mode="floor"), peak % w
    offsets = torch.arange(-window, window + 1)
    ys = (py[..., None] + offsets).clamp(0, h - 1)  # (b, k, 2w+1)
    xs = (px[..., None] + offsets).clamp(0, w - 1)
    rows = torch.gather(prob, 2, ys[..., None].expand(b, k, 2 * window + 1, w))
    patch = torch.gather(rows, 3, xs[:, :, None, :].expand(b, k, 2 * window + 1, 2 * window + 1))
    inside = ((py[..., None] + offsets >= 0) & (py[..., None] + offsets < h))[..., :, None] & (
        (px[..., None] + offsets >= 0) & (px[..., None] + offsets < w)
    )[..., None, :]
    patch = patch * inside
    mass = patch.sum(dim=(2, 3)).clamp_min(1e-12)
    y = (patch.sum(dim=3) * ys.to(patch.dtype)).sum(dim=2) / mass
    x = (patch.sum(dim=2) * xs.to(patch.dtype)).sum(dim=2) / mass
    return torch.stack([x, y], dim=-1), mass


def gaussian_cross_entropy(logits: torch.Tensor, centre: torch.Tensor, sigma: float) -> torch.Tensor:
    """Mean cross-entropy of maps' logits ``(B, K, h, w)`` against a normalised Gaussian of
    ``sigma`` cells around each ``centre`` ``(B, K, 2)`` (x, y in cells, centres at integers):
    a dense signal at every cell, where a soft-argmax's error reaches a map only through its
    expectation."""
    b, k, h, w = logits.shape
    xs = torch.arange(w, dtype=logits.dtype)
    ys = torch.arange(h, dtype=logits.dtype)
    gx = torch.exp(-0.5 * ((xs[None, None, :] - centre[..., 0:1]) / sigma) ** 2)
    gy = torch.exp(-0.5 * ((ys[None, None, :] - centre[..., 1:2]) / sigma) ** 2)
    target = gy[..., :, None] * gx[..., None, :]
    target = target / target.sum(dim=(2, 3), keepdim=True).clamp_min(1e-12)
    logp = torch.log_softmax(logits.flatten(2), dim=-1).view(b, k, h, w)
    return -(target * logp).sum(dim=(2, 3)).mean()


def heatmap_loss(
    net: HeatmapNet, logits: torch.Tensor, pixels: torch.Tensor, sigma: float = SIGMA
) -> torch.Tensor:
    """Cross-entropy of keypoint logits against a Gaussian of ``sigma`` cells around each
    label (pixel positions ``(B, K, 2)`` of the input image)."""
    return gaussian_cross_entropy(logits, pixels / net.cell - 0.5, sigma)
