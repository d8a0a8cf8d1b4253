"""Image-level camera effects: colour, vignetting, blur, sensor noise, JPEG (uint8 -> uint8)."""

from __future__ import annotations

import cv2
import numpy as np


def _vignette(h: int, w: int, strength: float) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - (w - 1) / 2) / (w / 2)) ** 2 + ((yy - (h - 1) / 2) / (h / 2)) ** 2
    return (1.0 - strength * np.clip(r2 / 2.0, 0, 1))[..., None]


class CameraEffects:
    """One episode's effect parameters, applied frame by frame.

    Args:
        params: the sampled values of :class:`reach.vision.appearance.EffectsSpec`.
        rng: generator of the per-frame noise (seeded per episode: same seed, same frames).
    """

    def __init__(self, params: dict[str, float], rng: np.random.Generator) -> None:
        self.p = dict(params)
        self.rng = rng
        self._vignette: np.ndarray | None = None

    @property
    def active(self) -> bool:
        """Whether any effect changes the image."""
        p = self.p
        neutral = {
            "brightness": 0,
            "contrast": 1,
            "gamma": 1,
            "hue_shift": 0,
            "saturation": 1,
            "vignetting": 0,
            "blur": 0,
            "gaussian_noise": 0,
            "shot_noise": 0,
            "jpeg_quality": 0,
        }
        return any(p[k] != v for k, v in neutral.items())

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Return the affected copy of an ``(H, W, 3)`` uint8 RGB image."""
        p = self.p
        img = image.astype(np.float32) / 255.0
        if p["hue_shift"] != 0 or p["saturation"] != 1:
            hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)  # float: H in [0, 360)
            hsv[..., 0] = (hsv[..., 0] + p["hue_shift"]) % 360.0
            hsv[..., 1] = np.clip(hsv[..., 1] * p["saturation"], 0, 1)
            img = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
        if p["contrast"] != 1:
            img = (img - 0.5) * p["contrast"] + 0.5
        if p["brightness"] != 0:
            img = img + p["brightness"]
        img = np.clip(img, 0, 1)
        if p["gamma"] != 1:
            img = img ** p["gamma"]
        if p["vignetting"] > 0:
            if self._vignette is None or self._vignette.shape[:2] != img.shape[:2]:
                self._vignette = _vignette(img.shape[0], img.shape[1], p["vignetting"])
            img = img * self._vignette
        if p["blur"] > 0:
            img = cv2.GaussianBlur(img, (0, 0), sigmaX=p["blur"])
        if p["shot_noise"] > 0:
            # Photon noise: variance proportional to intensity (Gaussian approximation of
            # Poisson); strength 1 gives a std of 0.14 of full scale on white.
            sigma = np.sqrt(np.maximum(img, 0) * (0.02 * p["shot_noise"]))
            img = img + sigma * self.rng.standard_normal(img.shape, dtype=np.float32)
        if p["gaussian_noise"] > 0:
            img = img + self.rng.normal(0.0, p["gaussian_noise"] / 255.0, img.shape).astype(np.float32)
        out = (np.clip(img, 0, 1) * 255.0).round().astype(np.uint8)
        q = round(p["jpeg_quality"])
        if q > 0:
            ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, q])
            if ok:
                out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
        return out
