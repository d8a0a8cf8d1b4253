"""The unseen test rooms: ``unseen-00`` to ``unseen-19``, fixed evaluation rooms from a
generator that no training distribution uses.

Each room is one fixed appearance (every value drawn once, from the room's own seed) built
from material training never shows: its own texture kinds (:data:`HELD_OUT_KINDS`:
marble, plaid, dots, tiles and crops of photographs held out of training) and its own
colour palettes, one palette per room for the table, the background, the arm, the target
and the clutter. A room keeps its target and arm links visible (their colours differ from both of
the table's by at least :data:`MIN_CONTRAST` in RGB), as any real set-up would. Lighting, camera
placement and the camera's image vary as in real rooms, by this generator's own draws.

In a list of domains, ``unseen`` stands for all of them; reports give their mean success
over rooms with an interval across rooms.
"""

from __future__ import annotations

import numpy as np

from reach.vision.appearance import (
    ALL_SHAPES,
    AppearanceSpec,
    CameraSpec,
    ColorsSpec,
    DistractorSpec,
    EffectsSpec,
    LightingSpec,
    MaterialSpec,
    TextureSpec,
    fixed,
)
from reach.vision.textures import HELD_OUT_KINDS

UNSEEN_ROOMS = 20
UNSEEN_GROUP = "unseen"
"""The name that stands for every unseen room in a list of domains."""
UNSEEN_SEED = 0x5EE_0000
MIN_CONTRAST = 0.35
"""Least RGB distance between a room's target or arm links and its table colours."""

PALETTES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "kitchen": (
        (0.93, 0.90, 0.82),
        (0.55, 0.38, 0.24),
        (0.20, 0.35, 0.30),
        (0.85, 0.55, 0.20),
        (0.15, 0.15, 0.15),
    ),
    "laboratory": (
        (0.85, 0.87, 0.88),
        (0.40, 0.45, 0.50),
        (0.10, 0.30, 0.60),
        (0.95, 0.95, 0.95),
        (0.60, 0.10, 0.10),
    ),
    "workshop": (
        (0.45, 0.40, 0.35),
        (0.75, 0.60, 0.30),
        (0.20, 0.20, 0.22),
        (0.90, 0.70, 0.10),
        (0.30, 0.45, 0.20),
    ),
    "nursery": (
        (0.98, 0.85, 0.88),
        (0.75, 0.90, 0.98),
        (0.95, 0.95, 0.70),
        (0.70, 0.90, 0.75),
        (0.90, 0.70, 0.95),
    ),
    "studio": (
        (0.10, 0.10, 0.12),
        (0.30, 0.30, 0.35),
        (0.95, 0.30, 0.55),
        (0.20, 0.80, 0.85),
        (0.98, 0.98, 0.98),
    ),
    "garden": (
        (0.35, 0.55, 0.25),
        (0.55, 0.40, 0.25),
        (0.85, 0.80, 0.40),
        (0.90, 0.45, 0.35),
        (0.25, 0.30, 0.55),
    ),
    "office": (
        (0.70, 0.70, 0.68),
        (0.30, 0.32, 0.36),
        (0.15, 0.25, 0.45),
        (0.85, 0.85, 0.80),
        (0.65, 0.20, 0.15),
    ),
    "sunset": (
        (0.98, 0.70, 0.40),
        (0.85, 0.35, 0.30),
        (0.45, 0.20, 0.40),
        (0.98, 0.90, 0.60),
        (0.20, 0.15, 0.30),
    ),
}


def _jitter(rng: np.random.Generator, color: tuple[float, ...], amount: float = 0.06) -> tuple[float, ...]:
    return tuple(float(np.clip(c + rng.uniform(-amount, amount), 0.0, 1.0)) for c in color)


