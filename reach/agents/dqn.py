"""DQN for discrete actions: double DQN (or Munchausen DQN, the default), dueling head,
n-step returns, target network (hard copies or Polyak), epsilon schedule, Huber loss,
gradient clipping; images through the keypoint encoder (the default) or the flattened conv
encoder, optionally with DrQ-v2's LayerNorm trunk."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from reach.agents.encoders import (
    adam,
    check_image_encoder,
    is_image_space,
    linear_schedule,
    make_encoder,
    soft_update,
    update_average,
)
from reach.agents.replay import Batch
from reach.vision.augment import random_shift_hwc

AUX_DIM = 4
"""Labels of the auxiliary localization loss: fingertip x, y and target x, y (metres); with
``aux_links``, two more per joint (see :func:`aux_dim`)."""


def localization_errors(predicted: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Euclidean error (m) of the fingertip and of the target in each frame, ``(frames, 2)``,
    from auxiliary outputs and labels (their first ``AUX_DIM`` columns: fingertip xy, target
    xy; link directions, where present, are not scored)."""
    d = np.asarray(predicted)[:, :AUX_DIM] - np.asarray(labels)[:, :AUX_DIM]
    return np.linalg.norm(d.reshape(-1, 2, 2), axis=2)


def aux_dim(cfg: DQNConfig, n_joints: int) -> int:
    """Width of the auxiliary labels: 0 without the loss, else :data:`AUX_DIM` plus, with
    ``aux_links``, the cosine and sine of each link's absolute angle."""
    if cfg.aux_weight <= 0:
        return 0
    if not cfg.aux_links:
        return AUX_DIM
    if n_joints < 1:
        raise ValueError("dqn.aux_links: needs an arm task (the number of joints is unknown)")
    return AUX_DIM + 2 * n_joints


AUX_NEEDS_IMAGES = "dqn.aux_weight: the auxiliary localization loss is for image observations"
"""The refusal of the auxiliary loss on observations that are not images (the agent's and
``reach train``'s, which refuses it before the run directory exists)."""


