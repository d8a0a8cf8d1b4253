"""Encoders: the soft-argmax keypoints against known maps, output sizes from the space."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from reach.agents.dqn import DQN, DQNConfig
from reach.agents.encoders import KeypointEncoder, SpatialSoftmax, make_encoder
from reach.agents.replay import Batch


def test_spatial_softmax_finds_a_sharp_peak() -> None:
    maps = torch.zeros(1, 2, 5, 9)
    maps[0, 0, 0, 8] = 50.0  # top row, last column: y = -1, x = +1
    maps[0, 1, 2, 4] = 50.0  # the centre: y = 0, x = 0
    got = SpatialSoftmax()(maps)
    assert got.shape == (1, 4)  # y of each channel, then x of each channel
    np.testing.assert_allclose(got[0].numpy(), [-1.0, 0.0, 1.0, 0.0], atol=1e-6)


def test_spatial_softmax_of_a_flat_map_is_the_centre() -> None:
    got = SpatialSoftmax()(torch.full((3, 4, 6, 6), 0.7))
    np.testing.assert_allclose(got.numpy(), np.zeros((3, 8)), atol=1e-6)


@pytest.mark.parametrize("size", [24, 64, 84])
def test_keypoint_encoder_size_follows_the_space(size: int) -> None:
    space = gym.spaces.Box(0, 255, shape=(size, size, 3), dtype=np.uint8)
    enc = make_encoder(space, (8, 12, 4), "keypoints")
    assert isinstance(enc, KeypointEncoder) and enc.out_dim == 24
    out = enc(torch.as_tensor(space.sample()[None]))
    assert out.shape == (1, 24) and bool(((out >= -1) & (out <= 1)).all())


def test_bad_encoder_names_and_sizes_are_refused() -> None:
    space = gym.spaces.Box(0, 255, shape=(64, 64, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="one of conv, keypoints"):
        make_encoder(space, (16, 32, 32), "resnet")
    with pytest.raises(ValueError, match="too small for the keypoint encoder"):
        KeypointEncoder((8, 8, 3))
    with pytest.raises(ValueError, match=r"dqn\.encoder"):
        DQN(space, gym.spaces.Discrete(3), DQNConfig(encoder="resnet"), 10, torch.device("cpu"), 0)
    with pytest.raises(ValueError, match=r"dqn\.feature_dim"):
        DQNConfig(feature_dim=-1).validate()


def test_dqn_with_keypoints_and_trunk_updates() -> None:
    space = gym.spaces.Box(0, 255, shape=(36, 36, 3), dtype=np.uint8)
    cfg = DQNConfig(batch_size=4, buffer_size=8, hidden=8, encoder="keypoints", feature_dim=6)
    agent = DQN(space, gym.spaces.Discrete(3), cfg, 100, torch.device("cpu"), 0)
    rng = np.random.default_rng(0)
    batch = Batch(
        obs=rng.integers(0, 256, (4, 36, 36, 3), dtype=np.uint8),
        action=np.array([0, 1, 2, 0]),
        reward=np.ones(4, dtype=np.float32),
        next_obs=rng.integers(0, 256, (4, 36, 36, 3), dtype=np.uint8),
        discount=np.full(4, 0.9, dtype=np.float32),
    )
    before = [p.detach().clone() for p in agent.q.encoder.parameters()]
    stats = agent.update(batch)
    assert np.isfinite(stats["loss"])
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.q.encoder.parameters(), strict=True))


def test_linear_schedule_moves_from_start_to_end_and_stays_there() -> None:
    from reach.agents.encoders import linear_schedule

    assert linear_schedule(1.0, 0.1, 0.0) == 1.0
    assert linear_schedule(1.0, 0.1, 0.5) == pytest.approx(0.55)
    assert linear_schedule(1.0, 0.1, 1.0) == pytest.approx(0.1)
    assert linear_schedule(1.0, 0.1, 3.0) == pytest.approx(0.1)
