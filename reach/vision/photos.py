"""Textures cut from photographs: the sample images that scikit-image ships inside its
wheel (nothing is downloaded), cropped, turned and recoloured per episode.

Disjoint sets: :data:`TRAINING_PHOTOS` for the randomised training rooms (texture kind
``photo``) and :data:`HELD_OUT_PHOTOS`, used only by the unseen evaluation rooms (kind
``photo-held-out``), so that no test-room texture was ever seen in training; a third,
:data:`VALIDATION_PHOTOS`, only for the validation rooms (kind ``photo-validation``).
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import cv2
import numpy as np

TRAINING_PHOTOS: tuple[str, ...] = (
    "astronaut.png",
    "brick.png",
    "camera.png",
    "chelsea.png",
    "coffee.png",
    "coins.png",
    "grass.png",
    "gravel.png",
    "hubble_deep_field.jpg",
    "ihc.png",
    "moon.png",
    "page.png",
    "rocket.jpg",
    "text.png",
)
HELD_OUT_PHOTOS: tuple[str, ...] = (
    "motorcycle_left.png",
    "retina.jpg",
    "cell.png",
    "clock_motion.png",
    "color.png",
)

VALIDATION_PHOTOS: tuple[str, ...] = (
    "horse.png",
    "microaneurysms.png",
    "phantom.png",
    "logo.png",
    "chessboard_RGB.png",
)
"""Photographs only the validation rooms use (kind ``photo-validation``)."""


def photo_folder() -> Path:
    """scikit-image's bundled data folder, found without importing the package."""
    spec = importlib.util.find_spec("skimage")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            "photo textures need scikit-image (its wheel carries the sample photographs): "
            "pip install scikit-image"
        )
    return Path(next(iter(spec.submodule_search_locations))) / "data"


@functools.cache
def load_photo(name: str) -> np.ndarray:
    """One bundled photograph as float32 RGB in [0, 1] (grey ones repeated on 3 channels)."""
    from PIL import Image

    path = photo_folder() / name
    if not path.is_file():
        raise FileNotFoundError(f"photo texture {name!r} is not in {path.parent}")
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def photo_texture(
    names: tuple[str, ...],
    size: tuple[int, int],
    colors: tuple[np.ndarray, np.ndarray],
    scale: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """A ``size`` crop of one of ``names`` as float RGB in [0, 1]: a square whose side is
    ``2 * scale`` of the photo's shorter side (10% to all of it), at a random place, turned
    by a multiple of 90 degrees and maybe mirrored, then recoloured by ``colors`` (dark,
    light): its brightness mapped from the dark one to the light one, or, in a third of the
    draws, its own colours tinted by ``0.5 + dark``."""
    dark, bright = (np.asarray(c, dtype=np.float32) for c in colors)
    photo = load_photo(names[int(rng.integers(len(names)))])
    short = min(photo.shape[:2])
    side = int(np.clip(2 * scale, 0.1, 1.0) * short)
    y = int(rng.integers(photo.shape[0] - side + 1))
    x = int(rng.integers(photo.shape[1] - side + 1))
    crop = np.rot90(photo[y : y + side, x : x + side], int(rng.integers(4)))
    if rng.random() < 0.5:
        crop = crop[:, ::-1]
    crop = cv2.resize(np.ascontiguousarray(crop), (size[1], size[0]), interpolation=cv2.INTER_AREA)
    if rng.random() < 1 / 3:
        return np.clip(crop * (0.5 + dark), 0.0, 1.0)
    light = crop @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    return dark[None, None] * (1 - light[..., None]) + bright[None, None] * light[..., None]