@dataclass(frozen=True)
class DQNConfig:
    """DQN hyperparameters (every one is a ``reach train --dqn.*`` flag)."""

    learning_rate: float = 5e-4
    """Adam step size."""
    lr_end_factor: float = 1.0
    """Adam step size at the end of the run as a fraction of ``learning_rate``, reached
    linearly over the run's env steps (1: constant), as ``torch.optim.lr_scheduler.LinearLR``'s
    ``end_factor``."""
    gamma: float = 0.99
    """Discount (0.99 measured best of 0 to 0.99 on ``reach-3dof``: BENCHMARKS.md)."""
    batch_size: int = 32
    """Transitions per update."""
    buffer_size: int = 100_000
    """Replay capacity in frames."""
    learning_starts: int = 2_000
    """Env steps of random-ish experience before the first update."""
    train_freq: int = 4
    """Env steps (summed over parallel envs) per gradient update."""
    gradient_steps: int = 1
    """Updates each time ``train_freq`` steps have passed."""
    n_step: int = 3
    """n-step returns."""
    target_update_interval: int = 500
    """Env steps between target-network updates."""
    tau: float = 1.0
    """Target update weight: 1.0 copies (hard), below 1 averages (Polyak)."""
    eps_start: float = 1.0
    """Exploration at step 0."""
    eps_end: float = 0.05
    """Exploration after the schedule."""
    eps_fraction: float = 0.1
    """Fraction of the run over which epsilon decays linearly."""
    max_grad_norm: float = 10.0
    """Gradient clipping (global norm)."""
    double: bool = True
    """Double DQN: the online net picks the next action, the target net scores it."""
    dueling: bool = True
    """Dueling head: value plus mean-centred advantages."""
    hidden: int = 256
    """Units of the head's hidden layer."""
    encoder: Literal["keypoints", "conv"] = "keypoints"
    """Image encoder: ``keypoints`` (two conv layers and a spatial soft-argmax: each
    channel's expected x and y) or ``conv`` (three conv layers, flattened). On
    ``reach-3dof`` from 64x64 pixels the keypoints gave 50% greedy success at 120k steps
    where the conv encoder gave 6-14% (BENCHMARKS.md)."""
    feature_dim: int = 0
    """DrQ-v2's trunk (Linear to this size, LayerNorm, tanh) between the encoder and the head
    when above 0 (0: the encoder feeds the head directly)."""
    channels: tuple[int, int, int] = (16, 32, 32)
    """Widths of the three conv layers (images only)."""
    input_norm: bool = False
    """Standardize each image's channels over its pixels before the encoder (mean 0, spread
    1): the room's overall brightness, contrast and colour cast are taken out, with no
    knowledge of the target room (images only)."""
    shift_pad: int = 0
    """DrQ random-shift augmentation of image batches by up to this many pixels (0: off)."""
    munchausen_alpha: float = 0.9
    """Munchausen DQN (Vieillard et al. 2020) when above 0 (0 turns it off): the target adds
    ``alpha * clip(tau * log pi(a|s), clip, 0)`` for the action taken and bootstraps on the
    soft value of ``pi = softmax(Q_target / tau)`` (``double`` then has no effect). It widens
    the gaps between the actions' values by about ``1 / (1 - alpha)``; the paper uses 0.9.
    On ``reach-3dof`` from the state vector it reached 84% at 200k steps on 2 seeds against
    66% without it (BENCHMARKS.md, "Munchausen DQN")."""
    munchausen_tau: float = 0.03
    """Munchausen entropy temperature."""
    munchausen_clip: float = -1.0
    """Lower clip of the Munchausen term ``tau * log pi``."""
    aux_weight: float = 0.0
    """Auxiliary localization loss (images only; 0: off): a head on the encoder's features
    (``hidden`` units, as the Q head) regresses the fingertip and target xy that the
    simulator reports in ``info``, and ``aux_weight`` times its mean squared error (in m^2)
    is added to the TD loss. Privileged labels at training time only: acting and
    evaluation use the images alone. Needs an env whose ``info`` carries ``fingertip`` and
    ``target`` (the arm tasks)."""
    aux_links: bool = False
    """With ``aux_weight``: also regress each link's direction (cosine and sine of its
    absolute angle, from ``info["joint_angles"]``). Which joint move brings the fingertip
    nearer depends on where the joints are, not only on the fingertip and the target; in
    ``sim`` the TD loss finds the links by itself, behind an appearance randomisation it
    may not."""
    pretrain_episodes: int = 0
    """Supervised start (needs ``aux_weight``; 0: off). Before the first RL step,
    ``reach train`` renders this many episodes of uniform random actions in the training
    domain (``pretrain_frames`` frames each; under the randomized domains each episode is a
    new appearance) and fits the encoder and the auxiliary head to their labels for
    ``pretrain_updates`` batches; the Q head, the target and the averaged nets then start
    from that encoder. A tenth of the episodes is held out and its localization error
    logged (``pretrain/*`` in metrics.jsonl at step 0). Why: behind the ``randomized``
    appearance the encoder learnt by RL fits the rooms in its replay and does not find the
    target in new ones; fitted on the labels of 3,000 rooms it places the fingertip and the
    target about 0.07 m off in unseen ones (BENCHMARKS.md, "Supervised start"), and the
    ``randomized`` arm gets to 24-40% within 300k steps, where it needed 705k for 22%
    without it."""
    pretrain_frames: int = 15
    """Frames per pretraining episode (at most; an episode may end sooner)."""
    pretrain_updates: int = 6000
    """Batches (of ``batch_size``) of the pretraining fit."""
    pretrain_lr: float = 5e-4
    """Adam step size of the pretraining fit (its own optimiser; the RL one starts fresh)."""
    freeze_encoder: bool = False
    """Keep the encoder's weights fixed during RL (the Q and auxiliary heads still learn);
    with ``pretrain_episodes``, the encoder stays as fitted, so the policy keeps what it
    learnt from the pretraining rooms instead of drifting to fit the rooms in its replay."""
    ema_tau: float = 2e-4
    """Greedy policy from a Polyak average of the online weights (0: off, the online
    weights). After the n-th update ``ema = (1 - w) * ema + w * online`` with
    ``w = max(ema_tau, 1 / n)``: a plain mean of every update so far until ``1 / n`` falls to
    ``ema_tau``, an exponential average of about the last ``2 / ema_tau`` updates after that
    (10,000 at the default: 40k env steps at ``train_freq`` 4). Only ``act(eval_mode=True)``
    uses it (periodic evaluations, ``reach eval``, ``reach record``); exploration and the
    TD targets use the online and target nets, so a seeded run trains the same with or
    without it. Why: the greedy policy of one set of weights churns from checkpoint to
    checkpoint (in-training evaluations of 86, 82 and 74% in a row on ``reach-3dof``
    pixels). On ``sim`` pixels (3 seeds, 20 minutes) the averaged weights scored 97, 98 and
    93% where the online weights of the same checkpoints scored 95, 95 and 83%
    (BENCHMARKS.md, "Averaged weights")."""

    def validate(self) -> None:
        """Refuse values that cannot train, naming the field."""
        if not self.learning_rate > 0:
            raise ValueError(f"dqn.learning_rate: must be positive, got {self.learning_rate}")
        if not 0 < self.lr_end_factor <= 1:
            raise ValueError(f"dqn.lr_end_factor: in (0, 1], got {self.lr_end_factor}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"dqn.gamma: in [0, 1], got {self.gamma}")
        for name in (
            "batch_size",
            "buffer_size",
            "train_freq",
            "gradient_steps",
            "n_step",
            "target_update_interval",
            "hidden",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"dqn.{name}: must be at least 1, got {getattr(self, name)}")
        check_image_encoder(self.encoder, "dqn.encoder")
        if self.feature_dim < 0:
            raise ValueError(f"dqn.feature_dim: must be >= 0 (0: no trunk), got {self.feature_dim}")
        if self.shift_pad < 0:
            raise ValueError(f"dqn.shift_pad: must be >= 0, got {self.shift_pad}")
        if self.learning_starts < 0:
            raise ValueError(f"dqn.learning_starts: must be >= 0, got {self.learning_starts}")
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"dqn.batch_size {self.batch_size} is larger than dqn.buffer_size {self.buffer_size}"
            )
        if not 0 < self.tau <= 1:
            raise ValueError(f"dqn.tau: in (0, 1], got {self.tau}")
        if not 0 <= self.ema_tau < 1:
            raise ValueError(f"dqn.ema_tau: in [0, 1) (0: off), got {self.ema_tau}")
        if not 0 <= self.munchausen_alpha < 1:
            raise ValueError(f"dqn.munchausen_alpha: in [0, 1), got {self.munchausen_alpha}")
        if not self.munchausen_tau > 0:
            raise ValueError(f"dqn.munchausen_tau: must be positive, got {self.munchausen_tau}")
        if not self.munchausen_clip < 0:
            raise ValueError(f"dqn.munchausen_clip: must be negative, got {self.munchausen_clip}")
        for name in ("eps_start", "eps_end", "eps_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"dqn.{name}: in [0, 1], got {getattr(self, name)}")
        if not self.aux_weight >= 0:
            raise ValueError(f"dqn.aux_weight: must be >= 0 (0: off), got {self.aux_weight}")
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
        for name in ("pretrain_frames", "pretrain_updates"):
            if getattr(self, name) < 1:
                raise ValueError(f"dqn.{name}: must be at least 1, got {getattr(self, name)}")
        if not self.pretrain_lr > 0:
            raise ValueError(f"dqn.pretrain_lr: must be positive, got {self.pretrain_lr}")


class QNetwork(nn.Module):
    """Encoder plus a (dueling) head over the discrete actions."""

    def __init__(
        self,
        obs_space: gym.spaces.Space,
        n_actions: int,
        hidden: int,
        dueling: bool,
        channels: tuple[int, int, int],
        feature_dim: int,
        encoder: str,
        aux_dim: int = 0,
        input_norm: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = make_encoder(obs_space, channels, encoder, input_norm)
        d = self.encoder.out_dim
        self.trunk = nn.Identity()
        if feature_dim > 0:
            self.trunk = nn.Sequential(nn.Linear(d, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())
            d = feature_dim
        self.dueling = dueling
        self.advantage = nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))
        self.value = nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, 1)) if dueling else None
        self.aux = None  # the auxiliary localization head, on the encoder's features
        if aux_dim:
            e = self.encoder.out_dim
            self.aux = nn.Sequential(nn.Linear(e, hidden), nn.ReLU(), nn.Linear(hidden, aux_dim))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values ``(B, n_actions)``."""
        return self.head(self.encoder(obs))

    def head(self, features: torch.Tensor) -> torch.Tensor:
        """Q-values from the encoder's features."""
        h = self.trunk(features)
        adv = self.advantage(h)
        if self.value is None:
            return adv
        return self.value(h) + adv - adv.mean(dim=1, keepdim=True)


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
            raise ValueError(AUX_NEEDS_IMAGES)
        if cfg.input_norm and not self.images:
            raise ValueError("dqn.input_norm: standardizes images; this env observes vectors")
        self.aux_dim = aux_dim(cfg, n_joints)
        self.q = QNetwork(
            obs_space,
            self.n_actions,
            cfg.hidden,
            cfg.dueling,
            cfg.channels,
            cfg.feature_dim,
            cfg.encoder,
            self.aux_dim,
            cfg.input_norm,
        ).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        # The averaged weights that the greedy policy acts with (``ema_tau``), else the online net.
        self.q_ema = copy.deepcopy(self.q).requires_grad_(False) if cfg.ema_tau > 0 else None
        self.optimizer = adam(self.q.parameters(), lr=cfg.learning_rate)
        self.rng = np.random.default_rng(seed)
        self.torch_gen = torch.Generator().manual_seed(seed)
        self.step = 0
        self.updates = 0
        self._last_target_step = 0

    def learning_rate(self) -> float:
        """Adam step size now: ``learning_rate`` scaled linearly to ``lr_end_factor`` times it
        over the run (a function of the env step, so a resumed run continues the schedule)."""
        factor = linear_schedule(1.0, self.cfg.lr_end_factor, self.step / self.total_steps)
        return self.cfg.learning_rate * factor

    def epsilon(self) -> float:
        """Linear decay from ``eps_start`` to ``eps_end`` over ``eps_fraction`` of the run."""
        frac = self.step / (self.cfg.eps_fraction * self.total_steps + 1e-9)
        return linear_schedule(self.cfg.eps_start, self.cfg.eps_end, frac)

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
        """One gradient step on an n-step batch; returns the loss and value statistics."""
        dev = self.device
        obs = torch.as_tensor(batch.obs, device=dev)
        next_obs = torch.as_tensor(batch.next_obs, device=dev)
        if self.images:
            obs = random_shift_hwc(obs, self.cfg.shift_pad, self.torch_gen)
            next_obs = random_shift_hwc(next_obs, self.cfg.shift_pad, self.torch_gen)
        action = torch.as_tensor(batch.action, device=dev).long()
        reward = torch.as_tensor(batch.reward, device=dev)
        discount = torch.as_tensor(batch.discount, device=dev)
        with torch.no_grad():
            if self.cfg.munchausen_alpha > 0:
                # One target-net pass over both halves: per-sample results are the same as two
                # passes (checked byte for byte on CPU) at about half the cost of two small ones.
                q_obs_target, next_q_target = self.q_target(torch.cat([obs, next_obs])).split(len(obs))
                target = self._munchausen_target(q_obs_target, action, reward, discount, next_q_target)
            else:
                next_q_target = self.q_target(next_obs)
                if self.cfg.double:
                    best = self.q(next_obs).argmax(dim=1, keepdim=True)
                    next_v = next_q_target.gather(1, best).squeeze(1)
                else:
                    next_v = next_q_target.max(dim=1).values
                target = reward + discount * next_v
        if self.cfg.freeze_encoder:
            with torch.no_grad():
                features = self.q.encoder(obs)
        else:
            features = self.q.encoder(obs)
        q = self.q.head(features).gather(1, action[:, None]).squeeze(1)
        td_loss = loss = F.smooth_l1_loss(q, target)
        stats = {}
        if self.aux_dim:
            if batch.aux is None:
                raise ValueError("dqn.aux_weight > 0 needs batches with labels (a replay with aux_dim)")
            aux_loss = F.mse_loss(self.q.aux(features), torch.as_tensor(batch.aux, device=dev))
            loss = loss + self.cfg.aux_weight * aux_loss
            stats["aux_mse"] = float(aux_loss.detach())
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = nn.utils.clip_grad_norm_(self.q.parameters(), self.cfg.max_grad_norm)
        if self.cfg.lr_end_factor != 1.0:
            lr = self.learning_rate()
            for group in self.optimizer.param_groups:
                group["lr"] = lr
        self.optimizer.step()
        self.updates += 1
        if self.cfg.tau < 1.0:
            soft_update(self.q_target, self.q, self.cfg.tau)
        elif self.step - self._last_target_step >= self.cfg.target_update_interval:
            soft_update(self.q_target, self.q, 1.0)
            self._last_target_step = self.step
        if self.q_ema is not None:
            update_average(self.q_ema, self.q, self.cfg.ema_tau, self.updates)
        return {
            "loss": float(td_loss.detach()),
            "q_mean": float(q.detach().mean()),
            "grad_norm": float(grad_norm),
            **stats,
        }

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
        bonus = alpha * (tau * log_pi).clamp(min=self.cfg.munchausen_clip, max=0.0)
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
        optimizer = adam(params, lr=self.cfg.pretrain_lr)
        x_all, y_all = torch.from_numpy(frames), torch.from_numpy(labels)
        recent: list[float] = []
        for i in range(updates):
            idx = torch.randint(len(frames), (self.cfg.batch_size,), generator=self.torch_gen)
            x = x_all[idx].to(self.device)
            if self.images:
                x = random_shift_hwc(x, self.cfg.shift_pad, self.torch_gen)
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

    def state_dict(self) -> dict:
        """Everything needed to continue exactly: networks, optimiser, counters, RNG."""
        return {
            "q": self.q.state_dict(),
            "q_target": self.q_target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "step": self.step,
            "updates": self.updates,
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
        self._last_target_step = int(state["last_target_step"])
        self.rng.bit_generator.state = state["rng"]
        if "torch_gen" in state:
            self.torch_gen.set_state(state["torch_gen"])
        if self.q_ema is not None:
            if "q_ema" not in state:
                raise ValueError("dqn.ema_tau > 0 but the checkpoint holds no averaged weights (q_ema)")
            self.q_ema.load_state_dict(state["q_ema"])
