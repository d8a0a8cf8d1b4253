"""Named appearance presets: the canonical look, training-time randomisation, and fixed
evaluation rooms.

``realistic`` stands in for a real camera. Each of its values lies outside the range that
``randomized`` samples for the same field (tests/vision check this field by field), so a
randomized-trained policy evaluated on it measures transfer, not memory.
``randomized-wide`` is the other question: the same randomisation widened until each of
``realistic``'s values lies inside its range for that field. ``randomized-broad``
(:mod:`reach.vision.broad`) is defined without any evaluation room, and the unseen test
rooms (:mod:`reach.vision.unseen`) come from a generator of their own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from reach.vision.appearance import (
    AppearanceSpec,
    CameraSpec,
    ColorsSpec,
    DistractorSpec,
    EffectsSpec,
    LightingSpec,
    MaterialSpec,
    Range,
    TextureSpec,
    fixed,
    span,
)
from reach.vision.broad import BROAD
from reach.vision.rooms import Chained
from reach.vision.unseen import UNSEEN
from reach.vision.validation import VALIDATION

CANONICAL = AppearanceSpec(name="sim")


def _around(r: Range, d: float) -> Range:
    """A colour range of +-d per channel around a fixed colour, clipped to [0, 1]."""
    return span(tuple(max(0.0, v - d) for v in r.low), tuple(min(1.0, v + d) for v in r.high))


_C = CANONICAL.colors
_PATTERNS = ("solid", "checker", "gradient", "noise", "stripes")

RANDOMIZED = AppearanceSpec(
    name="randomized",
    colors=ColorsSpec(**{f.name: _around(getattr(_C, f.name), 0.15) for f in dataclasses.fields(_C)}),
    table_texture=TextureSpec(
        kinds=_PATTERNS,
        color1=span((0.3,) * 3, (0.85,) * 3),
        color2=span((0.3,) * 3, (0.85,) * 3),
        scale=span(0.05, 0.4),
    ),
    background_texture=TextureSpec(
        kinds=("solid", "checker", "gradient", "stripes"),
        color1=span((0.05,) * 3, (0.5,) * 3),
        color2=span((0.05,) * 3, (0.5,) * 3),
        scale=span(0.05, 0.4),
    ),
    arm_material=MaterialSpec(specular=span(0.0, 0.5), shininess=span(0.0, 0.5)),
    table_material=MaterialSpec(specular=span(0.0, 0.3), shininess=span(0.0, 0.3)),
    lighting=LightingSpec(
        count=(1, 2),
        pos_offset=span((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)),
        dir_offset=span((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2)),
        diffuse=span((0.35,) * 3, (0.75,) * 3),
        ambient=span((0.0,) * 3, (0.15,) * 3),
        headlight_ambient=span(0.2, 0.45),
        headlight_diffuse=span(0.3, 0.55),
    ),
    camera=CameraSpec(
        pos_offset=span((-0.02, -0.02, -0.05), (0.02, 0.02, 0.05)),
        rot_offset=span((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)),
        fovy=span(49.0, 51.0),
    ),
    distractors=DistractorSpec(count=(0, 3), size=span(0.03, 0.08), color=span((0.0,) * 3, (0.8,) * 3)),
    effects=EffectsSpec(
        brightness=span(-0.05, 0.05),
        contrast=span(0.9, 1.1),
        gamma=span(0.9, 1.1),
        hue_shift=span(-5.0, 5.0),
        saturation=span(0.9, 1.1),
        vignetting=span(0.0, 0.2),
        blur=span(0.0, 0.5),
        gaussian_noise=span(0.0, 3.0),
    ),
)

REALISTIC = AppearanceSpec(
    name="realistic",
    colors=ColorsSpec(
        link1=fixed(0.30, 0.52, 0.95),
        link2=fixed(0.30, 0.85, 0.35),
        link3=fixed(1.0, 0.95, 0.30),
        joints=fixed(0.30, 0.30, 0.32),
        base=fixed(0.35, 0.35, 0.37),
        target=fixed(1.0, 0.30, 0.10),
    ),
    table_texture=TextureSpec(
        kinds=("wood",),
        color1=fixed(0.90, 0.68, 0.45),
        color2=fixed(0.88, 0.60, 0.36),
        scale=fixed(0.03),
    ),
    background_texture=TextureSpec(
        kinds=("noise",),
        color1=fixed(0.62, 0.60, 0.55),
        color2=fixed(0.55, 0.53, 0.50),
        scale=fixed(0.45),
    ),
    arm_material=MaterialSpec(specular=fixed(0.7), shininess=fixed(0.8)),
    table_material=MaterialSpec(specular=fixed(0.4), shininess=fixed(0.4), reflectance=fixed(0.08)),
    background_material=MaterialSpec(specular=fixed(0.2), shininess=fixed(0.3), reflectance=fixed(0.05)),
    lighting=LightingSpec(
        count=(3, 3),
        pos_offset=fixed(0.8, 0.6, 0.6),
        dir_offset=fixed(0.3, 0.25, 0.25),
        diffuse=fixed(0.85, 0.80, 0.70),
        ambient=fixed(0.17, 0.16, 0.155),
        specular=fixed(0.3, 0.3, 0.3),
        headlight_ambient=fixed(0.12),
        headlight_diffuse=fixed(0.22),
        shadows=True,
    ),
    camera=CameraSpec(pos_offset=fixed(0.06, -0.05, 0.1), rot_offset=fixed(2.5, -2.0, 1.5), fovy=fixed(47.0)),
    distractors=DistractorSpec(count=(4, 4), size=fixed(0.09), color=fixed(0.92, 0.92, 0.90)),
    effects=EffectsSpec(
        brightness=fixed(0.06),
        contrast=fixed(1.12),
        gamma=fixed(1.12),
        hue_shift=fixed(7.0),
        saturation=fixed(1.2),
        vignetting=fixed(0.3),
        blur=fixed(0.7),
        gaussian_noise=fixed(4.0),
        shot_noise=fixed(0.3),
        jpeg_quality=fixed(50.0),
    ),
)


def _cover(train: object, held_out: object, margin: float) -> object:
    """``train`` widened, field by field, to take in ``held_out``'s value: each range becomes
    the hull of both, grown by ``margin`` of its width on each side (within the field's
    bounds); ``[low, high]`` counts take the hull, choice lists (pattern kinds, shapes) the
    union, switches (shadows) are on if either is. Other fields (names, clearances, the
    shadow chance) keep the training spec's value."""
    out = {}
    for f in dataclasses.fields(train):
        a, b = getattr(train, f.name), getattr(held_out, f.name)
        if isinstance(a, Range):
            lo, hi = np.minimum(a.low, b.low), np.maximum(a.high, b.high)
            pad = margin * (hi - lo)
            bound_lo, bound_hi = f.metadata["bounds"]
            out[f.name] = span(
                tuple(np.maximum(lo - pad, bound_lo).tolist()), tuple(np.minimum(hi + pad, bound_hi).tolist())
            )
        elif dataclasses.is_dataclass(a):
            out[f.name] = _cover(a, b, margin)
        elif "choices" in f.metadata:
            out[f.name] = a + tuple(k for k in b if k not in a)
        elif isinstance(a, tuple) and "bounds" in f.metadata:
            out[f.name] = (min(a[0], b[0]), max(a[1], b[1]))
        elif isinstance(a, bool):
            out[f.name] = a or b
        else:
            out[f.name] = a
    return dataclasses.replace(train, **out)


