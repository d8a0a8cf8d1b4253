"""Observation encoders of the deep agents and of the perception network.

The convolutional encoder is chosen for CPU speed: an 8x8 stride-4 first layer (the
Nature DQN stem) shrinks a 64x64 image to 15x15 at once, so the later layers touch 18x
fewer positions than after a 5x5 stride-2 stem. The default widths are half of Nature's
(16, 32, 32 channels instead of 32, 64, 64): a quarter of the multiply-adds, ample for the
few shapes and colours of a reaching scene. Output sizes are inferred from the observation space with a
dummy forward pass, never hard-coded.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from torch import nn


def is_image_space(space: gym.spaces.Space) -> bool:
    """uint8 ``(H, W, C)`` Box spaces are images."""
    return isinstance(space, gym.spaces.Box) and space.dtype == "uint8" and len(space.shape) == 3


class ConvEncoder(nn.Module):
    """uint8 ``(B, H, W, C)`` images to features: /255 here, nowhere earlier.

    ``input_norm`` standardizes each image's channels over its pixels first (mean 0, spread
    1; :func:`standardize`), so a room's overall brightness, contrast and colour cast do not
    reach the convolutions: an invariance to global lighting that needs no knowledge of the
    target room."""

    name, min_size = "conv", 36

    def __init__(
        self,
        obs_shape: tuple[int, int, int],
        channels: tuple[int, int, int] = (16, 32, 32),
        input_norm: bool = False,
    ) -> None:
        super().__init__()
        self.input_norm = input_norm
        h, w, c = obs_shape
        if len(channels) != 3 or min(channels) < 1:
            raise ValueError(f"channels: three positive widths, got {channels}")
        self.net = self._layers(c, channels)
        try:
            with torch.no_grad():
                self.out_dim = int(self.net(torch.zeros(1, c, h, w)).shape[1])
        except RuntimeError:
            raise ValueError(
                f"images of {h}x{w} are too small for the {self.name} encoder "
                f"({self.min_size}x{self.min_size} at least)"
            ) from None

    @staticmethod
    def _layers(c: int, channels: tuple[int, int, int]) -> nn.Sequential:
        c1, c2, c3 = channels
        return nn.Sequential(
            nn.Conv2d(c, c1, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(c1, c2, 4, stride=2),
            nn.ReLU(),
            nn.Conv2d(c2, c3, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Encode a batch of uint8 HWC images."""
        x = obs.permute(0, 3, 1, 2).float().div_(255.0)
        return self.net(standardize(x) if self.input_norm else x)


def standardize(x: torch.Tensor, floor: float = 0.02) -> torch.Tensor:
    """Each image's channels ``(B, C, H, W)`` less their mean over the pixels, over their
    standard deviation (at least ``floor``, so a flat channel is not blown up into noise)."""
    # Two passes (the mean, then the squared deviations), each summed over the pixels by one
    # matrix product on the channels-last layout the images arrive in: faster than
    # torch.std_mean over (2, 3), which made --dqn.input-norm training markedly slower
    # (BENCHMARKS.md has the measurement). Sums in float32, close to float64's.
    b, c, h, w = x.shape
    n = h * w
    f = x.permute(0, 2, 3, 1).reshape(b, n, c)
    mean = torch.bmm(torch.full((b, 1, n), 1.0 / n, dtype=x.dtype, device=x.device), f)
    d = f - mean
    var = torch.bmm(torch.full((b, 1, n), 1.0 / (n - 1), dtype=x.dtype, device=x.device), d * d)
    return d.div_(var.sqrt_().clamp_min_(floor)).view(b, h, w, c).permute(0, 3, 1, 2)


class SpatialSoftmax(nn.Module):
    """Feature maps ``(B, C, H, W)`` to each channel's expected image coordinates ``(B, 2C)``
    (y then x, in [-1, 1]) under a softmax over its positions (Levine et al. 2016)."""

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Soft-argmax keypoints of every channel."""
        b, c, h, w = features.shape
        p = torch.softmax(features.flatten(2), dim=-1).view(b, c, h, w)
        ys = torch.linspace(-1.0, 1.0, h, device=features.device)
        xs = torch.linspace(-1.0, 1.0, w, device=features.device)
        return torch.cat([(p.sum(3) * ys).sum(2), (p.sum(2) * xs).sum(2)], dim=1)


class KeypointEncoder(ConvEncoder):
    """uint8 ``(B, H, W, C)`` images to soft-argmax keypoints: the same 8x8 stride-4 stem as
    :class:`ConvEncoder`, a 3x3 stride-1 layer, then :class:`SpatialSoftmax`.

    A reaching policy needs where the fingertip and the target are, to a pixel or two. The
    flattened conv features must learn positions from scratch through a linear layer; the
    soft-argmax hands the head coordinates at sub-pixel precision. Learning fingertip and
    target positions from 64x64 ``reach-3dof`` frames by regression (6,000 updates, batch
    32, held-out episodes) gave a fingertip error of 0.066 m against 0.118 m for
    :class:`ConvEncoder` at the same cost per update (BENCHMARKS.md, "Keypoint encoder").
    Uses ``channels[0]`` and ``channels[1]``; the keypoint layer gives ``2 * channels[1]``
    features.
    """

    name, min_size = "keypoint", 20

    @staticmethod
    def _layers(c: int, channels: tuple[int, int, int]) -> nn.Sequential:
        c1, c2 = channels[0], channels[1]
        return nn.Sequential(
            nn.Conv2d(c, c1, 8, stride=4), nn.ReLU(), nn.Conv2d(c1, c2, 3, stride=1), SpatialSoftmax()
        )


class MLPEncoder(nn.Module):
    """Vector observations to features."""

    def __init__(self, obs_dim: int, hidden: int = 256) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(obs_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.out_dim = hidden

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Encode a batch of float vectors."""
        return self.net(obs.float())


IMAGE_ENCODERS: tuple[str, ...] = ("conv", "keypoints")


def check_image_encoder(name: str, field: str = "image encoder") -> None:
    """Refuse an image encoder name not in :data:`IMAGE_ENCODERS`, naming ``field``."""
    if name not in IMAGE_ENCODERS:
        raise ValueError(f"{field}: one of {', '.join(IMAGE_ENCODERS)}, got {name!r}")


def make_encoder(
    space: gym.spaces.Space,
    channels: tuple[int, int, int] = (16, 32, 32),
    image_encoder: str = "conv",
    input_norm: bool = False,
) -> nn.Module:
    """An image encoder for uint8 images (``conv``: :class:`ConvEncoder`, ``keypoints``:
    :class:`KeypointEncoder`; ``input_norm`` for either), an MLP for flat vectors; anything
    else is refused."""
    check_image_encoder(image_encoder)
    if is_image_space(space):
        cls = KeypointEncoder if image_encoder == "keypoints" else ConvEncoder
        return cls(tuple(space.shape), channels, input_norm)
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
        return MLPEncoder(space.shape[0])
    raise ValueError(f"observation space {space} is neither uint8 (H, W, C) images nor a flat vector")
