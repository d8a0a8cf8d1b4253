"""The configuration fields the deep agents share: the image encoder's, and the learner's
(step size, discount, replay, n-step returns, averaged weights, the auxiliary loss), and
those the actor-critic agents add (:class:`ActorCriticConfig`).

:class:`reach.agents.dqn.DQNConfig` and :class:`reach.agents.ddpg.DDPGConfig` extend
:class:`AgentConfig` with their own fields and defaults; each field is a ``reach train
--dqn.*`` / ``--ddpg.*`` flag.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
from torch import nn

from reach.agents.encoders import check_image_encoder, make_encoder


@dataclass(frozen=True)
class EncoderConfig:
    """How observations are encoded: images by a conv or keypoint encoder, vectors by an MLP."""

    encoder: Literal["keypoints", "conv"] = "keypoints"
    """Image encoder: keypoints (conv layers, then a spatial soft-argmax) or conv (flattened)."""
    channels: tuple[int, int, int] = (16, 32, 32)
    """Widths of the three conv layers (the keypoint encoder uses the first two)."""
    input_norm: bool = False
    """Standardize each image's channels over its pixels before the encoder (mean 0, spread 1)."""

    def make_encoder(self, space: gym.spaces.Space) -> nn.Module:
        """The encoder of this configuration for ``space``."""
        return make_encoder(space, self.channels, self.encoder, self.input_norm)


@dataclass(frozen=True)
class AgentConfig(EncoderConfig):
    """Fields every deep agent has; the defaults are overridden per agent."""

    learning_rate: float = 5e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount."""
    batch_size: int = 32
    """Transitions per update."""
    buffer_size: int = 100_000
    """Replay capacity in frames."""
    learning_starts: int = 2_000
    """Env steps before the first update."""
    train_freq: int = 4
    """Env steps (summed over parallel envs) per update."""
    n_step: int = 3
    """n-step returns."""
    tau: float = 1.0
    """Target-network update weight: 1 copies, below 1 averages (Polyak)."""
    hidden: int = 256
    """Units of the hidden layers of the heads."""
    # after the n-th update ema = (1 - w) * ema + w * online, with w = max(ema_tau, 1 / n)
    ema_tau: float = 0.0
    """Act greedily with a Polyak average of the online weights, this rate at least (0: off)."""
    aux_weight: float = 0.0
    """Weight of the auxiliary loss locating fingertip and target (arm tasks' images; 0: off)."""

    def validate_shared(self, agent: str) -> None:
        """Refuse shared fields that cannot train, naming ``agent``'s flag."""
        if not self.learning_rate > 0:
            raise ValueError(f"{agent}.learning_rate: must be positive, got {self.learning_rate}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"{agent}.gamma: in [0, 1], got {self.gamma}")
        for name in ("batch_size", "buffer_size", "train_freq", "n_step", "hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"{agent}.{name}: must be at least 1, got {getattr(self, name)}")
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"{agent}.batch_size {self.batch_size} is larger than {agent}.buffer_size {self.buffer_size}"
            )
        check_image_encoder(self.encoder, f"{agent}.encoder")
        if len(self.channels) != 3 or min(self.channels) < 1:
            raise ValueError(f"{agent}.channels: three positive widths, got {self.channels}")
        if self.learning_starts < 0:
            raise ValueError(f"{agent}.learning_starts: must be >= 0, got {self.learning_starts}")
        if not 0 < self.tau <= 1:
            raise ValueError(f"{agent}.tau: in (0, 1], got {self.tau}")
        if not 0 <= self.ema_tau < 1:
            raise ValueError(f"{agent}.ema_tau: in [0, 1) (0: off), got {self.ema_tau}")
        if not self.aux_weight >= 0:
            raise ValueError(f"{agent}.aux_weight: must be >= 0 (0: off), got {self.aux_weight}")


@dataclass(frozen=True)
class ActorCriticConfig(AgentConfig):
    """Fields the actor-critic agents (DDPG and SAC, built on it) share: DrQ's random shift
    and the trunk of their actor and critic."""

    shift_pad: int = 4
    """DrQ's random-shift augmentation of image batches by up to this many pixels (0: off)."""
    feature_dim: int = 50
    """Size of the actor and critic trunk (LayerNorm + tanh over encoder features)."""

    def validate_shared(self, agent: str) -> None:
        """:meth:`AgentConfig.validate_shared`, and the shift and trunk."""
        super().validate_shared(agent)
        if self.shift_pad < 0:
            raise ValueError(f"{agent}.shift_pad: must be >= 0, got {self.shift_pad}")
        if self.feature_dim < 1:
            raise ValueError(f"{agent}.feature_dim: must be at least 1, got {self.feature_dim}")
