"""The solvability rule: a room in which a person could point to the target and the arm.

A room breaks the rule, and is drawn again, when any of these holds:

1. **An arm part or a distractor has the target's colour**: its albedo lies within
   :data:`MIN_TARGET_DELTA_E` of the target's in CIELAB. The task names its target by
   colour ("reach the orange disc"); a second object of that colour makes the name
   ambiguous, whatever a network does.
2. **The light casts a strong colour**: the room's light (the key light's diffuse colour,
   the ambient and the camera's grey headlight together) has its strongest channel more
   than :data:`MAX_LIGHT_CAST` times its weakest. A camera's
   white balance leaves real rooms' light near grey; a strong cast moves every albedo,
   the named target's included, towards one hue.
3. **The target does not stand out from what lies under it**: in the episode's first
   frame, rendered at :data:`RULE_IMAGE_SIZE` with the room's lighting and the camera's
   colour, blur and vignetting applied, the target's pixels differ from the same frame
   rendered without the target by less than :data:`CONTRAST_MULTIPLE` times the image's
   noise (its read and shot noise at the target's brightness, never below
   :data:`NOISE_FLOOR`), in the channel where they differ most.

Every bound is set from physics or perception, none from an evaluation room. The rule is
applied wherever rooms are made: per episode by :class:`reach.vision.domains.DomainRenderer`
for a spec with ``solvable`` set (the training distributions, the validation rooms), and
once per room by the fixed-room generator (:mod:`reach.vision.rooms`) for the unseen and
validation rooms. The fixed presets (``realistic``, ``dim-room``, ``moved-camera``) are
evaluation rooms as given and are not changed by it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from reach.sim.model import ARM_PREFIX, CAMERA
from reach.sim.physics import ArmPhysics
from reach.sim.render import MujocoRenderer
from reach.vision.appearance import Sampled
from reach.vision.apply import HIDDEN_GROUP, ModelHandles, apply
from reach.vision.effects import CameraEffects
from reach.vision.synthetic import PinholeCamera

MIN_TARGET_DELTA_E = 20.0
"""Least CIELAB distance (CIE76) between the target's albedo and any arm part's or
distractor's: about ten just-noticeable differences (2.3 each), the distance at which two
colours are named differently at a glance, and more than the camera's hue and saturation
effects move one albedo."""
MAX_LIGHT_CAST = 2.0
"""Largest ratio of the room light's strongest to its weakest colour channel: the cast a camera's
white balance leaves between daylight and incandescent light."""
CONTRAST_MULTIPLE = 3.0
"""The target's contrast in noise standard deviations: a three-sigma pixel is a false
alarm once in 740 pixels, so noise makes fewer false target pixels in a whole 64-pixel
image than the target itself covers."""
NOISE_FLOOR = 2.0
"""Least noise standard deviation assumed (levels of 255): 8-bit quantisation and JPEG
block error leave about this much even without sensor noise."""
RULE_IMAGE_SIZE = 64
"""Image side at which the rendered contrast is measured: the smallest image any policy
sees, where a target covers the fewest pixels."""
ARM_PARTS: tuple[str, ...] = ("link1", "link2", "link3", "joints", "base")
"""The arm's coloured parts (``colors`` fields) checked against the target."""
RULE_TRIES = 1000
"""Draws of a room before a spec is refused as one the rule cannot be met in."""


class RuleError(ValueError):
    """A spec from which no room meeting the rule was drawn in :data:`RULE_TRIES` draws."""


def lab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of sRGB colours in [0, 1], ``(..., 3)``."""
    from skimage.color import rgb2lab

    rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    return rgb2lab(rgb.reshape(-1, 1, 3)).reshape(rgb.shape)


def delta_e(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """CIE76 colour distance between sRGB colours ``a`` and ``b`` (broadcast)."""
    return np.linalg.norm(lab(a) - lab(b), axis=-1)


def colour_breaks(sampled: Sampled) -> list[str]:
    """How a drawn room breaks points 1 and 2 of the rule (empty when it does not)."""
    others = [sampled.colors[part] for part in ARM_PARTS] + [c for _, _, _, c in sampled.distractors]
    colors = lab(np.array([sampled.colors["target"], *others]))  # one conversion per room
    distance = np.linalg.norm(colors[1:] - colors[0], axis=1)
    broken = [
        f"{part} within delta E {d:.1f} of the target"
        for part, d in zip(ARM_PARTS, distance, strict=False)
        if d < MIN_TARGET_DELTA_E
    ]
    near = distance[len(ARM_PARTS) :]
    if near.size and near.min() < MIN_TARGET_DELTA_E:
        broken.append(f"a distractor within delta E {near.min():.1f} of the target")
    light = sampled.light_ambient + sum(sampled.headlight)
    if sampled.lights_on > 0:
        light = light + sampled.light_diffuse
    light = np.asarray(light, dtype=np.float64)
    if light.max() > 0:
        cast = float(light.max() / max(light.min(), 1e-6))
        if cast > MAX_LIGHT_CAST:
            broken.append(f"light cast {cast:.1f}x")
    return broken


def noise_sigma(effects: dict[str, float], level: float) -> float:
    """The image noise's standard deviation (levels of 255) at a brightness ``level`` in
    [0, 1], as :class:`reach.vision.effects.CameraEffects` adds it, at least
    :data:`NOISE_FLOOR`."""
    shot = np.sqrt(max(level, 0.0) * 0.02 * effects["shot_noise"]) * 255.0
    return float(np.sqrt(effects["gaussian_noise"] ** 2 + shot**2 + NOISE_FLOOR**2))


def without_noise(effects: dict[str, float]) -> dict[str, float]:
    """The camera's deterministic effects: ``effects`` without noise and JPEG."""
    return {**effects, "gaussian_noise": 0.0, "shot_noise": 0.0, "jpeg_quality": 0.0}


