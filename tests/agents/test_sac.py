"""SAC's parts on hand-made batches: the squashed Gaussian's density, the soft target averaged
over K copies, the actor's and the temperature's steps, and the augmentation of its M copies."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

from reach.agents.replay import Batch
from reach.agents.sac import LOG_STD_MAX, LOG_STD_MIN, SAC, SACConfig, tanh_gaussian_log_prob

ACTIONS = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def _agent(obs_space: gym.spaces.Space, **overrides: object) -> SAC:
    cfg = SACConfig(**{"batch_size": 4, "buffer_size": 8, "hidden": 16, "feature_dim": 8, **overrides})
    return SAC(obs_space, ACTIONS, cfg, 100, torch.device("cpu"), 0)


def _batch(obs: np.ndarray, next_obs: np.ndarray) -> Batch:
    n = len(obs)
    return Batch(
        obs=obs,
        action=np.linspace(-0.9, 0.9, 2 * n, dtype=np.float32).reshape(n, 2),
        reward=np.arange(n, dtype=np.float32),
        next_obs=next_obs,
        discount=np.full(n, 0.9, dtype=np.float32),
    )


def test_the_squashed_gaussians_density_matches_torchs_transformed_distribution() -> None:
    from torch.distributions import Normal, TanhTransform, TransformedDistribution

    gen = torch.Generator().manual_seed(0)
    mu, log_std = torch.randn(5, 3, generator=gen), torch.rand(5, 3, generator=gen) - 1.0
    u = mu + log_std.exp() * torch.randn(5, 3, generator=gen) * 2.0
    reference = TransformedDistribution(Normal(mu, log_std.exp()), [TanhTransform()])
    want = reference.log_prob(torch.tanh(u)).sum(dim=-1)
    torch.testing.assert_close(tanh_gaussian_log_prob(u, mu, log_std), want, rtol=1e-4, atol=1e-4)
    # stable where tanh saturates (the transformed distribution's inverse is not)
    far = tanh_gaussian_log_prob(torch.full((1, 1), 30.0), torch.zeros(1, 1), torch.zeros(1, 1))
    assert torch.isfinite(far).all()


def test_the_actors_log_std_stays_within_drqs_bounds_and_eval_acts_on_the_mean() -> None:
    agent = _agent(gym.spaces.Box(-1, 1, shape=(3,), dtype=np.float32))
    h = torch.randn(6, agent.encoder.out_dim) * 100
    mu, log_std = agent.actor.gaussian(h)
    assert log_std.min() >= LOG_STD_MIN and log_std.max() <= LOG_STD_MAX
    torch.testing.assert_close(agent.actor(h), torch.tanh(mu))
    action, log_pi = agent.actor.sample(h, torch.Generator().manual_seed(1))
    assert action.shape == (6, 2) and log_pi.shape == (6,) and action.abs().max() <= 1.0


class _FixedCritic(nn.Module):
    """Q1 = sum of the features plus 2 a_0, Q2 = Q1 + 1 - 3 a_1 (so which is the minimum
    depends on the action)."""

    def forward(self, h: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        q1 = h.sum(dim=-1) + 2.0 * a[:, 0]
        return q1, q1 + 1.0 - 3.0 * a[:, 1]


def test_the_soft_target_averages_min_q_less_alpha_log_pi_over_k_copies() -> None:
    agent = _agent(gym.spaces.Box(-1, 1, shape=(3,), dtype=np.float32), target_augs=3, init_temperature=0.5)
    agent.encoder = nn.Identity()  # features are the observations themselves
    agent.critic_target = _FixedCritic()
    draws = torch.tensor(
        [[0.5, 0.1], [-0.2, 0.9], [0.3, -0.4], [0.0, 0.0], [0.8, 0.2], [-0.6, 0.5]]
    )  # K = 3 copies of a batch of 2, copy-major
    log_pis = torch.tensor([-1.0, 0.5, 2.0, -0.5, 0.0, 1.5])
    agent.actor.sample = lambda h, gen: (draws[: len(h)], log_pis[: len(h)])  # type: ignore[method-assign]
    next_obs = np.array([[1.0, 2.0, 3.0], [0.0, -1.0, 0.5]], dtype=np.float32)
    batch = _batch(next_obs, next_obs)
    got = agent.soft_target(batch)
    want = []
    for i in range(2):
        values = []
        for k in range(3):
            a, lp = draws[2 * k + i].numpy(), float(log_pis[2 * k + i])
            q1 = next_obs[i].sum() + 2 * a[0]
            values.append(min(q1, q1 + 1 - 3 * a[1]) - 0.5 * lp)
        want.append(batch.reward[i] + 0.9 * np.mean(values))
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-5)


def test_the_actor_and_temperature_steps_follow_their_losses() -> None:
    agent = _agent(gym.spaces.Box(-1, 1, shape=(3,), dtype=np.float32), init_temperature=0.2)
    agent.critic = _FixedCritic()
    h = torch.randn(4, agent.encoder.out_dim, generator=torch.Generator().manual_seed(2))
    gen_state = agent.torch_gen.get_state()
    action, log_pi = agent.actor.sample(h, agent.torch_gen)
    agent.torch_gen.set_state(gen_state)
    q1, q2 = _FixedCritic()(h, action)
    want_actor = float((0.2 * log_pi - torch.min(q1, q2)).mean().detach())
    before = float(agent.log_alpha.detach())
    stats = agent.update_actor(h)
    assert stats["actor_loss"] == pytest.approx(want_actor, rel=1e-5)
    assert stats["entropy"] == pytest.approx(float(-log_pi.mean().detach()), rel=1e-5)
    # d(alpha loss)/d(log alpha) = alpha * mean(-log pi - target entropy): its sign picks the
    # direction, and Adam's first step moves log alpha by about the step size
    gradient_sign = math.copysign(1.0, float((-log_pi).mean().detach()) - agent.target_entropy)
    moved = float(agent.log_alpha.detach()) - before
    assert moved == pytest.approx(-gradient_sign * agent.cfg.learning_rate, rel=1e-3)
    assert agent.target_entropy == -2.0


def test_the_m_copies_are_shifted_pixels_and_nothing_else() -> None:
    pad = 2
    agent = _agent(gym.spaces.Box(0, 255, shape=(36, 36, 3), dtype=np.uint8), loss_augs=3, shift_pad=pad)
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, (4, 36, 36, 3), dtype=np.uint8)
    batch = _batch(obs, rng.integers(0, 256, (4, 36, 36, 3), dtype=np.uint8))
    seen: list[torch.Tensor] = []
    encode = agent.encoder.forward
    agent.encoder.forward = lambda x: (seen.append(x.clone()), encode(x))[1]  # type: ignore[method-assign]
    critic_actions: list[torch.Tensor] = []
    critic = agent.critic.forward
    agent.critic.forward = lambda h, a: (critic_actions.append(a.clone()), critic(h, a))[1]  # type: ignore[method-assign]
    agent.update(batch)
    copies = next(x for x in seen if len(x) == 3 * 4).numpy()  # the critic's M copies
    padded = np.pad(obs, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
    shifts = set()
    for row, image in enumerate(copies):
        src = padded[row % 4]
        found = [
            (dy, dx)
            for dy in range(2 * pad + 1)
            for dx in range(2 * pad + 1)
            if np.array_equal(src[dy : dy + 36, dx : dx + 36], image)
        ]
        assert found, f"copy {row} is not a shift of its observation"
        shifts.add((row % 4, found[0]))
    assert len(shifts) > 4, "the copies are shifted independently"
    unit = agent._unit(batch.action)
    torch.testing.assert_close(critic_actions[0], unit.repeat(3, 1))  # actions untouched


def test_bad_values_are_refused_naming_the_field() -> None:
    for field, value in (("target_augs", 0), ("loss_augs", 0), ("actor_every", 0), ("init_temperature", 0.0)):
        with pytest.raises(ValueError, match=f"sac.{field}"):
            SACConfig(**{field: value}).validate()
    with pytest.raises(ValueError, match="sac needs a flat Box action space"):
        SAC(gym.spaces.Box(-1, 1, (3,)), gym.spaces.Discrete(3), SACConfig(), 10, torch.device("cpu"), 0)


def test_a_checkpoint_without_the_temperature_is_refused() -> None:
    agent = _agent(gym.spaces.Box(-1, 1, shape=(3,), dtype=np.float32))
    state = agent.state_dict()
    state["log_alpha"] = torch.tensor([0.7])
    other = _agent(gym.spaces.Box(-1, 1, shape=(3,), dtype=np.float32))
    other.load_state_dict(state)
    assert float(other.log_alpha.detach()) == pytest.approx(0.7)
    del state["log_alpha"]
    with pytest.raises(ValueError, match="log_alpha"):
        other.load_state_dict(state)
