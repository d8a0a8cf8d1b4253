"""Tier 1: camera effects, textures and augmentation as pure functions."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.vision.augment import color_jitter, random_shift
from reach.vision.effects import CameraEffects
from reach.vision.presets import REALISTIC
from reach.vision.textures import TEXTURE_KINDS, make_texture

NEUTRAL = {
    "brightness": 0.0,
    "contrast": 1.0,
    "gamma": 1.0,
    "hue_shift": 0.0,
    "saturation": 1.0,
    "vignetting": 0.0,
    "blur": 0.0,
    "gaussian_noise": 0.0,
    "shot_noise": 0.0,
    "jpeg_quality": 0.0,
}


def _image() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)


def test_neutral_effects_are_identity() -> None:
    fx = CameraEffects(NEUTRAL, np.random.default_rng(0))
    assert not fx.active
    img = _image()
    assert np.array_equal(fx(img), img)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("brightness", 0.9),
        ("contrast", 3.0),
        ("gamma", 0.2),
        ("gaussian_noise", 64.0),
        ("shot_noise", 1.0),
        ("jpeg_quality", 1.0),
        ("blur", 5.0),
        ("vignetting", 1.0),
        ("hue_shift", 180.0),
        ("saturation", 3.0),
    ],
)
def test_each_effect_keeps_uint8_range_and_shape(name: str, value: float) -> None:
    fx = CameraEffects({**NEUTRAL, name: value}, np.random.default_rng(0))
    img = _image()
    out = fx(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert not np.array_equal(out, img)


def test_noise_is_seeded_per_episode() -> None:
    params = {k: float(v.low[0]) for k, v in vars(REALISTIC.effects).items()}
    a = CameraEffects(params, np.random.default_rng(1))(_image())
    b = CameraEffects(params, np.random.default_rng(1))(_image())
    c = CameraEffects(params, np.random.default_rng(2))(_image())
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_brightness_hand_computed() -> None:
    img = np.full((2, 2, 3), 100, np.uint8)
    out = CameraEffects({**NEUTRAL, "brightness": 0.1}, np.random.default_rng(0))(img)
    assert (out == round(100 + 25.5)).all()


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_textures(kind: str) -> None:
    tex = make_texture(
        kind, (16, 20), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), 0.25, np.random.default_rng(0)
    )
    assert tex.shape == (16, 20, 3) and tex.dtype == np.uint8
    if kind == "solid":
        assert (tex == [255, 0, 0]).all()
    else:
        assert len(np.unique(tex.reshape(-1, 3), axis=0)) > 1
    with pytest.raises(ValueError, match="valid: solid"):
        make_texture("zigzag", (4, 4), np.zeros(3), np.ones(3), 0.5, np.random.default_rng(0))


def test_random_shift_is_a_crop_of_the_edge_padded_image() -> None:
    gen = torch.Generator().manual_seed(0)
    x = torch.randint(0, 256, (6, 3, 10, 12), dtype=torch.uint8, generator=gen)
    out = random_shift(x, pad=2, generator=torch.Generator().manual_seed(1))
    assert out.shape == x.shape and out.dtype == torch.uint8
    padded = np.pad(x.numpy(), ((0, 0), (0, 0), (2, 2), (2, 2)), mode="edge")
    for i in range(6):
        crops = [padded[i, :, dy : dy + 10, dx : dx + 12] for dy in range(5) for dx in range(5)]
        assert any(np.array_equal(out[i].numpy(), c) for c in crops)
    assert torch.equal(random_shift(x, pad=0), x)
    again = random_shift(x, pad=2, generator=torch.Generator().manual_seed(1))
    assert torch.equal(out, again)
    with pytest.raises(ValueError, match="B, C, H, W"):
        random_shift(x[0], pad=2)


def test_color_jitter() -> None:
    x = torch.randint(0, 256, (4, 3, 8, 8), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    assert torch.equal(color_jitter(x, 0, 0, 0), x)
    out = color_jitter(x, generator=torch.Generator().manual_seed(3))
    assert out.dtype == torch.uint8 and out.shape == x.shape and not torch.equal(out, x)
    with pytest.raises(ValueError, match="brightness"):
        color_jitter(x, brightness=2.0)