@dataclass(frozen=True)
class Contrast:
    """The target's rendered contrast in one frame."""

    contrast: float
    """Largest channel difference of the target's mean pixel with and without it (levels)."""
    noise: float
    """The noise standard deviation at the target's brightness (levels)."""
    pixels: int
    """Pixels inside the target's projected disc."""

    @property
    def ok(self) -> bool:
        """Whether the contrast is at least :data:`CONTRAST_MULTIPLE` noise deviations."""
        return self.pixels > 0 and self.contrast >= CONTRAST_MULTIPLE * self.noise


def target_contrast(
    with_target: np.ndarray, without_target: np.ndarray, disc: np.ndarray, effects: dict[str, float]
) -> Contrast:
    """The contrast of the target in ``disc`` (a boolean mask) between two uint8 frames that
    differ only by the target, both with :func:`without_noise` effects applied."""
    if not disc.any():
        return Contrast(0.0, noise_sigma(effects, 0.0), 0)
    a = with_target[disc].astype(np.float64).mean(axis=0)
    b = without_target[disc].astype(np.float64).mean(axis=0)
    return Contrast(
        float(np.abs(a - b).max()), noise_sigma(effects, float(a.mean() / 255.0)), int(disc.sum())
    )


def disc_mask(size: int, centre: np.ndarray, radius: float) -> np.ndarray:
    """Pixels ``(size, size)`` whose centres lie inside a disc (pixel units, x right, y
    down), shrunk by half a pixel so that the edge's blend with the table does not count."""
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    return (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= max(radius - 0.5, 0.5) ** 2


class ContrastProbe:
    """Point 3 of the rule for drawn rooms of one scene: writes a room into the model,
    renders the current state with the room's deterministic camera effects, with and
    without the target (the arm hidden in both, so the measure is the target against the
    surface under it, whatever the pose), and measures the target's contrast at
    :data:`RULE_IMAGE_SIZE` (larger frames are area-averaged down to it)."""

    def __init__(
        self, physics: ArmPhysics, renderer: MujocoRenderer, handles: ModelHandles, patterned: frozenset[str]
    ) -> None:
        self.physics, self.renderer, self.handles, self.patterned = physics, renderer, handles, patterned
        m = physics.model
        self.arm = [i for i in range(m.ngeom) if m.geom(i).name.startswith(ARM_PREFIX)]
        self.target = physics._target_geom

    def write(self, sampled: Sampled) -> None:
        """Write ``sampled`` into the model and the GL context."""
        changed = apply(self.handles, sampled, self.patterned)
        self.physics.forward()  # camera and lights moved
        self.renderer.upload_textures(changed)

    def _frame(self, effects: CameraEffects, hidden: list[int]) -> np.ndarray:
        groups = self.physics.model.geom_group
        kept = groups[hidden].copy()
        groups[hidden] = HIDDEN_GROUP
        try:
            image = self.renderer.render()
        finally:
            groups[hidden] = kept
        image = effects(image) if effects.active else image
        if image.shape[0] != RULE_IMAGE_SIZE:
            image = cv2.resize(image, (RULE_IMAGE_SIZE, RULE_IMAGE_SIZE), interpolation=cv2.INTER_AREA)
        return image

    def __call__(self, sampled: Sampled) -> Contrast:
        """The target's contrast in the room ``sampled``, written into the model."""
        self.write(sampled)
        effects = CameraEffects(without_noise(sampled.effects), np.random.default_rng(0))
        with_target = self._frame(effects, self.arm)
        without_target = self._frame(effects, [*self.arm, self.target])
        model, data = self.physics.model, self.physics.data
        camera = PinholeCamera(model, data, CAMERA, RULE_IMAGE_SIZE, RULE_IMAGE_SIZE)
        centre = data.geom_xpos[self.target]
        radius = camera.pixel_radius(float(model.geom_size[self.target][0]), centre)
        disc = disc_mask(RULE_IMAGE_SIZE, camera.project(centre[None])[0], radius)
        return target_contrast(with_target, without_target, disc, sampled.effects)


def draw_solvable(
    draw: Callable[[], Sampled], rendered: Callable[[Sampled], Contrast] | None, what: str
) -> tuple[Sampled, int]:
    """The first room from ``draw()`` that meets the rule, and the number of rooms drawn
    before it; ``rendered`` measures a drawn room's target contrast (``None``: the colour
    points alone). Refuses a spec from which :data:`RULE_TRIES` draws all break it."""
    reasons: dict[str, int] = {}
    for tries in range(RULE_TRIES):
        sampled = draw()
        broken = colour_breaks(sampled)
        if not broken and rendered is not None:
            c = rendered(sampled)
            if not c.ok:
                broken = [f"target contrast {c.contrast:.1f} levels, noise {c.noise:.1f}"]
        if not broken:
            return sampled, tries
        for reason in broken:
            key = reason.split(" within")[0].split(" cast")[0].split(" contrast")[0]
            reasons[key] = reasons.get(key, 0) + 1
    common = ", ".join(f"{k} ({n})" for k, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:3])
    raise RuleError(
        f"{what}: no room of {RULE_TRIES} drawn meets the solvability rule; most broken: {common}"
    )