# ``randomized`` widened until every field of ``realistic`` lies inside it: what a
# practitioner who has measured the target camera's room would randomize over. The
# combination ``realistic`` shows is still never drawn. Shadows fall in half the episodes
# (they cost a 3x slower render); JPEG, off in ``randomized``, is on at a quality drawn in
# [40, 100] (the hull of "off" and 50 would mean qualities near 1).
_WIDE = _cover(RANDOMIZED, REALISTIC, margin=0.2)
RANDOMIZED_WIDE = dataclasses.replace(
    _WIDE,
    name="randomized-wide",
    lighting=dataclasses.replace(_WIDE.lighting, shadow_chance=0.5),
    effects=dataclasses.replace(_WIDE.effects, jpeg_quality=span(40.0, 100.0)),
)

DIM_ROOM = dataclasses.replace(
    CANONICAL,
    name="dim-room",
    lighting=LightingSpec(
        diffuse=fixed(0.3, 0.3, 0.33), headlight_ambient=fixed(0.15), headlight_diffuse=fixed(0.2)
    ),
    effects=EffectsSpec(gamma=fixed(1.2), gaussian_noise=fixed(5.0), shot_noise=fixed(0.3)),
)

MOVED_CAMERA = dataclasses.replace(
    CANONICAL,
    name="moved-camera",
    camera=CameraSpec(pos_offset=fixed(0.15, -0.10, 0.2), rot_offset=fixed(5.0, -4.0, 8.0), fovy=fixed(55.0)),
)

PRESETS: Mapping[str, AppearanceSpec] = Chained(
    {spec.name: spec for spec in (RANDOMIZED, RANDOMIZED_WIDE, BROAD, REALISTIC, DIM_ROOM, MOVED_CAMERA)},
    UNSEEN,
    VALIDATION,
)
"""Every named appearance: the presets, then the unseen and the validation rooms (those
generated when first read)."""
