"""Fixed rooms from a generator: every value drawn once from the room's own seed, under the
solvability rule (:mod:`reach.vision.rule`), for the unseen evaluation rooms
(:mod:`reach.vision.unseen`) and the validation rooms (:mod:`reach.vision.validation`).

A generator has its own palettes (five colours each: one palette per room for the table,
the background, the arm, the target and the clutter), its own texture kinds and its own
seed, so rooms of two generators share no texture and no colour scheme. A room keeps its
target and arm links apart from both table colours (by :data:`MIN_CONTRAST` in RGB), as a
set-up meant for a camera would; lighting, camera placement and the camera's image vary as
in real rooms. Drawn rooms that break the rule are drawn again from the same stream, so a
room is the same on every call and on every machine.

A fixed room is checked on :data:`PROBE_EPISODES` episodes of its own (poses and targets
spread over the workspace): its colours once, the target's rendered contrast in every
probe's first frame, so that the target stands out wherever it may lie.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from reach.sim.model import CAMERA, build_model
from reach.sim.physics import ArmPhysics
from reach.sim.registry import get_task
from reach.sim.render import MujocoRenderer, RenderSettings
from reach.sim.task import sample_episode
from reach.vision import appearance as parts
from reach.vision.appearance import AppearanceSpec, Sampled, fixed, sample
from reach.vision.apply import ModelHandles
from reach.vision.rule import RULE_IMAGE_SIZE, RULE_TRIES, ContrastProbe, RuleError, colour_breaks

MIN_CONTRAST = 0.35
"""Least RGB distance between a room's target or arm links and its table colours."""
PROBE_EPISODES = 16
"""Episodes on which a fixed room's rendered contrast is checked."""
PROBE_SEED = 0x9B0BE
"""Seed of the probe episodes (the same for every room of every generator)."""
PROBE_TASK = "reach-3dof"
"""The scene in which rooms are checked (every arm task shares its table and target)."""

Palette = tuple[tuple[float, float, float], ...]


@dataclass(frozen=True, eq=False)
class RoomGenerator:
    """Fixed rooms ``{prefix}-00`` ... of one generator (see the module)."""

    prefix: str
    count: int
    seed: int
    palettes: dict[str, Palette]
    kinds: tuple[str, ...]
    """Texture kinds of table and background (none shared with another generator)."""

    def names(self) -> list[str]:
        """Every room's name, in order."""
        return [f"{self.prefix}-{i:02d}" for i in range(self.count)]

    def room(self, index: int) -> AppearanceSpec:
        """Room ``index`` (0-based): the first draw of its stream that meets the rule."""
        return _draw_solvable_room(self, index)[0]

    def draws(self, index: int) -> int:
        """How many of room ``index``'s draws broke the rule before the one kept."""
        return _draw_solvable_room(self, index)[1]

    def rooms(self) -> Mapping[str, AppearanceSpec]:
        """Every room by name, each generated when first read."""
        return RoomMap(self)


class RoomMap(Mapping):
    """The rooms of a generator by name; a room is generated (and kept) when first read, so
    importing the domains renders nothing."""

    def __init__(self, generator: RoomGenerator) -> None:
        self.generator = generator
        self._names = generator.names()

    def __getitem__(self, name: str) -> AppearanceSpec:
        if name not in self._names:
            raise KeyError(name)
        return self.generator.room(self._names.index(name))

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._names


class Chained(Mapping):
    """Mappings read one after another, in order, without reading their values (a
    :class:`collections.ChainMap` lists the last mapping's keys first)."""

    def __init__(self, *maps: Mapping[str, AppearanceSpec]) -> None:
        self.maps = maps

    def __getitem__(self, name: str) -> AppearanceSpec:
        for m in self.maps:
            if name in m:
                return m[name]
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        for m in self.maps:
            yield from m

    def __len__(self) -> int:
        return sum(len(m) for m in self.maps)

    def __contains__(self, name: object) -> bool:
        return any(name in m for m in self.maps)


def _jitter(rng: np.random.Generator, color: tuple[float, ...], amount: float = 0.06) -> tuple[float, ...]:
    return tuple(float(np.clip(c + rng.uniform(-amount, amount), 0.0, 1.0)) for c in color)


def draw_room(generator: RoomGenerator, index: int, rng: np.random.Generator) -> AppearanceSpec:
    """One candidate for room ``index``, every value drawn from ``rng`` (the rule unchecked),
    in a fixed order: the generated rooms depend on it."""
    palette = generator.palettes[list(generator.palettes)[index % len(generator.palettes)]]

    def pick() -> tuple[float, ...]:
        return _jitter(rng, palette[int(rng.integers(len(palette)))])

    table = _surface(generator, rng, pick)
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
    colors = parts.ColorsSpec(
        link1=fixed(*link1),
        link2=fixed(*link2),
        link3=fixed(*link3),
        joints=fixed(*pick()),
        base=fixed(*pick()),
        target=fixed(*target),
    )
    background = _surface(generator, rng, pick)
    arm_material, table_material = _material(rng, 0.8), _material(rng, 0.5)
    lighting = _lighting(rng, lights, diffuse)
    camera = parts.CameraSpec(
        pos_offset=fixed(*np.clip(rng.normal(0.0, [0.05, 0.05, 0.08]), -0.15, 0.15).tolist()),
        rot_offset=fixed(*np.clip(rng.normal(0.0, 3.0, 3), -7.0, 7.0).tolist()),
        fovy=fixed(float(rng.uniform(44.0, 56.0))),
    )
    distractors = parts.DistractorSpec(
        count=(n := int(rng.integers(0, 5)), n),
        shapes=tuple(
            parts.ALL_SHAPES[i] for i in sorted(rng.choice(len(parts.ALL_SHAPES), 2, replace=False))
        ),
        size=fixed(float(rng.uniform(0.03, 0.09))),
        color=fixed(*pick()),
    )
    return AppearanceSpec(
        name=f"{generator.prefix}-{index:02d}",
        colors=colors,
        table_texture=table,
        background_texture=background,
        arm_material=arm_material,
        table_material=table_material,
        lighting=lighting,
        camera=camera,
        distractors=distractors,
        effects=_effects(rng),
    )


