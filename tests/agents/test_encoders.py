"""Encoders: the soft-argmax keypoints against known maps, output sizes from the space."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from reach.agents.dqn import DQN, DQNConfig
from reach.agents.encoders import KeypointEncoder, SpatialSoftmax, make_encoder, standardize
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


def test_dqn_with_keypoints_updates_its_encoder() -> None:
    space = gym.spaces.Box(0, 255, shape=(36, 36, 3), dtype=np.uint8)
    cfg = DQNConfig(batch_size=4, buffer_size=8, hidden=8, encoder="keypoints")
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


def test_standardize_takes_out_each_channels_level_and_spread() -> None:
    rng = torch.Generator().manual_seed(0)
    x = torch.rand(2, 3, 16, 16, generator=rng)
    y = standardize(x)
    assert torch.allclose(y.mean(dim=(2, 3)), torch.zeros(2, 3), atol=1e-5)
    assert torch.allclose(y.std(dim=(2, 3)), torch.ones(2, 3), atol=1e-4)
    scale = torch.tensor([0.3, 0.6, 0.9]).view(1, 3, 1, 1)  # dimmer, tinted, lifted
    assert torch.allclose(standardize(x * scale + 0.05), y, atol=1e-4)
    flat = torch.full((1, 3, 8, 8), 0.4)
    out = standardize(flat)  # flat and about zero (the mean's rounding), not blown up into noise
    assert torch.equal(out, out.flatten()[0].expand_as(out)) and out.abs().max() < 1e-4


@pytest.mark.parametrize("encoder", ["keypoints", "conv"])
def test_input_norm_makes_the_encoder_blind_to_a_global_lighting_change(encoder: str) -> None:
    space = gym.spaces.Box(0, 255, shape=(40, 40, 3), dtype=np.uint8)
    torch.manual_seed(0)
    plain, normed = (
        make_encoder(space, image_encoder=encoder),
        make_encoder(space, image_encoder=encoder, input_norm=True),
    )
    normed.load_state_dict(plain.state_dict())  # the same weights: input_norm adds none
    obs = torch.from_numpy(np.random.default_rng(0).integers(0, 128, (2, 40, 40, 3), dtype=np.uint8))
    brighter = obs * 2  # exact in uint8: every value below 128
    with torch.no_grad():
        blind = (normed(brighter) - normed(obs)).abs().max()
        seeing = (plain(brighter) - plain(obs)).abs().max()
    assert blind < 1e-5 < 1e-3 < seeing, (blind, seeing)
    vectors = gym.spaces.Box(-1, 1, shape=(6,), dtype=np.float32)
    with pytest.raises(ValueError, match=r"dqn\.input_norm"):
        DQN(vectors, gym.spaces.Discrete(3), DQNConfig(input_norm=True), 10, torch.device("cpu"), 0)


def test_linear_schedule_moves_from_start_to_end_and_stays_there() -> None:
    from reach.agents.runtime import linear_schedule

    assert linear_schedule(1.0, 0.1, 0.0) == 1.0
    assert linear_schedule(1.0, 0.1, 0.5) == pytest.approx(0.55)
    assert linear_schedule(1.0, 0.1, 1.0) == pytest.approx(0.1)
    assert linear_schedule(1.0, 0.1, 3.0) == pytest.approx(0.1)
