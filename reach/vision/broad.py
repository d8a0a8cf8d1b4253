"""``randomized-broad``: the training rooms of the sim-to-real pipeline, built for rooms it
never saw.

Every range here is set from what a field can physically be, or from a round, generic
tolerance, never from an evaluation room: this module imports no evaluation preset, and
tests/vision check that no range ends on a value an evaluation room uses (a range grown
to cover a known room would end there). Rooms are drawn widely and independently, after
Tobin et al. 2017 (many distinct textures, distractors, camera randomisation):

- the arm's links, joints, base and the target: any colour of the RGB cube, greys and
  colours near the table's included (the target is then found by its shape);
- table and background: a plain colour, four procedural patterns, or a crop of one of 14
  photographs recoloured (:mod:`reach.vision.photos`); a new texture every episode;
- materials: any specular intensity and shininess, table reflections up to 0.2;
- one to three lights moved up to 1 m and turned, each of any colour and strength, ambient
  light, the camera's headlight from off to bright; shadows in half the episodes (from a
  128-texel shadow map: as sharp as a 64-pixel image shows, and cheaper to render than
  the default 512);
- the camera re-mounted by hand: within 0.2 m sideways and 0.3 m in height of its nominal
  place, turned up to 10 degrees about each axis, any lens of 40 to 65 degrees, redrawn
  until the arm's whole workspace is in view (as whoever mounts a camera makes sure);
- zero to four distractors of five shapes, any colour, 2-12 cm;
- the camera's image: brightness, contrast, gamma, hue, saturation, vignetting, blur,
  read and shot noise, and JPEG at qualities 30-100.

Every room is drawn again until it meets the solvability rule (:mod:`reach.vision.rule`):
no arm part or distractor of the target's colour, no strong colour cast, a target that
stands out from the table under it.

The values of ``wood`` (the ``realistic`` table) and the unseen rooms' texture kinds
(:data:`reach.vision.textures.HELD_OUT_KINDS`) are never drawn.
"""

from __future__ import annotations

from reach.vision import appearance as parts
from reach.vision.appearance import AppearanceSpec, span

ANY_COLOR = span((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
TRAINING_KINDS: tuple[str, ...] = ("solid", "checker", "gradient", "noise", "stripes", "photo")


def _surface() -> parts.TextureSpec:
    return parts.TextureSpec(kinds=TRAINING_KINDS, color1=ANY_COLOR, color2=ANY_COLOR, scale=span(0.02, 0.5))


BROAD = AppearanceSpec(
    name="randomized-broad",
    colors=parts.ColorsSpec(
        link1=ANY_COLOR, link2=ANY_COLOR, link3=ANY_COLOR, joints=ANY_COLOR, base=ANY_COLOR, target=ANY_COLOR
    ),
    table_texture=_surface(),
    background_texture=_surface(),
    arm_material=parts.MaterialSpec(specular=span(0.0, 1.0), shininess=span(0.0, 1.0)),
    table_material=parts.MaterialSpec(
        specular=span(0.0, 1.0), shininess=span(0.0, 1.0), reflectance=span(0.0, 0.2)
    ),
    background_material=parts.MaterialSpec(specular=span(0.0, 1.0), shininess=span(0.0, 1.0)),
    lighting=parts.LightingSpec(
        count=(1, 3),
        pos_offset=span((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)),
        dir_offset=span((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)),
        diffuse=span((0.1, 0.1, 0.1), (1.0, 1.0, 1.0)),
        ambient=span((0.0, 0.0, 0.0), (0.3, 0.3, 0.3)),
        specular=span((0.0, 0.0, 0.0), (0.5, 0.5, 0.5)),
        headlight_ambient=span(0.0, 0.5),
        headlight_diffuse=span(0.0, 0.6),
        shadows=True,
        shadow_chance=0.5,
        shadow_size=128,
    ),
    camera=parts.CameraSpec(
        pos_offset=span((-0.2, -0.2, -0.3), (0.2, 0.2, 0.3)),
        rot_offset=span((-10.0, -10.0, -10.0), (10.0, 10.0, 10.0)),
        fovy=span(40.0, 65.0),
        keep_in_view=True,
    ),
    distractors=parts.DistractorSpec(
        count=(0, 4), shapes=parts.ALL_SHAPES, size=span(0.02, 0.12), color=ANY_COLOR
    ),
    effects=parts.EffectsSpec(
        brightness=span(-0.15, 0.15),
        contrast=span(0.7, 1.4),
        gamma=span(0.7, 1.5),
        hue_shift=span(-20.0, 20.0),
        saturation=span(0.5, 1.5),
        vignetting=span(0.0, 0.5),
        blur=span(0.0, 1.0),
        gaussian_noise=span(0.0, 8.0),
        shot_noise=span(0.0, 0.5),
        jpeg_quality=span(30.0, 100.0),
    ),
    solvable=True,
)
