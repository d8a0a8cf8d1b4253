"""Procedural textures, drawn with NumPy into a texture's ``(H, W, 3)`` uint8 pixels."""

from __future__ import annotations

import cv2
import numpy as np

TEXTURE_KINDS: tuple[str, ...] = ("solid", "checker", "gradient", "noise", "stripes", "wood")


def make_texture(
    kind: str,
    size: tuple[int, int],
    color1: np.ndarray,
    color2: np.ndarray,
    scale: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """One texture image.

    Args:
        kind: ``solid`` (``color1``), ``checker``, ``gradient``, ``noise`` (smoothed value
            noise), ``stripes`` or ``wood`` (ring grain; only the realistic preset uses it).
        size: ``(height, width)`` of the texture in pixels.
        color1: first colour, RGB in [0, 1].
        color2: second colour, RGB in [0, 1].
        scale: pattern period as a fraction of the texture width (checker square, stripe
            period, noise blob size).
        rng: generator for the random kinds.
    """
    h, w = size
    c1 = np.asarray(color1, dtype=np.float32)
    c2 = np.asarray(color2, dtype=np.float32)
    period = max(2.0, scale * w)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    if kind == "solid":
        mix = np.zeros((h, w), np.float32)
    elif kind == "checker":
        mix = ((np.floor(xx / period) + np.floor(yy / period)) % 2).astype(np.float32)
    elif kind == "gradient":
        angle = rng.uniform(0, 2 * np.pi)
        t = xx * np.cos(angle) + yy * np.sin(angle)
        mix = (t - t.min()) / max(1e-6, float(t.max() - t.min()))
    elif kind == "noise":
        coarse = rng.random((max(2, int(h / period) + 2), max(2, int(w / period) + 2))).astype(np.float32)
        mix = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 1)
    elif kind == "stripes":
        angle = rng.uniform(0, np.pi)
        t = xx * np.cos(angle) + yy * np.sin(angle)
        mix = (np.floor(t / period) % 2).astype(np.float32)
    elif kind == "wood":
        cx, cy = rng.uniform(-0.5, 0.5) * w, rng.uniform(-3.0, -2.0) * h
        rings = np.sqrt((xx - cx) ** 2 + ((yy - cy) * 0.25) ** 2) / period
        grain = cv2.resize(rng.random((8, 64)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
        mix = (0.5 + 0.5 * np.sin(2 * np.pi * (rings + 0.6 * grain))) ** 2
    else:
        raise ValueError(f"texture kind: unknown {kind!r}; valid: {', '.join(TEXTURE_KINDS)}")
    img = c1[None, None] * (1 - mix[..., None]) + c2[None, None] * mix[..., None]
    return (img.clip(0, 1) * 255).round().astype(np.uint8)
