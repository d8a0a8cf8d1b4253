"""DQN for discrete actions: double DQN (or Munchausen DQN, the default), dueling head,
n-step returns, target network (hard copies or Polyak), epsilon schedule, Huber loss,
gradient clipping; images through the keypoint encoder (the default) or the flattened conv
encoder."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from reach.agents.aux import aux_dim, aux_head, aux_loss, needs_images
from reach.agents.config import AgentConfig
from reach.agents.encoders import is_image_space
from reach.agents.replay import Batch
from reach.agents.runtime import adam, linear_schedule, soft_update, update_average


@dataclass(frozen=True)
class DQNConfig(AgentConfig):
    """DQN hyperparameters (every one is a ``reach train --dqn.*`` flag)."""

    # after the n-th update ema = (1 - w) * ema + w * online, with w = max(ema_tau, 1 / n);
    # exploration and the TD targets keep using the online and target nets
    ema_tau: float = 2e-4
    """Act greedily with a Polyak average of the online weights, this rate at least (0: off)."""
    gradient_steps: int = 1
    """Updates each time ``train_freq`` steps have passed."""
    target_update_interval: int = 500
    """Env steps between hard target-network copies (with ``tau`` 1)."""
    eps_end: float = 0.05
    """Exploration after the schedule."""
    eps_fraction: float = 0.1
    """Fraction of the run over which epsilon decays linearly."""
    max_grad_norm: float = 10.0
    """Gradient clipping (global norm)."""
    dueling: bool = True
    """Dueling head: value plus mean-centred advantages."""
    # the target adds alpha * clip(tau * log pi(a|s), -1, 0) for the action taken and
    # bootstraps on the soft value of pi = softmax(Q_target / tau) (Vieillard et al. 2020,
    # whose lower clip of -1 this keeps)
    munchausen_alpha: float = 0.9
    """Munchausen DQN's weight on the scaled log-policy of the action taken (0: double-DQN targets)."""
    munchausen_tau: float = 0.03
    """Munchausen entropy temperature."""
    aux_links: bool = False
    """With aux_weight: also regress each link's direction (cosine and sine of its angle)."""
    pretrain_episodes: int = 0
    """Supervised start: fit encoder and aux head on this many rendered rooms first (0: off)."""
    pretrain_updates: int = 6000
    """Batches of the pretraining fit (its own Adam optimiser, at ``learning_rate``)."""

    def validate(self) -> None:
        """Refuse values that cannot train, naming the field."""
        self.validate_shared("dqn")
        for name in ("gradient_steps", "target_update_interval", "pretrain_updates"):
            if getattr(self, name) < 1:
                raise ValueError(f"dqn.{name}: must be at least 1, got {getattr(self, name)}")
        if not 0 <= self.munchausen_alpha < 1:
            raise ValueError(f"dqn.munchausen_alpha: in [0, 1), got {self.munchausen_alpha}")
        if not self.munchausen_tau > 0:
            raise ValueError(f"dqn.munchausen_tau: must be positive, got {self.munchausen_tau}")
        for name in ("eps_end", "eps_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"dqn.{name}: in [0, 1], got {getattr(self, name)}")
        if self.aux_links and not self.aux_weight > 0:
            raise ValueError(
                "dqn.aux_links: adds labels to the auxiliary loss, which is off (dqn.aux_weight 0)"
            )
        if not self.max_grad_norm > 0:
            raise ValueError(f"dqn.max_grad_norm: must be positive, got {self.max_grad_norm}")
        if self.pretrain_episodes < 0:
            raise ValueError(f"dqn.pretrain_episodes: must be >= 0 (0: off), got {self.pretrain_episodes}")
        if self.pretrain_episodes and not self.aux_weight > 0:
            raise ValueError(
                "dqn.pretrain_episodes: fits the auxiliary head's labels, which are off (dqn.aux_weight 0)"
            )

    def aux_dim(self, n_joints: int) -> int:
        """Width of this configuration's auxiliary labels for an arm of ``n_joints``."""
        return aux_dim(self.aux_weight, self.aux_links, n_joints)


class QNetwork(nn.Module):
    """Encoder plus a (dueling) head over the discrete actions, and the auxiliary head."""

    def __init__(self, obs_space: gym.spaces.Space, n_actions: int, cfg: DQNConfig, aux_dim: int = 0) -> None:
        super().__init__()
        self.encoder = cfg.make_encoder(obs_space)
        d = self.encoder.out_dim
        hidden = cfg.hidden
        self.advantage = nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))
        self.value = (
            nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, 1)) if cfg.dueling else None
        )
        # the auxiliary localization head, on the encoder's features; built last, so that a
        # run without it initialises the same weights
        self.aux = aux_head(self.encoder.out_dim, hidden, aux_dim) if aux_dim else None

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values ``(B, n_actions)``."""
        return self.head(self.encoder(obs))

    def head(self, features: torch.Tensor) -> torch.Tensor:
        """Q-values from the encoder's features."""
        adv = self.advantage(features)
        if self.value is None:
            return adv
        return self.value(features) + adv - adv.mean(dim=1, keepdim=True)