def unseen_room(index: int) -> AppearanceSpec:
    """Room ``index`` (0-based): the same room on every call."""
    if not 0 <= index < UNSEEN_ROOMS:
        raise ValueError(f"unseen room: 0 to {UNSEEN_ROOMS - 1}, got {index}")
    rng = np.random.default_rng([UNSEEN_SEED, index])
    palette_name = list(PALETTES)[index % len(PALETTES)]
    palette = PALETTES[palette_name]

    def pick() -> tuple[float, ...]:
        return _jitter(rng, palette[int(rng.integers(len(palette)))])

    def surface() -> TextureSpec:
        kind = HELD_OUT_KINDS[int(rng.integers(len(HELD_OUT_KINDS)))]
        return TextureSpec(
            kinds=(kind,),
            color1=fixed(*pick()),
            color2=fixed(*pick()),
            scale=fixed(float(rng.uniform(0.1, 0.3))),
        )

    table = surface()
    table_colors = np.array([table.color1.low, table.color2.low])

    def visible() -> tuple[float, ...]:
        """A palette colour that stands out from both table colours (else its complement)."""
        for _ in range(20):
            color = pick()
            if np.min(np.linalg.norm(table_colors - np.array(color), axis=1)) >= MIN_CONTRAST:
                return color
        return tuple(1.0 - c for c in table_colors.mean(axis=0))

    link1, link2, link3, target = visible(), visible(), visible(), visible()
    lights = int(rng.integers(1, 4))
    warmth = rng.uniform(-0.15, 0.15)  # warm (positive) or cool light
    strength = rng.uniform(0.4, 0.9)
    diffuse = np.clip(strength * np.array([1 + warmth, 1.0, 1 - warmth]), 0.0, 1.0)
    return AppearanceSpec(
        name=f"unseen-{index:02d}",
        colors=ColorsSpec(
            link1=fixed(*link1),
            link2=fixed(*link2),
            link3=fixed(*link3),
            joints=fixed(*pick()),
            base=fixed(*pick()),
            target=fixed(*target),
        ),
        table_texture=table,
        background_texture=surface(),
        arm_material=MaterialSpec(
            specular=fixed(float(rng.uniform(0, 0.8))), shininess=fixed(float(rng.uniform(0, 0.8)))
        ),
        table_material=MaterialSpec(
            specular=fixed(float(rng.uniform(0, 0.5))), shininess=fixed(float(rng.uniform(0, 0.5)))
        ),
        lighting=LightingSpec(
            count=(lights, lights),
            pos_offset=fixed(*rng.uniform(-0.6, 0.6, 3).tolist()),
            dir_offset=fixed(*rng.uniform(-0.25, 0.25, 3).tolist()),
            diffuse=fixed(*diffuse.tolist()),
            ambient=fixed(*([float(rng.uniform(0.0, 0.15))] * 3)),
            headlight_ambient=fixed(float(rng.uniform(0.1, 0.4))),
            headlight_diffuse=fixed(float(rng.uniform(0.15, 0.5))),
            shadows=bool(rng.random() < 0.5),
        ),
        camera=CameraSpec(
            pos_offset=fixed(*np.clip(rng.normal(0.0, [0.05, 0.05, 0.08]), -0.15, 0.15).tolist()),
            rot_offset=fixed(*np.clip(rng.normal(0.0, 3.0, 3), -7.0, 7.0).tolist()),
            fovy=fixed(float(rng.uniform(44.0, 56.0))),
        ),
        distractors=DistractorSpec(
            count=(n := int(rng.integers(0, 5)), n),
            shapes=tuple(ALL_SHAPES[i] for i in sorted(rng.choice(len(ALL_SHAPES), 2, replace=False))),
            size=fixed(float(rng.uniform(0.03, 0.09))),
            color=fixed(*pick()),
        ),
        effects=EffectsSpec(
            brightness=fixed(float(rng.uniform(-0.08, 0.08))),
            contrast=fixed(float(rng.uniform(0.85, 1.2))),
            gamma=fixed(float(rng.uniform(0.85, 1.25))),
            saturation=fixed(float(rng.uniform(0.7, 1.3))),
            vignetting=fixed(float(rng.uniform(0.0, 0.35))),
            blur=fixed(float(rng.uniform(0.0, 0.8))),
            gaussian_noise=fixed(float(rng.uniform(0.0, 5.0))),
            shot_noise=fixed(float(rng.uniform(0.0, 0.3))),
            jpeg_quality=fixed(float(rng.choice([0.0, rng.uniform(50, 95)]))),
        ),
    )


UNSEEN: dict[str, AppearanceSpec] = {spec.name: spec for spec in map(unseen_room, range(UNSEEN_ROOMS))}
"""Every unseen room by name."""
