"""DDPG's averaged greedy weights (``ema_tau``): the running mean then the exponential
average, acting, unchanged training, checkpoints; its two image encoders; its auxiliary
localization loss (``aux_weight``)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from reach.agents.ddpg import DDPG, DDPGConfig
from reach.agents.replay import Batch


def _agent(**overrides) -> DDPG:
    obs_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    cfg = DDPGConfig(batch_size=4, buffer_size=10, hidden=8, feature_dim=4, learning_starts=0, **overrides)
    return DDPG(obs_space, action_space, cfg, 100, torch.device("cpu"), 0)


def _batch() -> Batch:
    rng = np.random.default_rng(0)
    return Batch(
        obs=rng.normal(size=(4, 3)).astype(np.float32),
        action=rng.uniform(-1, 1, size=(4, 2)).astype(np.float32),
        reward=np.array([1.0, 0.0, -0.5, 0.2], np.float32),
        discount=np.array([0.9, 0.0, 0.9, 0.9], np.float32),
        next_obs=rng.normal(size=(4, 3)).astype(np.float32),
    )


def _flat(*nets: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for net in nets for p in net.parameters()])


def test_averaged_policy_is_the_running_mean_then_an_exponential_average(
    check_running_mean_then_average,
) -> None:
    agent = _agent(ema_tau=0.25)  # 1 / n until n = 4, then weight 0.25
    batch = _batch()
    onlines, emas = [], []
    for _ in range(6):
        agent.update(batch)
        onlines.append(_flat(agent.encoder, agent.actor))
        emas.append(_flat(agent.policy_ema["encoder"], agent.policy_ema["actor"]))
    check_running_mean_then_average(onlines, emas, 0.25)
    # The greedy policy acts with the average, exploration with the online actor: push the
    # average's output to one corner, which the online actor's mean does not reach.
    obs = np.random.default_rng(1).normal(size=(8, 3)).astype(np.float32)
    with torch.no_grad():
        agent.policy_ema["actor"].policy[4].bias += 100.0
        online_mu = agent.actor(agent.encoder(torch.as_tensor(obs))).numpy()
    np.testing.assert_allclose(agent.act(obs, eval_mode=True), np.ones((8, 2)), atol=1e-6)
    assert np.all(online_mu < 0.999)
    agent.cfg = dataclasses.replace(agent.cfg, std_start=0.0, std_end=0.0)
    np.testing.assert_allclose(agent.act(obs), online_mu, atol=1e-6)  # no noise: the online mean


def test_averaged_policy_leaves_training_unchanged_and_round_trips_in_checkpoints() -> None:
    plain, averaged = _agent(), _agent(ema_tau=0.01)
    batch = _batch()
    obs = np.random.default_rng(2).normal(size=(5, 3)).astype(np.float32)
    for step in range(4):
        plain.step = averaged.step = step * 10
        assert plain.update(batch) == averaged.update(batch)
        np.testing.assert_array_equal(plain.act(obs), averaged.act(obs))
    torch.testing.assert_close(
        _flat(plain.critic, plain.actor), _flat(averaged.critic, averaged.actor), rtol=0, atol=0
    )
    assert "policy_ema" not in plain.state_dict()
    restored = _agent(ema_tau=0.01)
    restored.load_state_dict(averaged.state_dict())
    np.testing.assert_array_equal(restored.act(obs, eval_mode=True), averaged.act(obs, eval_mode=True))
    assert not np.array_equal(averaged.act(obs, eval_mode=True), plain.act(obs, eval_mode=True))
    with pytest.raises(ValueError, match="policy_ema"):
        _agent(ema_tau=0.01).load_state_dict(plain.state_dict())
    for value in (-0.1, 1.0):
        with pytest.raises(ValueError, match=r"ddpg\.ema_tau"):
            DDPGConfig(ema_tau=value).validate()


def _image_batch(obs: np.ndarray, rng: np.random.Generator, aux: np.ndarray | None = None) -> Batch:
    """A batch of 8 transitions on ``obs`` (random actions and rewards, reversed next frames)."""
    return Batch(
        obs=obs,
        action=rng.uniform(-1, 1, size=(8, 2)).astype(np.float32),
        reward=rng.normal(size=8).astype(np.float32),
        discount=np.full(8, 0.9, np.float32),
        next_obs=obs[::-1].copy(),
        aux=aux,
    )


@pytest.mark.parametrize("encoder", ["conv", "keypoints"])
def test_image_encoders_act_update_and_round_trip(encoder: str) -> None:
    """``ddpg.encoder`` picks the image encoder: both act in the action box, learn (the
    critic's loss falls on a fixed batch) and give the same actions after a state round trip."""
    obs_space = gym.spaces.Box(0, 255, shape=(40, 40, 6), dtype=np.uint8)
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    sizes = {"batch_size": 8, "buffer_size": 16, "hidden": 16, "feature_dim": 8, "learning_starts": 0}
    cfg = DDPGConfig(**sizes, encoder=encoder)
    agent = DDPG(obs_space, action_space, cfg, 100, torch.device("cpu"), 0)
    expected = {"conv": "ConvEncoder", "keypoints": "KeypointEncoder"}[encoder]
    assert type(agent.encoder).__name__ == expected
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, size=(8, 40, 40, 6), dtype=np.uint8)
    batch = _image_batch(obs, rng)
    losses = [agent.update(batch)["critic_loss"] for _ in range(30)]
    assert losses[-1] < losses[0]
    actions = agent.act(obs, eval_mode=True)
    assert actions.shape == (8, 2) and np.all(np.abs(actions) <= 1.0)
    copy = DDPG(obs_space, action_space, cfg, 100, torch.device("cpu"), 1)
    copy.load_state_dict(agent.state_dict())
    assert np.array_equal(copy.act(obs, eval_mode=True), actions)
    with pytest.raises(ValueError, match=r"ddpg\.encoder: one of conv, keypoints"):
        DDPGConfig(encoder="resnet").validate()


