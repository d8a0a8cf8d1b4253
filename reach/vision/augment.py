"""Train-time augmentation on torch batches of uint8 images ``(B, C, H, W)``.

Images stay uint8 (the network divides by 255): the random shift is pure indexing, and
colour jitter rounds back to uint8.
"""

from __future__ import annotations

import torch


def random_shift(
    images: torch.Tensor, pad: int = 4, generator: torch.Generator | None = None
) -> torch.Tensor:
    """DrQ's random shift: pad each image by ``pad`` pixels (edge replicated) and crop it
    back to its size at a random offset, independently per image.

    Implemented as clamped gather indices, so it is exact, keeps the dtype and costs one
    indexing op on the batch.
    """
    if images.ndim != 4:
        raise ValueError(f"expected (B, C, H, W) images, got shape {tuple(images.shape)}")
    if pad < 0:
        raise ValueError(f"pad must be >= 0, got {pad}")
    if pad == 0:
        return images
    b, _, h, w = images.shape
    device = images.device
    shifts = torch.randint(0, 2 * pad + 1, (b, 2), generator=generator, device="cpu").to(device) - pad
    rows = (torch.arange(h, device=device)[None, :] + shifts[:, :1]).clamp_(0, h - 1)
    cols = (torch.arange(w, device=device)[None, :] + shifts[:, 1:]).clamp_(0, w - 1)
    batch = torch.arange(b, device=device)[:, None, None]
    # Advanced indices on dims 0, 2, 3 give (B, H, W, C); move channels back.
    return images[batch, :, rows[:, :, None], cols[:, None, :]].permute(0, 3, 1, 2).contiguous()


def color_jitter(
    images: torch.Tensor,
    brightness: float = 0.2,
    contrast: float = 0.2,
    saturation: float = 0.2,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Per-image random brightness, contrast and saturation factors in ``[1 - s, 1 + s]``.

    RGB uint8 ``(B, 3, H, W)`` in and out; a strength of 0 leaves that property unchanged.
    """
    if images.ndim != 4 or images.shape[1] != 3:
        raise ValueError(f"expected (B, 3, H, W) RGB images, got shape {tuple(images.shape)}")
    for name, s in (("brightness", brightness), ("contrast", contrast), ("saturation", saturation)):
        if not 0 <= s <= 1:
            raise ValueError(f"{name} strength must be in [0, 1], got {s}")
    b = images.shape[0]

    def factor(strength: float) -> torch.Tensor:
        u = torch.rand((b, 1, 1, 1), generator=generator)
        return (1 + strength * (2 * u - 1)).to(images.device)

    x = images.float()
    fb, fc, fs = factor(brightness), factor(contrast), factor(saturation)
    x = x * fb
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * fc + mean
    grey = 0.299 * x[:, 0:1] + 0.587 * x[:, 1:2] + 0.114 * x[:, 2:3]
    x = (x - grey) * fs + grey
    return x.round_().clamp_(0, 255).to(torch.uint8)


def random_shift_hwc(
    images: torch.Tensor, pad: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """:func:`random_shift` for ``(B, H, W, C)`` batches (the agents' layout); ``pad`` 0 is a no-op."""
    if pad == 0:
        return images
    return random_shift(images.permute(0, 3, 1, 2), pad, generator).permute(0, 2, 3, 1)
