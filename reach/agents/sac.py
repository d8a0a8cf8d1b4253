"""SAC for continuous actions with DrQ's regularisation (Kostrikov et al. 2020): random
shifts of the observations, the critic's target averaged over K shifted copies of the next
observation and its loss over M shifted copies of the observation, a learned temperature
with a target entropy of -|A|, the encoder trained by the critic only, the actor (and the
Polyak-averaged target critic) updated every second update.

It is :class:`reach.agents.ddpg.DDPG` (encoder, twin critics, auxiliary head, averaged
greedy weights, checkpoints, the loop's interface) with a tanh-Gaussian actor and the
entropy terms in place of the deterministic actor and its scheduled noise. As in DrQ-v2 and
this package's DDPG, the target critic's heads read the online encoder's features (no target
encoder).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from reach.agents.config import ActorCriticConfig
from reach.agents.ddpg import DDPG, Actor
from reach.agents.replay import Batch
from reach.agents.runtime import adam, soft_update, update_average

LOG_STD_MIN, LOG_STD_MAX = -10.0, 2.0
"""DrQ's bounds of the actor's log standard deviation (before the tanh squash)."""


@dataclass(frozen=True)
class SACConfig(ActorCriticConfig):
    """SAC hyperparameters (every one is a ``reach train --sac.*`` flag)."""

    encoder: Literal["conv", "keypoints"] = "conv"
    """Image encoder: conv (flattened) or keypoints (spatial soft-argmax)."""
    learning_rate: float = 1e-3
    """Adam step size of actor, critic, encoder and temperature."""
    batch_size: int = 128
    """Transitions per update."""
    learning_starts: int = 1_000
    """Env steps of uniform random actions before the first update."""
    train_freq: int = 2
    """Env steps per update."""
    n_step: int = 1
    """n-step returns."""
    tau: float = 0.01
    """Polyak weight of the target critic."""
    hidden: int = 1024
    """Units of the two hidden layers of the actor and of each critic head."""
    init_temperature: float = 0.1
    """Entropy temperature at the start (learned after)."""
    target_augs: int = 2
    """K: shifted copies of the next observation the critic's target is averaged over."""
    loss_augs: int = 2
    """M: shifted copies of the observation the critic's loss is averaged over."""
    actor_every: int = 2
    """Updates per actor, temperature and target-critic step."""

    def validate(self) -> None:
        """Refuse values that cannot train, naming the field."""
        self.validate_shared("sac")
        for name in ("target_augs", "loss_augs", "actor_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"sac.{name}: must be at least 1, got {getattr(self, name)}")
        if not self.init_temperature > 0:
            raise ValueError(f"sac.init_temperature: must be positive, got {self.init_temperature}")


def tanh_gaussian_log_prob(u: torch.Tensor, mu: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Log-density of ``tanh(u)`` for ``u ~ N(mu, exp(log_std))``, summed over the action's
    dimensions: the Gaussian's, less the log-Jacobian of the squash, ``log(1 - tanh(u)^2)``
    written stably as ``2 (log 2 - u - softplus(-2u))``."""
    gaussian = -0.5 * ((u - mu) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    squash = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
    return (gaussian - squash).sum(dim=-1)


class GaussianActor(Actor):
    """DDPG's actor with twice the outputs: the mean and log-std of a Gaussian squashed by tanh."""

    def __init__(self, in_dim: int, action_dim: int, feature_dim: int, hidden: int) -> None:
        super().__init__(in_dim, 2 * action_dim, feature_dim, hidden)

    def gaussian(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-std (tanh-bounded to [LOG_STD_MIN, LOG_STD_MAX]) before the squash."""
        mu, log_std = self.policy(self.trunk(h)).chunk(2, dim=-1)
        return mu, LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1.0)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        """The greedy action in [-1, 1]: the squashed mean."""
        return torch.tanh(self.gaussian(h)[0])

    def sample(self, h: torch.Tensor, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised action in [-1, 1] and its log-probability, ``(B, A)`` and ``(B,)``."""
        mu, log_std = self.gaussian(h)
        noise = torch.randn(mu.shape, generator=generator).to(mu.device)
        u = mu + log_std.exp() * noise
        return torch.tanh(u), tanh_gaussian_log_prob(u, mu, log_std)


class SAC(DDPG):
    """DrQ's SAC; arguments as :class:`DDPG`'s, with a :class:`SACConfig`."""

    name = "sac"

    def __init__(
        self,
        obs_space: gym.spaces.Space,
        action_space: gym.spaces.Space,
        cfg: SACConfig,
        total_steps: int,
        device: torch.device,
        seed: int,
    ) -> None:
        super().__init__(obs_space, action_space, cfg, total_steps, device, seed)
        self.log_alpha = torch.tensor([math.log(cfg.init_temperature)], device=device, requires_grad=True)
        self.alpha_opt = adam([self.log_alpha], lr=cfg.learning_rate)
        self.target_entropy = -float(self.action_dim)

    def make_actor(self, in_dim: int) -> nn.Module:
        """The tanh-Gaussian actor."""
        return GaussianActor(in_dim, self.action_dim, self.cfg.feature_dim, self.cfg.hidden)

    @property
    def alpha(self) -> torch.Tensor:
        """The entropy temperature."""
        return self.log_alpha.exp()

    @torch.no_grad()
    def act(self, obs: np.ndarray, eval_mode: bool = False) -> np.ndarray:
        """The squashed mean (eval), a sample of the policy (training), uniform before learning."""
        if eval_mode or self.step < self.cfg.learning_starts:
            return super().act(obs, eval_mode)
        h = self.encoder(torch.as_tensor(obs, device=self.device))
        return self._scale(self.actor.sample(h, self.torch_gen)[0].cpu().numpy().astype(np.float32))

    def update(self, batch: Batch) -> dict[str, float]:
        """One critic (and encoder) step on M shifted copies towards the target averaged over
        K; every ``actor_every`` updates, one actor and temperature step on the first copy's
        detached features and one Polyak step of the target critic."""
        cfg, b = self.cfg, len(batch.reward)
        target = self.soft_target(batch)
        h = self.encoder(self._shifted_copies(batch.obs, cfg.loss_augs))
        action = self._unit(batch.action).repeat(cfg.loss_augs, 1)
        stats = self.fit_critic(h, action, target.repeat(cfg.loss_augs), batch)
        self.updates += 1
        if self.updates % cfg.actor_every == 0:
            stats.update(self.update_actor(h[:b].detach()))
            soft_update(self.critic_target, self.critic, cfg.tau)
        if self.policy_ema is not None:
            update_average(self.policy_ema, self.policy, cfg.ema_tau, self.updates)
        return {**stats, "alpha": float(self.alpha.detach())}

    def _shifted_copies(self, obs: np.ndarray, n: int) -> torch.Tensor:
        """``n`` copies of a batch of observations, copy-major, each image shifted on its own."""
        x = torch.as_tensor(obs, device=self.device)
        return self._augment(x.repeat(n, *([1] * (x.dim() - 1))))

    @torch.no_grad()
    def soft_target(self, batch: Batch) -> torch.Tensor:
        """The soft n-step target ``r + discount * (min Q' - alpha log pi)``, each term on a
        shifted copy of the next observation, averaged over K copies: ``(B,)``."""
        k, b = self.cfg.target_augs, len(batch.reward)
        h_next = self.encoder(self._shifted_copies(batch.next_obs, k))
        next_a, log_pi = self.actor.sample(h_next, self.torch_gen)
        tq1, tq2 = self.critic_target(h_next, next_a)
        value = (torch.min(tq1, tq2) - self.alpha * log_pi).view(k, b).mean(dim=0)
        reward = torch.as_tensor(batch.reward, device=self.device)
        return reward + torch.as_tensor(batch.discount, device=self.device) * value

    def update_actor(self, h: torch.Tensor) -> dict[str, float]:
        """The actor up ``min Q - alpha log pi`` on detached features (the critics' weights
        frozen for it), then the temperature towards the target entropy."""
        action, log_pi = self.actor.sample(h, self.torch_gen)
        self.critic.requires_grad_(False)
        q1, q2 = self.critic(h, action)
        self.critic.requires_grad_(True)
        actor_loss = (self.alpha.detach() * log_pi - torch.min(q1, q2)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        alpha_loss = (self.alpha * (-log_pi.detach() - self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        return {"actor_loss": float(actor_loss.detach()), "entropy": float(-log_pi.detach().mean())}

    # -- checkpoints ------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """DDPG's state and the temperature with its optimiser."""
        temperature = {"log_alpha": self.log_alpha.detach().clone(), "alpha_opt": self.alpha_opt.state_dict()}
        return {**super().state_dict(), **temperature}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output; one without the temperature is refused first."""
        if "log_alpha" not in state:
            raise ValueError("a sac checkpoint holds the temperature (log_alpha); this one does not")
        super().load_state_dict(state)
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
