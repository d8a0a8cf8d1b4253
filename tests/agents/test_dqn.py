"""DQN targets computed by hand: the Munchausen term and its soft bootstrap."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from reach.agents.aux import localization_errors
from reach.agents.dqn import DQN, DQNConfig
from reach.agents.replay import Batch


def _agent(**overrides) -> DQN:
    space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    cfg = DQNConfig(batch_size=2, buffer_size=10, hidden=8, **overrides)
    return DQN(space, gym.spaces.Discrete(3), cfg, 100, torch.device("cpu"), 0)


def _state_batch() -> Batch:
    """Two transitions of the 2-vector observations of :func:`_agent`."""
    return Batch(
        obs=np.zeros((2, 2), np.float32),
        action=np.array([0, 1]),
        reward=np.array([1.0, 0.0], np.float32),
        discount=np.array([0.9, 0.0], np.float32),
        next_obs=np.ones((2, 2), np.float32),
    )


def test_localization_errors_are_per_frame_distances_of_fingertip_and_target() -> None:
    predicted = np.array([[0.0, 0.0, 1.0, 1.0, 0.5, 0.5], [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]], np.float32)
    labels = np.array([[0.3, 0.4, 1.0, 0.0, -9.0, 9.0], [1.0, 1.0, 0.6, 0.8, 0.0, 0.0]], np.float32)
    # Link directions (columns 4 on) are not scored.
    np.testing.assert_allclose(localization_errors(predicted, labels), [[0.5, 1.0], [0.0, 1.0]], rtol=1e-6)


def test_munchausen_target_matches_a_hand_computed_case() -> None:
    agent = _agent(munchausen_alpha=0.9, munchausen_tau=0.5)
    q_obs = torch.tensor([[1.0, 0.0, 0.5], [0.0, 0.0, 0.0]])
    q_next = torch.tensor([[2.0, 1.0, 0.0], [0.0, 3.0, 0.0]])
    action = torch.tensor([1, 2])
    reward = torch.tensor([0.5, -1.0])
    discount = torch.tensor([0.9, 0.0])
    got = agent._munchausen_target(q_obs, action, reward, discount, q_next)

    def log_softmax(x: np.ndarray, tau: float) -> np.ndarray:
        z = x / tau
        return z - np.log(np.exp(z).sum())

    tau, alpha = 0.5, 0.9
    expected = []
    for i in range(2):
        lp = log_softmax(q_obs[i].numpy(), tau)[action[i]]
        bonus = alpha * np.clip(tau * lp, -1.0, 0.0)
        lpn = log_softmax(q_next[i].numpy(), tau)
        soft_v = float((np.exp(lpn) * (q_next[i].numpy() - tau * lpn)).sum())
        expected.append(reward[i].item() + bonus + discount[i].item() * soft_v)
    # Row 0: log pi(1) = -2.2395 at tau 0.5, so tau * log pi = -1.12 is clipped to -1.
    assert 0.5 * log_softmax(q_obs[0].numpy(), 0.5)[1] < -1.0
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-5)
    # Row 1 has no future (discount 0): reward plus the clipped log-policy term only.
    assert got[1].item() == pytest.approx(-1.0 + 0.9 * 0.5 * np.log(1 / 3), rel=1e-5)


def test_munchausen_soft_value_tends_to_the_max_as_tau_shrinks() -> None:
    agent = _agent(munchausen_alpha=0.5, munchausen_tau=1e-4)
    q = torch.tensor([[2.0, 1.0, 0.0]])
    got = agent._munchausen_target(q, torch.tensor([0]), torch.tensor([0.0]), torch.tensor([1.0]), q)
    assert got.item() == pytest.approx(2.0, abs=1e-3)  # greedy action: log pi = 0, no penalty


def test_munchausen_update_runs_and_bad_values_are_refused() -> None:
    agent = _agent(munchausen_alpha=0.9)
    batch = _state_batch()
    out = agent.update(batch)
    assert np.isfinite(out["loss"])
    for field, value in (("munchausen_alpha", 1.0), ("munchausen_tau", 0.0)):
        with pytest.raises(ValueError, match=f"dqn.{field}"):
            DQNConfig(**{field: value}).validate()


def test_auxiliary_localization_loss_learns_its_labels_and_is_refused_without_images() -> None:
    space = gym.spaces.Box(0, 255, shape=(24, 24, 3), dtype=np.uint8)
    cfg = DQNConfig(batch_size=8, buffer_size=10, hidden=16, channels=(4, 8, 8), aux_weight=1.0)
    agent = DQN(space, gym.spaces.Discrete(3), cfg, 100, torch.device("cpu"), 0)
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, (8, 24, 24, 3), dtype=np.uint8)
    batch = Batch(
        obs=obs,
        action=rng.integers(3, size=8),
        reward=np.zeros(8, np.float32),
        discount=np.zeros(8, np.float32),
        next_obs=obs,
        aux=rng.uniform(-0.5, 0.5, (8, 4)).astype(np.float32),
    )
    first = agent.update(batch)["aux_mse"]
    for _ in range(150):
        last = agent.update(batch)["aux_mse"]
    assert last < 0.2 * first, (first, last)
    assert agent.act(obs[:1], eval_mode=True).shape == (1,), "acting needs no labels"
    with pytest.raises(ValueError, match="needs batches with labels"):
        agent.update(dataclasses.replace(batch, aux=None))
    with pytest.raises(ValueError, match="for image observations"):
        _agent(aux_weight=1.0)
    with pytest.raises(ValueError, match=r"dqn\.aux_weight"):
        DQNConfig(aux_weight=-1.0).validate()


def _flat(net: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in net.parameters()])


def test_averaged_weights_are_the_running_mean_then_an_exponential_average(
    check_running_mean_then_average,
) -> None:
    batch = _state_batch()
    agent = _agent(ema_tau=0.25)  # 1 / n until n = 4, then weight 0.25
    onlines, emas = [], []
    for _ in range(6):
        agent.update(batch)
        onlines.append(_flat(agent.q))
        emas.append(_flat(agent.q_ema))
    check_running_mean_then_average(onlines, emas, 0.25)
    # The greedy policy acts with the average; exploration with the online net. Make the
    # average prefer an action the online net never picks first, so the two cannot agree.
    obs = np.random.default_rng(0).normal(size=(64, 2)).astype(np.float32)
    with torch.no_grad():
        from_online = agent.q(torch.as_tensor(obs)).argmax(dim=1).numpy()
        other = int(np.bincount(from_online, minlength=3).argmin())
        agent.q_ema.advantage[2].bias[other] += 100.0
    np.testing.assert_array_equal(agent.act(obs, eval_mode=True), np.full(64, other))
    assert not np.all(from_online == other)
    agent.cfg = dataclasses.replace(agent.cfg, eps_end=0.0)
    agent.step = 100  # epsilon 0: every training action is the online net's greedy one
    np.testing.assert_array_equal(agent.act(obs), from_online)


def test_averaged_weights_leave_training_unchanged_and_round_trip_in_checkpoints() -> None:
    batch = _state_batch()
    plain, averaged = _agent(ema_tau=0.0), _agent(ema_tau=0.01)
    obs = np.random.default_rng(1).normal(size=(16, 2)).astype(np.float32)
    for step in range(5):
        plain.step = averaged.step = step * 30
        assert plain.update(batch) == averaged.update(batch)
        np.testing.assert_array_equal(plain.act(obs), averaged.act(obs))
    torch.testing.assert_close(_flat(plain.q), _flat(averaged.q), rtol=0, atol=0)
    assert "q_ema" not in plain.state_dict()
    restored = _agent(ema_tau=0.01)
    restored.load_state_dict(averaged.state_dict())
    torch.testing.assert_close(_flat(restored.q_ema), _flat(averaged.q_ema), rtol=0, atol=0)
    np.testing.assert_array_equal(restored.act(obs, eval_mode=True), averaged.act(obs, eval_mode=True))
    with pytest.raises(ValueError, match="q_ema"):
        _agent(ema_tau=0.01).load_state_dict(plain.state_dict())
    for value in (-0.1, 1.0):
        with pytest.raises(ValueError, match=r"dqn\.ema_tau"):
            DQNConfig(ema_tau=value).validate()


def _image_agent(**overrides) -> DQN:
    space = gym.spaces.Box(0, 255, shape=(24, 24, 3), dtype=np.uint8)
    cfg = DQNConfig(batch_size=8, buffer_size=10, hidden=16, channels=(4, 8, 8), aux_weight=1.0, **overrides)
    return DQN(space, gym.spaces.Discrete(3), cfg, 100, torch.device("cpu"), 0)


def test_pretraining_fits_the_labels_and_starts_every_net_from_the_fit() -> None:
    agent = _image_agent(ema_tau=0.01, learning_rate=2e-3)
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (16, 24, 24, 3), dtype=np.uint8)
    labels = rng.uniform(-0.5, 0.5, (16, 4)).astype(np.float32)
    before = float(((agent.localize(frames) - labels) ** 2).mean())
    seen: list[float] = []
    out = agent.pretrain(frames, labels, 300, lambda i, mse: seen.append(mse))
    after = float(((agent.localize(frames) - labels) ** 2).mean())
    assert len(seen) == 300 and after < 0.2 * before, (before, after)
    assert out["mse"] == pytest.approx(np.mean(seen[-100:]))
    assert torch.equal(_flat(agent.q), _flat(agent.q_target))
    assert torch.equal(_flat(agent.q), _flat(agent.q_ema))
    assert agent.updates == 0, "pretraining is not an RL update"
    with pytest.raises(ValueError, match="one label row of width 4"):
        agent.pretrain(frames, labels[:, :3], 1)
    with pytest.raises(ValueError, match="pretraining fits the auxiliary head"):
        DQN(
            gym.spaces.Box(0, 255, shape=(24, 24, 3), dtype=np.uint8),
            gym.spaces.Discrete(3),
            DQNConfig(batch_size=8, buffer_size=10, channels=(4, 8, 8)),
            100,
            torch.device("cpu"),
            0,
        ).pretrain(frames, labels, 1)
