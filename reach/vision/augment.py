"""Train-time augmentation on torch batches of uint8 images ``(B, C, H, W)``.

Images stay uint8 (the network divides by 255): the random shift is pure indexing, and
colour jitter rounds back to uint8.
"""

from __future__ import annotations

import torch


def _shift_index(
    b: int, h: int, w: int, pad: int, generator: torch.Generator | None, device: torch.device
) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat pixel indices ``(B * H * W,)`` into a ``(B * H * W)``-row table for one random shift
    per image in ``[-pad, pad]`` (rows and columns clamped: edge replication), and the
    shifts ``(B, 2)`` (rows, columns) drawn."""
    shifts = torch.randint(0, 2 * pad + 1, (b, 2), generator=generator, device="cpu").to(device) - pad
    rows = (torch.arange(h, device=device)[None, :] + shifts[:, :1]).clamp_(0, h - 1)
    cols = (torch.arange(w, device=device)[None, :] + shifts[:, 1:]).clamp_(0, w - 1)
    base = torch.arange(b, device=device)[:, None, None] * h
    return ((base + rows[:, :, None]) * w + cols[:, None, :]).reshape(-1), shifts


def _check(images: torch.Tensor, pad: int, layout: str) -> None:
    if images.ndim != 4:
        raise ValueError(f"expected ({layout}) images, got shape {tuple(images.shape)}")
    if pad < 0:
        raise ValueError(f"pad must be >= 0, got {pad}")


def random_shift(
    images: torch.Tensor, pad: int = 4, generator: torch.Generator | None = None
) -> torch.Tensor:
    """DrQ's random shift: pad each image by ``pad`` pixels (edge replicated) and crop it
    back to its size at a random offset, independently per image. ``(B, C, H, W)``.

    Exact and dtype-preserving: a gather of whole pixels (see :func:`random_shift_hwc`).
    """
    _check(images, pad, "B, C, H, W")
    if pad == 0:
        return images
    return random_shift_hwc(images.permute(0, 2, 3, 1), pad, generator).permute(0, 3, 1, 2).contiguous()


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
    """:func:`random_shift` for ``(B, H, W, C)`` batches (the agents' layout); ``pad`` 0 is a no-op.

    One ``index_select`` of whole pixels (C bytes each) on the batch seen as a
    ``(B * H * W, C)`` table: 4x faster than advanced indexing over channel-first views
    (measured on 64 x 64 x 3 batches of 64).
    """
    return random_shift_hwc_moved(images, pad, generator)[0]


def random_shift_hwc_moved(
    images: torch.Tensor, pad: int, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`random_shift_hwc`, and how far each image's content moved, ``(B, 2)`` as (x, y)
    pixels, for labels given in pixels (a point at ``p`` is at ``p + moved`` after it)."""
    _check(images, pad, "B, H, W, C")
    if pad == 0:
        return images, torch.zeros(len(images), 2)
    b, h, w, c = images.shape
    index, shifts = _shift_index(b, h, w, pad, generator, images.device)
    moved = -shifts.flip(1).float()  # output pixel r shows input pixel r + shift
    return images.reshape(b * h * w, c).index_select(0, index).reshape(b, h, w, c), moved