def _image_agent(seed: int = 0, **overrides) -> DDPG:
    obs_space = gym.spaces.Box(0, 255, shape=(40, 40, 3), dtype=np.uint8)
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    sizes = {"batch_size": 8, "buffer_size": 16, "hidden": 16, "feature_dim": 8, "learning_starts": 0}
    return DDPG(obs_space, action_space, DDPGConfig(**sizes, **overrides), 100, torch.device("cpu"), seed)


def test_auxiliary_loss_trains_the_encoder_on_labels_and_round_trips() -> None:
    """``aux_weight``: a head on the encoder regresses the labels (its error falls on a fixed
    batch), the other networks start as without it, and the head is in the checkpoint."""
    plain, agent = _image_agent(learning_rate=1e-3), _image_agent(learning_rate=1e-3, aux_weight=1.0)
    assert agent.aux_dim == 4 and plain.aux_dim == 0 and plain.aux is None
    nets = ("encoder", "actor", "critic")
    assert torch.equal(_flat(*(getattr(plain, n) for n in nets)), _flat(*(getattr(agent, n) for n in nets)))
    rng = np.random.default_rng(0)
    # Plain-coloured frames (unchanged by the random shift) whose labels are their colours.
    colours = rng.integers(0, 256, size=(8, 3))
    obs = np.broadcast_to(colours[:, None, None, :], (8, 40, 40, 3)).astype(np.uint8)
    labels = colours / 255 - 0.5
    batch = _image_batch(obs, rng, aux=np.concatenate([labels, labels[:, :1]], axis=1).astype(np.float32))
    errors = [agent.update(batch)["aux_mse"] for _ in range(150)]
    assert errors[-1] < 0.5 * errors[0], (errors[0], errors[-1])
    assert "aux_mse" not in plain.update(batch)
    copy = _image_agent(seed=1, learning_rate=1e-3, aux_weight=1.0)
    copy.load_state_dict(agent.state_dict())
    with torch.no_grad():
        x = torch.as_tensor(obs)
        assert torch.equal(copy.aux(copy.encoder(x)), agent.aux(agent.encoder(x)))
    with pytest.raises(ValueError, match="holds no auxiliary head"):
        copy.load_state_dict(plain.state_dict())
    with pytest.raises(ValueError, match="needs batches with labels"):
        agent.update(dataclasses.replace(batch, aux=None))


def test_auxiliary_loss_is_refused_on_vectors_and_below_zero() -> None:
    with pytest.raises(ValueError, match=r"ddpg\.aux_weight: .*image observations"):
        _agent(aux_weight=1.0)
    with pytest.raises(ValueError, match=r"ddpg\.aux_weight: must be >= 0"):
        DDPGConfig(aux_weight=-1.0).validate()