def _surface(
    generator: RoomGenerator, rng: np.random.Generator, pick: Callable[[], tuple[float, ...]]
) -> parts.TextureSpec:
    """A table or background texture of one of the generator's kinds in palette colours."""
    kind = generator.kinds[int(rng.integers(len(generator.kinds)))]
    return parts.TextureSpec(
        kinds=(kind,), color1=fixed(*pick()), color2=fixed(*pick()), scale=fixed(float(rng.uniform(0.1, 0.3)))
    )


def _material(rng: np.random.Generator, high: float) -> parts.MaterialSpec:
    return parts.MaterialSpec(
        specular=fixed(float(rng.uniform(0, high))), shininess=fixed(float(rng.uniform(0, high)))
    )


def _lighting(rng: np.random.Generator, lights: int, diffuse: np.ndarray) -> parts.LightingSpec:
    return parts.LightingSpec(
        count=(lights, lights),
        pos_offset=fixed(*rng.uniform(-0.6, 0.6, 3).tolist()),
        dir_offset=fixed(*rng.uniform(-0.25, 0.25, 3).tolist()),
        diffuse=fixed(*diffuse.tolist()),
        ambient=fixed(*([float(rng.uniform(0.0, 0.15))] * 3)),
        headlight_ambient=fixed(float(rng.uniform(0.1, 0.4))),
        headlight_diffuse=fixed(float(rng.uniform(0.15, 0.5))),
        shadows=bool(rng.random() < 0.5),
    )


def _effects(rng: np.random.Generator) -> parts.EffectsSpec:
    return parts.EffectsSpec(
        brightness=fixed(float(rng.uniform(-0.08, 0.08))),
        contrast=fixed(float(rng.uniform(0.85, 1.2))),
        gamma=fixed(float(rng.uniform(0.85, 1.25))),
        saturation=fixed(float(rng.uniform(0.7, 1.3))),
        vignetting=fixed(float(rng.uniform(0.0, 0.35))),
        blur=fixed(float(rng.uniform(0.0, 0.8))),
        gaussian_noise=fixed(float(rng.uniform(0.0, 5.0))),
        shot_noise=fixed(float(rng.uniform(0.0, 0.3))),
        jpeg_quality=fixed(float(rng.choice([0.0, rng.uniform(50, 95)]))),
    )


def rule_breaks(spec: AppearanceSpec, every_point: bool = False) -> list[str]:
    """How a fixed room breaks the rule on the probe episodes (empty when it meets it);
    the rendered contrast is measured only for a room whose colours pass, unless
    ``every_point``."""
    cfg = get_task(PROBE_TASK).config
    episodes = np.random.default_rng(PROBE_SEED)
    draws = np.random.default_rng(PROBE_SEED + 1)
    physics = ArmPhysics(build_model(cfg, RULE_IMAGE_SIZE, RULE_IMAGE_SIZE))
    handles = ModelHandles(physics.model)  # read before any room moves the camera
    probes: list[tuple[np.ndarray, np.ndarray]] = [
        sample_episode(episodes, cfg) for _ in range(PROBE_EPISODES)
    ]
    rooms: list[Sampled] = []
    for start, goal in probes:
        physics.set_target(goal)
        physics.set_joint_angles(start)
        rooms.append(sample(spec, draws, physics.target_xy()))
    broken = sorted({b for room in rooms for b in colour_breaks(room)})
    if broken and not every_point:
        return broken
    settings = RenderSettings(
        width=RULE_IMAGE_SIZE,
        height=RULE_IMAGE_SIZE,
        camera=CAMERA,
        shadows=spec.needs_shadows(),
        reflections=spec.needs_reflections(),
        shadow_size=spec.lighting.shadow_size,
    )
    renderer = MujocoRenderer(physics.model, physics.data, settings)
    try:
        probe = ContrastProbe(physics, renderer, handles, frozenset({"table_texture", "background_texture"}))
        for k, ((start, goal), room) in enumerate(zip(probes, rooms, strict=True)):
            physics.set_target(goal)
            physics.set_joint_angles(start)
            c = probe(room)
            if not c.ok:
                broken.append(
                    f"probe {k}: target contrast {c.contrast:.1f} levels against noise {c.noise:.1f}"
                )
    finally:
        renderer.close()
    return broken


@functools.cache
def _draw_solvable_room(generator: RoomGenerator, index: int) -> tuple[AppearanceSpec, int]:
    if not 0 <= index < generator.count:
        raise ValueError(f"{generator.prefix} room: 0 to {generator.count - 1}, got {index}")
    rng = np.random.default_rng([generator.seed, index])
    for tries in range(RULE_TRIES):
        spec = draw_room(generator, index, rng)
        if not rule_breaks(spec):
            return spec, tries
    raise RuleError(f"{generator.prefix}-{index:02d}: no draw of {RULE_TRIES} meets the solvability rule")
