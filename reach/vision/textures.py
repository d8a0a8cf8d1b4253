"""Procedural textures, drawn with NumPy into a texture's ``(H, W, 3)`` uint8 pixels."""

from __future__ import annotations

import cv2
import numpy as np

from reach.vision.photos import HELD_OUT_PHOTOS, TRAINING_PHOTOS, VALIDATION_PHOTOS, photo_texture

TEXTURE_KINDS: tuple[str, ...] = (
    "solid",
    "checker",
    "gradient",
    "noise",
    "stripes",
    "wood",
    "photo",
    "marble",
    "plaid",
    "dots",
    "tiles",
    "photo-held-out",
    "waves",
    "cells",
    "speckle",
    "photo-validation",
)
HELD_OUT_KINDS: tuple[str, ...] = ("marble", "plaid", "dots", "tiles", "photo-held-out")
"""The kinds only the unseen evaluation rooms draw (:mod:`reach.vision.unseen`): no
training preset may use them."""
VALIDATION_KINDS: tuple[str, ...] = ("waves", "cells", "speckle", "photo-validation")
"""The kinds only the validation rooms draw (:mod:`reach.vision.validation`)."""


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
            noise), ``stripes``, ``wood`` (ring grain; only the realistic preset uses it),
            ``photo`` (a recoloured crop of a training photograph,
            :func:`reach.vision.photos.photo_texture`), or one of :data:`HELD_OUT_KINDS`:
            ``marble`` (veins), ``plaid``, ``dots``, ``tiles`` (with grout) and
            ``photo-held-out`` (the held-out photographs); or one of
            :data:`VALIDATION_KINDS`: ``waves`` (two crossed sines), ``cells`` (Voronoi
            cells of random shades), ``speckle`` and ``photo-validation``.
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
    if kind in ("photo", "photo-held-out", "photo-validation"):
        names = {"photo": TRAINING_PHOTOS, "photo-held-out": HELD_OUT_PHOTOS}.get(kind, VALIDATION_PHOTOS)
        return (photo_texture(names, size, (c1, c2), scale, rng).clip(0, 1) * 255).round().astype(np.uint8)
    mixes = {**_TRAINING_MIXES, **_HELD_OUT_MIXES, **_VALIDATION_MIXES}
    if kind not in mixes:
        raise ValueError(f"texture kind: unknown {kind!r}; valid: {', '.join(TEXTURE_KINDS)}")
    period = max(2.0, scale * w)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    mix = mixes[kind](xx, yy, period, rng)
    img = c1[None, None] * (1 - mix[..., None]) + c2[None, None] * mix[..., None]
    return (img.clip(0, 1) * 255).round().astype(np.uint8)


# Each kind's mix of the two colours (0: color1, 1: color2) over the pixel grid ``xx, yy``
# for a pattern ``period`` in pixels; the random kinds draw from ``rng`` in a fixed order.
Grid = np.ndarray


def _solid(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    return np.zeros(xx.shape, np.float32)


def _checker(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    return ((np.floor(xx / period) + np.floor(yy / period)) % 2).astype(np.float32)


def _gradient(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    angle = rng.uniform(0, 2 * np.pi)
    t = xx * np.cos(angle) + yy * np.sin(angle)
    return (t - t.min()) / max(1e-6, float(t.max() - t.min()))


def _noise(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    h, w = xx.shape
    coarse = rng.random((max(2, int(h / period) + 2), max(2, int(w / period) + 2))).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def _stripes(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    angle = rng.uniform(0, np.pi)
    t = xx * np.cos(angle) + yy * np.sin(angle)
    return (np.floor(t / period) % 2).astype(np.float32)


def _wood(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    h, w = xx.shape
    cx, cy = rng.uniform(-0.5, 0.5) * w, rng.uniform(-3.0, -2.0) * h
    rings = np.sqrt((xx - cx) ** 2 + ((yy - cy) * 0.25) ** 2) / period
    grain = cv2.resize(rng.random((8, 64)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    return (0.5 + 0.5 * np.sin(2 * np.pi * (rings + 0.6 * grain))) ** 2


def _marble(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    h, w = xx.shape
    angle = rng.uniform(0, np.pi)
    t = (xx * np.cos(angle) + yy * np.sin(angle)) / period
    turbulence = cv2.resize(rng.random((6, 6)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    return (0.5 + 0.5 * np.sin(2 * np.pi * (t + 2.5 * turbulence))) ** 3


def _plaid(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    bands = [(np.floor(v / period) % 2).astype(np.float32) for v in (xx, yy)]
    thin = [((v % period) < max(1.0, period / 6)).astype(np.float32) for v in (xx, yy)]
    return np.clip(0.35 * (bands[0] + bands[1]) + 0.6 * np.maximum(thin[0], thin[1]), 0, 1)


def _dots(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    cx, cy = (xx % period) - period / 2, (yy % period) - period / 2
    return (np.hypot(cx, cy) < period * rng.uniform(0.2, 0.4)).astype(np.float32)


def _tiles(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    h, w = xx.shape
    shade = rng.uniform(0.0, 0.35, size=(int(h / period) + 2, int(w / period) + 2)).astype(np.float32)
    mix = shade[(yy // period).astype(int), (xx // period).astype(int)]
    grout = ((xx % period) < 1.0) | ((yy % period) < 1.0)
    return np.where(grout, 1.0, mix).astype(np.float32)


def _waves(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    a1, a2 = rng.uniform(0, np.pi, size=2)
    t1 = xx * np.cos(a1) + yy * np.sin(a1)
    t2 = xx * np.cos(a2) + yy * np.sin(a2)
    return 0.5 + 0.25 * (np.sin(2 * np.pi * t1 / period) + np.sin(2 * np.pi * t2 / (1.7 * period)))


def _cells(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    h, w = xx.shape
    n = max(2, int((h * w) / period**2))
    seeds = rng.uniform(0, 1, size=(n, 2)).astype(np.float32) * np.array([w, h], np.float32)
    shade = rng.uniform(0.0, 1.0, size=n).astype(np.float32)
    d = (xx[..., None] - seeds[:, 0]) ** 2 + (yy[..., None] - seeds[:, 1]) ** 2
    return shade[np.argmin(d, axis=-1)]


def _speckle(xx: Grid, yy: Grid, period: float, rng: np.random.Generator) -> Grid:
    specks = rng.random(xx.shape) < 0.08
    mix = cv2.GaussianBlur(specks.astype(np.float32), (0, 0), max(0.5, period / 16)).clip(0, 1)
    return mix / max(float(mix.max()), 1e-6)


_TRAINING_MIXES = {
    "solid": _solid,
    "checker": _checker,
    "gradient": _gradient,
    "noise": _noise,
    "stripes": _stripes,
    "wood": _wood,
}
_HELD_OUT_MIXES = {"marble": _marble, "plaid": _plaid, "dots": _dots, "tiles": _tiles}
_VALIDATION_MIXES = {"waves": _waves, "cells": _cells, "speckle": _speckle}
