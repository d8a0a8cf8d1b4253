"""REINFORCE (Monte-Carlo policy gradient) with a small torch policy, as in the seed report."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn


@dataclass(frozen=True)
class ReinforceConfig:
    """Hyperparameters of REINFORCE."""

    learning_rate: float = 0.01
    """Adam step size."""
    gamma: float = 0.99
    """Discount of the returns."""
    hidden: int = 32
    """Units in each of the two hidden layers (tanh)."""
    lr_final_fraction: float = 1.0
    """The learning rate decays linearly to this fraction of itself over the training
    episodes (1.0: constant, as in the report)."""

    def validate(self) -> None:
        """Refuse out-of-range values, naming the field."""
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate: must be positive, got {self.learning_rate}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"gamma: in [0, 1], got {self.gamma}")
        if self.hidden < 1:
            raise ValueError(f"hidden: at least 1, got {self.hidden}")
        if not 0 <= self.lr_final_fraction <= 1:
            raise ValueError(f"lr_final_fraction: in [0, 1], got {self.lr_final_fraction}")


def normalized_returns(rewards: list[float] | np.ndarray, gamma: float) -> np.ndarray:
    """Discounted returns ``G_t = sum_k gamma^k r_{t+k}``, then standardised (mean 0, std 1).

    A constant return sequence (std 0) is only centred.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    returns = np.zeros_like(rewards)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    returns -= returns.mean()
    std = returns.std()
    return returns / std if std > 1e-8 else returns


class Reinforce:
    """Softmax policy over discrete actions; one gradient step per finished episode.

    Args:
        obs_dim: observation size.
        n_actions: number of discrete actions.
        cfg: hyperparameters.
        seed: seed of the network initialisation and of action sampling.
        obs_low, obs_high: finite observation bounds, if any: observations are rescaled to
            [-1, 1] (MountainCar's velocity spans only +-0.07, too small for a tanh layer
            to use at its initial weights). Dimensions with unbounded or huge ranges pass
            through unchanged.
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        cfg: ReinforceConfig,
        seed: int,
        obs_low: np.ndarray | None = None,
        obs_high: np.ndarray | None = None,
    ) -> None:
        cfg.validate()
        self.cfg = cfg
        centre, scale = np.zeros(obs_dim), np.ones(obs_dim)
        if obs_low is not None and obs_high is not None:
            finite = np.isfinite(obs_low) & np.isfinite(obs_high) & (obs_high - obs_low < 1e3)
            centre[finite] = (obs_high[finite] + obs_low[finite]) / 2
            scale[finite] = (obs_high[finite] - obs_low[finite]) / 2
        self._centre = torch.as_tensor(centre, dtype=torch.float32)
        self._scale = torch.as_tensor(scale, dtype=torch.float32)
        torch.manual_seed(seed)
        self.policy = nn.Sequential(
            nn.Linear(obs_dim, cfg.hidden),
            nn.Tanh(),
            nn.Linear(cfg.hidden, cfg.hidden),
            nn.Tanh(),
            nn.Linear(cfg.hidden, n_actions),
        )
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=cfg.learning_rate)
        self.generator = torch.Generator().manual_seed(seed)

    def _input(self, obs: np.ndarray) -> torch.Tensor:
        return (torch.as_tensor(obs, dtype=torch.float32) - self._centre) / self._scale

    @torch.no_grad()
    def act(self, obs: np.ndarray, eval_mode: bool = False) -> int:
        """Sample from the policy (argmax when ``eval_mode``)."""
        logits = self.policy(self._input(obs))
        if eval_mode:
            return int(logits.argmax())
        probs = torch.softmax(logits, dim=-1)
        return int(torch.multinomial(probs, 1, generator=self.generator))

    def set_progress(self, fraction: float) -> None:
        """Tell the agent how far through training it is (0..1), for the learning-rate decay."""
        scale = 1.0 + (self.cfg.lr_final_fraction - 1.0) * min(1.0, max(0.0, fraction))
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.learning_rate * scale

    def update(self, observations: np.ndarray, actions: np.ndarray, rewards: np.ndarray) -> dict[str, float]:
        """One policy-gradient step on a whole episode."""
        returns = torch.as_tensor(normalized_returns(rewards, self.cfg.gamma), dtype=torch.float32)
        logits = self.policy(self._input(np.asarray(observations)))
        logp = torch.log_softmax(logits, dim=-1).gather(1, torch.as_tensor(actions).long()[:, None])[:, 0]
        loss = -(logp * returns).mean()
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return {
            "loss": float(loss.detach()),
            "episode_return": float(np.sum(rewards)),
            "length": float(len(rewards)),
        }