class DQN:
    """Dueling, n-step DQN with Munchausen targets (the default) or double-DQN targets.

    Args:
        obs_space: single-env observation space (uint8 images or flat vectors).
        action_space: ``Discrete``.
        cfg: hyperparameters.
        total_steps: length of the run, for the epsilon schedule.
        device: torch device.
        seed: seed of the network initialisation and of exploration.
    """

    def __init__(
        self,
        obs_space: gym.spaces.Space,
        action_space: gym.spaces.Space,
        cfg: DQNConfig,
        total_steps: int,
        device: torch.device,
        seed: int,
        n_joints: int = 0,
    ) -> None:
        if not isinstance(action_space, gym.spaces.Discrete):
            raise ValueError(f"DQN needs a Discrete action space, got {action_space}")
        cfg.validate()
        self.cfg, self.device, self.total_steps = cfg, device, max(1, total_steps)
        self.n_actions = int(action_space.n)
        torch.manual_seed(seed)
        self.images = is_image_space(obs_space)
        if cfg.aux_weight > 0 and not self.images:
            raise ValueError(needs_images("dqn"))
        if cfg.input_norm and not self.images:
            raise ValueError("dqn.input_norm: standardizes images; this env observes vectors")
        self.aux_dim = cfg.aux_dim(n_joints)
        self.q = QNetwork(obs_space, self.n_actions, cfg, self.aux_dim).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        # The averaged weights that the greedy policy acts with (``ema_tau``), else the online net.
        self.q_ema = copy.deepcopy(self.q).requires_grad_(False) if cfg.ema_tau > 0 else None
        self.optimizer = adam(self.q.parameters(), lr=cfg.learning_rate)
        self.rng = np.random.default_rng(seed)
        self.torch_gen = torch.Generator().manual_seed(seed)
        self.step = 0
        self.updates = 0
        self._last_target_step = 0

    def epsilon(self) -> float:
        """Linear decay from 1 (all random) to ``eps_end`` over ``eps_fraction`` of the run."""
        frac = self.step / (self.cfg.eps_fraction * self.total_steps + 1e-9)
        return linear_schedule(1.0, self.cfg.eps_end, frac)

    @torch.no_grad()
    def act(self, obs: np.ndarray, eval_mode: bool = False) -> np.ndarray:
        """Actions for a batch of observations: greedy, or epsilon-greedy when training."""
        n = len(obs)
        if eval_mode:
            return self._greedy(obs, eval_mode=True)
        explore = self.rng.random(n) < self.epsilon()
        random_actions = self.rng.integers(self.n_actions, size=n)
        if explore.all():  # no network pass when every action is random (same draws, same actions)
            return random_actions.astype(np.int64)
        return np.where(explore, random_actions, self._greedy(obs)).astype(np.int64)

    def _greedy(self, obs: np.ndarray, eval_mode: bool = False) -> np.ndarray:
        net = self.q_ema if eval_mode and self.q_ema is not None else self.q
        return net(torch.as_tensor(obs, device=self.device)).argmax(dim=1).cpu().numpy().astype(np.int64)

    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step on an n-step batch: the TD target, the losses, the step."""
        dev = self.device
        obs = torch.as_tensor(batch.obs, device=dev)
        next_obs = torch.as_tensor(batch.next_obs, device=dev)
        action = torch.as_tensor(batch.action, device=dev).long()
        target = self._td_target(obs, next_obs, action, batch)
        loss, stats = self._losses(obs, action, target, batch)
        stats["grad_norm"] = self._step(loss)
        return stats

    @torch.no_grad()
    def _td_target(
        self, obs: torch.Tensor, next_obs: torch.Tensor, action: torch.Tensor, batch: Batch
    ) -> torch.Tensor:
        """The n-step target of each transition: Munchausen's, or double DQN's."""
        reward = torch.as_tensor(batch.reward, device=self.device)
        discount = torch.as_tensor(batch.discount, device=self.device)
        if self.cfg.munchausen_alpha > 0:
            # One target-net pass over both halves: per-sample results are the same as two
            # passes, at about half the cost of two small ones.
            q_obs_target, next_q_target = self.q_target(torch.cat([obs, next_obs])).split(len(obs))
            return self._munchausen_target(q_obs_target, action, reward, discount, next_q_target)
        best = self.q(next_obs).argmax(dim=1, keepdim=True)
        next_v = self.q_target(next_obs).gather(1, best).squeeze(1)
        return reward + discount * next_v

    def _losses(
        self, obs: torch.Tensor, action: torch.Tensor, target: torch.Tensor, batch: Batch
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """The Huber TD loss plus the weighted auxiliary loss, and their statistics."""
        features = self.q.encoder(obs)
        q = self.q.head(features).gather(1, action[:, None]).squeeze(1)
        td_loss = loss = F.smooth_l1_loss(q, target)
        stats = {"loss": float(td_loss.detach()), "q_mean": float(q.detach().mean())}
        if self.aux_dim:
            extra = aux_loss(self.q.aux, features, batch.aux, "dqn")
            loss = loss + self.cfg.aux_weight * extra
            stats["aux_mse"] = float(extra.detach())
        return loss, stats

    def _step(self, loss: torch.Tensor) -> float:
        """Backward, clip, the optimiser step, then the target and averaged weights; returns
        the gradient norm before clipping."""
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = nn.utils.clip_grad_norm_(self.q.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        if self.cfg.tau < 1.0:
            soft_update(self.q_target, self.q, self.cfg.tau)
        elif self.step - self._last_target_step >= self.cfg.target_update_interval:
            soft_update(self.q_target, self.q, 1.0)
            self._last_target_step = self.step
        if self.q_ema is not None:
            update_average(self.q_ema, self.q, self.cfg.ema_tau, self.updates)
        return float(grad_norm)

    def _munchausen_target(
        self,
        q_obs_target: torch.Tensor,
        action: torch.Tensor,
        reward: torch.Tensor,
        discount: torch.Tensor,
        next_q_target: torch.Tensor,
    ) -> torch.Tensor:
        """Munchausen target from the target net's values on the observations and on the
        n-step next observations; with n-step returns the log-policy term is the first action's."""
        tau, alpha = self.cfg.munchausen_tau, self.cfg.munchausen_alpha
        log_pi = F.log_softmax(q_obs_target / tau, dim=1).gather(1, action[:, None]).squeeze(1)
        bonus = alpha * (tau * log_pi).clamp(min=-1.0, max=0.0)
        next_log_pi = F.log_softmax(next_q_target / tau, dim=1)
        next_v = (next_log_pi.exp() * (next_q_target - tau * next_log_pi)).sum(dim=1)
        return reward + bonus + discount * next_v

    # -- checkpoints ------------------------------------------------------------------------------
    def pretrain(
        self, frames: np.ndarray, labels: np.ndarray, updates: int, on_update=None
    ) -> dict[str, float]:
        """Fit the encoder and the auxiliary head to ``labels`` (MSE) on ``frames`` (uint8
        ``(N, H, W, C)``), ``updates`` batches of ``batch_size`` drawn from this agent's
        generator, with the same random shift as the TD updates; then copy the fitted
        weights into the target and averaged nets. ``on_update(i, mse)`` is called after
        each batch. Returns the mean MSE of the last 100 batches."""
        if self.q.aux is None:
            raise ValueError("pretraining fits the auxiliary head: dqn.aux_weight must be > 0")
        if len(frames) != len(labels) or labels.shape[1:] != (self.aux_dim,):
            raise ValueError(
                f"pretraining needs one label row of width {self.aux_dim} per frame, "
                f"got {len(frames)} frames and labels of shape {labels.shape}"
            )
        params = [*self.q.encoder.parameters(), *self.q.aux.parameters()]
        optimizer = adam(params, lr=self.cfg.learning_rate)
        x_all, y_all = torch.from_numpy(frames), torch.from_numpy(labels)
        recent: list[float] = []
        for i in range(updates):
            idx = torch.randint(len(frames), (self.cfg.batch_size,), generator=self.torch_gen)
            x = x_all[idx].to(self.device)
            loss = F.mse_loss(self.q.aux(self.q.encoder(x)), y_all[idx].to(self.device))
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            recent = [*recent[-99:], float(loss.detach())]
            if on_update is not None:
                on_update(i, recent[-1])
        self.q_target.load_state_dict(self.q.state_dict())
        if self.q_ema is not None:
            self.q_ema.load_state_dict(self.q.state_dict())
        return {"mse": float(np.mean(recent)) if recent else float("nan")}

    @torch.no_grad()
    def localize(self, frames: np.ndarray, chunk: int = 256) -> np.ndarray:
        """The auxiliary head's labels for uint8 ``frames`` (``(N, aux_dim)``; online net)."""
        if self.q.aux is None:
            raise ValueError("no auxiliary head (dqn.aux_weight 0)")
        out = [
            self.q.aux(self.q.encoder(torch.from_numpy(frames[i : i + chunk]).to(self.device))).cpu().numpy()
            for i in range(0, len(frames), chunk)
        ]
        return np.concatenate(out) if out else np.zeros((0, self.aux_dim), np.float32)

    # What the training loop asks of an agent (DDPG answers the same three).
    @property
    def gradient_steps(self) -> int:
        """Gradient steps per update."""
        return self.cfg.gradient_steps

    @property
    def aux_links(self) -> bool:
        """Whether the auxiliary labels include the links' points."""
        return self.cfg.aux_links

    @property
    def pretrains(self) -> bool:
        """Whether a supervised start fits the auxiliary head before RL."""
        return self.cfg.pretrain_episodes > 0

    def state_dict(self) -> dict:
        """Everything needed to continue exactly: networks, optimiser, counters, RNG."""
        return {
            "q": self.q.state_dict(),
            "q_target": self.q_target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "step": self.step,
            "updates": self.updates,
            "total_steps": self.total_steps,
            "last_target_step": self._last_target_step,
            "rng": self.rng.bit_generator.state,
            "torch_gen": self.torch_gen.get_state(),
            **({"q_ema": self.q_ema.state_dict()} if self.q_ema is not None else {}),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output."""
        self.q.load_state_dict(state["q"])
        self.q_target.load_state_dict(state["q_target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step, self.updates = int(state["step"]), int(state["updates"])
        # The exploration schedule stays the one the run started with when it is continued
        # to a larger total (checkpoints written before this was saved use the new total).
        self.total_steps = int(state.get("total_steps", self.total_steps))
        self._last_target_step = int(state["last_target_step"])
        self.rng.bit_generator.state = state["rng"]
        if "torch_gen" in state:
            self.torch_gen.set_state(state["torch_gen"])
        if self.q_ema is not None:
            if "q_ema" not in state:
                raise ValueError("dqn.ema_tau > 0 but the checkpoint holds no averaged weights (q_ema)")
            self.q_ema.load_state_dict(state["q_ema"])
