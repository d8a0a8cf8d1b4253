"""DDPG for continuous actions, in the DrQ-v2 manner: a critic-trained encoder shared with
the actor, twin critics with the clipped minimum, n-step returns, scheduled Gaussian
exploration noise, random-shift augmentation of image batches."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from reach.agents.aux import AUX_DIM, aux_head, aux_loss, needs_images
from reach.agents.config import ActorCriticConfig
from reach.agents.encoders import is_image_space
from reach.agents.replay import Batch
from reach.agents.runtime import adam, linear_schedule, soft_update, update_average
from reach.vision.augment import random_shift_hwc


@dataclass(frozen=True)
class DDPGConfig(ActorCriticConfig):
    """DDPG hyperparameters (every one is a ``reach train --ddpg.*`` flag)."""

    encoder: Literal["conv", "keypoints"] = "conv"
    """Image encoder: conv (flattened, as DrQ-v2's) or keypoints (spatial soft-argmax)."""
    learning_rate: float = 3e-4
    """Adam step size of actor, critic and encoder."""
    gamma: float = 0.95
    """Discount."""
    batch_size: int = 64
    """Transitions per update."""
    train_freq: int = 2
    """Env steps per update (DrQ-v2 updates every 2 steps)."""
    tau: float = 0.01
    """Polyak weight of the target critic."""
    std_start: float = 1.0
    """Exploration noise std at the start of the schedule."""
    std_end: float = 0.1
    """Exploration noise std at its end."""
    std_steps: int = 100_000
    """Env steps over which the std decays linearly."""
    std_clip: float = 0.3
    """Clip of the target-policy smoothing noise."""

    def validate(self) -> None:
        """Refuse values that cannot train, naming the field."""
        self.validate_shared("ddpg")
        if self.std_steps < 1:
            raise ValueError(f"ddpg.std_steps: must be at least 1, got {self.std_steps}")
        for name in ("std_start", "std_end", "std_clip"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"ddpg.{name}: must be >= 0, got {getattr(self, name)}")


class Actor(nn.Module):
    """Trunk (Linear, LayerNorm, tanh) and a tanh policy head."""

    def __init__(self, in_dim: int, action_dim: int, feature_dim: int, hidden: int) -> None:
        super().__init__()
        self.trunk = nn.Sequential(nn.Linear(in_dim, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())
        self.policy = nn.Sequential(
            nn.Linear(feature_dim, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, action_dim),
        )

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        """Mean action in [-1, 1]."""
        return torch.tanh(self.policy(self.trunk(h)))


class Critic(nn.Module):
    """Trunk and two Q heads (clipped double Q)."""

    def __init__(self, in_dim: int, action_dim: int, feature_dim: int, hidden: int) -> None:
        super().__init__()
        self.trunk = nn.Sequential(nn.Linear(in_dim, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())

        def head() -> nn.Module:
            return nn.Sequential(
                nn.Linear(feature_dim + action_dim, hidden),
                nn.ReLU(),
                nn.Linear(hidden, hidden),
                nn.ReLU(),
                nn.Linear(hidden, 1),
            )

        self.q1, self.q2 = head(), head()

    def forward(self, h: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both Q estimates ``(B,)``."""
        x = torch.cat([self.trunk(h), action], dim=-1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


class DDPG:
    """DrQ-v2-style DDPG (and the base of :class:`reach.agents.sac.SAC`).

    Args:
        obs_space: single-env observation space (uint8 images or flat vectors).
        action_space: ``Box`` in [-1, 1].
        cfg: hyperparameters, a :class:`DDPGConfig` (a subclass passes its own
            :class:`ActorCriticConfig` and overrides what reads the noise schedule).
        total_steps: length of the run (unused by the schedule, kept for symmetry with DQN).
        device: torch device.
        seed: seed of the initialisation, the exploration noise and the augmentation.
    """

    name = "ddpg"
    """The agent's flag prefix, in refusals."""

    def __init__(
        self,
        obs_space: gym.spaces.Space,
        action_space: gym.spaces.Space,
        cfg: ActorCriticConfig,
        total_steps: int,
        device: torch.device,
        seed: int,
    ) -> None:
        if not isinstance(action_space, gym.spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(f"{self.name} needs a flat Box action space, got {action_space}")
        cfg.validate()
        self.cfg, self.device, self.total_steps = cfg, device, total_steps
        self.action_dim = int(action_space.shape[0])
        self.low = np.asarray(action_space.low, dtype=np.float32)
        self.high = np.asarray(action_space.high, dtype=np.float32)
        torch.manual_seed(seed)
        self.images = is_image_space(obs_space)
        if cfg.input_norm and not self.images:
            raise ValueError(f"{self.name}.input_norm: standardizes images; this env observes vectors")
        self.encoder = cfg.make_encoder(obs_space).to(device)
        d = self.encoder.out_dim
        self.actor = self.make_actor(d).to(device)
        self.critic = Critic(d, self.action_dim, cfg.feature_dim, cfg.hidden).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        # The greedy policy's networks (the online modules themselves) and their average
        # (``ema_tau``), which ``act(eval_mode=True)`` uses when there is one.
        self.policy = nn.ModuleDict({"encoder": self.encoder, "actor": self.actor})
        self.policy_ema = copy.deepcopy(self.policy).requires_grad_(False) if cfg.ema_tau > 0 else None
        # The auxiliary localization head (``aux_weight``), built after every other module so
        # that a run without it initialises the same weights as before it existed.
        self.aux_dim, self.aux = 0, None
        # What the training loop asks of an agent (as of DQN): one gradient step per update,
        # no link labels, no supervised start.
        self.gradient_steps, self.aux_links, self.pretrains = 1, False, False
        if cfg.aux_weight > 0:
            if not self.images:
                raise ValueError(needs_images(self.name))
            self.aux_dim = AUX_DIM
            self.aux = aux_head(d, cfg.hidden, AUX_DIM).to(device)
        head = [] if self.aux is None else list(self.aux.parameters())
        self.encoder_opt = adam([*self.encoder.parameters(), *head], lr=cfg.learning_rate)
        self.actor_opt = adam(self.actor.parameters(), lr=cfg.learning_rate)
        self.critic_opt = adam(self.critic.parameters(), lr=cfg.learning_rate)
        self.rng = np.random.default_rng(seed)
        self.torch_gen = torch.Generator().manual_seed(seed)
        self.step = 0
        self.updates = 0

    def make_actor(self, in_dim: int) -> nn.Module:
        """The actor on ``in_dim`` encoder features: deterministic, a tanh-squashed mean."""
        return Actor(in_dim, self.action_dim, self.cfg.feature_dim, self.cfg.hidden)

    def std(self) -> float:
        """Exploration std on its linear schedule."""
        return linear_schedule(self.cfg.std_start, self.cfg.std_end, self.step / self.cfg.std_steps)

    def _scale(self, a: np.ndarray) -> np.ndarray:
        return self.low + (a + 1.0) * 0.5 * (self.high - self.low)

    @torch.no_grad()
    def act(self, obs: np.ndarray, eval_mode: bool = False) -> np.ndarray:
        """Mean action (eval) or mean plus clipped-range Gaussian noise; uniform before learning."""
        n = len(obs)
        if not eval_mode and self.step < self.cfg.learning_starts:
            return self._scale(self.rng.uniform(-1, 1, size=(n, self.action_dim)).astype(np.float32))
        policy = self.policy_ema if eval_mode and self.policy_ema is not None else self.policy
        mu = policy["actor"](policy["encoder"](torch.as_tensor(obs, device=self.device))).cpu().numpy()
        if not eval_mode:
            mu = np.clip(mu + self.rng.normal(0.0, self.std(), size=mu.shape), -1.0, 1.0)
        return self._scale(mu.astype(np.float32))

    def _unit(self, action: np.ndarray) -> torch.Tensor:
        """Replayed actions, stored in env units, in the networks' [-1, 1]."""
        low, high = (torch.as_tensor(v, device=self.device) for v in (self.low, self.high))
        return 2.0 * (torch.as_tensor(action, device=self.device).float() - low) / (high - low) - 1.0

    def _augment(self, x: torch.Tensor) -> torch.Tensor:
        return random_shift_hwc(x, self.cfg.shift_pad, self.torch_gen) if self.images else x

    def update(self, batch: Batch) -> dict[str, float]:
        """One critic (and encoder) step, then one actor step on detached features."""
        dev = self.device
        obs = self._augment(torch.as_tensor(batch.obs, device=dev))
        next_obs = self._augment(torch.as_tensor(batch.next_obs, device=dev))
        action = self._unit(batch.action)
        h = self.encoder(obs)
        stats = self.update_critic(h, action, next_obs, batch)
        # Actor on detached features: the encoder learns from the critic only (DrQ-v2).
        stats.update(self.update_actor(h.detach()))
        soft_update(self.critic_target, self.critic, self.cfg.tau)
        self.updates += 1
        if self.policy_ema is not None:
            update_average(self.policy_ema, self.policy, self.cfg.ema_tau, self.updates)
        return {**stats, "std": self.std()}

    def update_critic(
        self, h: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor, batch: Batch
    ) -> dict[str, float]:
        """The twin critics and the encoder (with the auxiliary loss) on the clipped double-Q
        n-step target."""
        dev = self.device
        reward = torch.as_tensor(batch.reward, device=dev)
        discount = torch.as_tensor(batch.discount, device=dev)
        with torch.no_grad():
            h_next = self.encoder(next_obs)
            mu = self.actor(h_next)
            noise = (torch.randn(mu.shape, generator=self.torch_gen) * self.std()).clamp(
                -self.cfg.std_clip, self.cfg.std_clip
            )
            next_a = (mu + noise.to(dev)).clamp(-1.0, 1.0)
            tq1, tq2 = self.critic_target(h_next, next_a)
            target = reward + discount * torch.min(tq1, tq2)
        return self.fit_critic(h, action, target, batch)

    def fit_critic(
        self, h: torch.Tensor, action: torch.Tensor, target: torch.Tensor, batch: Batch
    ) -> dict[str, float]:
        """One step of the twin critics and the encoder towards ``target`` (rows of ``h`` past
        the batch's are more shifted copies of it), with the auxiliary loss on the first copy."""
        q1, q2 = self.critic(h, action)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        loss = critic_loss
        stats = {"critic_loss": float(critic_loss.detach()), "q_mean": float(q1.detach().mean())}
        if self.aux is not None:
            extra = aux_loss(self.aux, h[: len(batch.reward)], batch.aux, self.name)
            loss = loss + self.cfg.aux_weight * extra
            stats["aux_mse"] = float(extra.detach())
        self.encoder_opt.zero_grad(set_to_none=True)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        self.encoder_opt.step()
        return stats

    def update_actor(self, h: torch.Tensor) -> dict[str, float]:
        """The actor up the critics' minimum, on detached features."""
        a = self.actor(h)
        aq1, aq2 = self.critic(h, a)
        actor_loss = -torch.min(aq1, aq2).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        return {"actor_loss": float(actor_loss.detach())}

    # -- checkpoints ------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Networks, optimisers, counters and RNG states."""
        return {
            "encoder": self.encoder.state_dict(),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "encoder_opt": self.encoder_opt.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "step": self.step,
            "updates": self.updates,
            "rng": self.rng.bit_generator.state,
            "torch_gen": self.torch_gen.get_state(),
            **({"policy_ema": self.policy_ema.state_dict()} if self.policy_ema is not None else {}),
            **({"aux": self.aux.state_dict()} if self.aux is not None else {}),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output; a checkpoint without a part this configuration
        needs is refused before anything is loaded."""
        if self.policy_ema is not None and "policy_ema" not in state:
            raise ValueError(
                f"{self.name}.ema_tau > 0 but the checkpoint holds no averaged weights (policy_ema)"
            )
        if self.aux is not None and "aux" not in state:
            raise ValueError(f"{self.name}.aux_weight > 0 but the checkpoint holds no auxiliary head (aux)")
        for name in ("encoder", "actor", "critic", "critic_target", "encoder_opt", "actor_opt", "critic_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.step, self.updates = int(state["step"]), int(state["updates"])
        self.rng.bit_generator.state = state["rng"]
        self.torch_gen.set_state(state["torch_gen"])
        if self.policy_ema is not None:
            self.policy_ema.load_state_dict(state["policy_ema"])
        if self.aux is not None:
            self.aux.load_state_dict(state["aux"])
