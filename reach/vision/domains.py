"""Domains: a name that chooses the renderer (and its appearance) for an env.

Every env asks :func:`make_renderer` for its renderer; the task never branches on vision.

- ``synthetic``: schematic images from joint angles and target (no GL).
- ``sim``: clean MuJoCo render with the scene's canonical appearance.
- ``randomized``: MuJoCo render, appearance sampled per episode (training-time DR).
- ``randomized-wide``: the same, widened until each ``realistic`` value lies in its range.
- ``randomized-broad``: training rooms defined without any evaluation room
  (:mod:`reach.vision.broad`).
- ``realistic``, ``dim-room``, ``moved-camera``: fixed evaluation presets.
- ``unseen-00`` ... ``unseen-19``: fixed test rooms of a generator no training uses
  (:mod:`reach.vision.unseen`); ``unseen`` in a list of domains stands for all of them.
- ``validation-00`` ... ``validation-11``: fixed rooms of a generator of their own for
  choosing designs and settings (:mod:`reach.vision.validation`); ``validation`` stands for
  all of them.
- a path to a ``.yaml``/``.yml``/``.toml`` appearance file.
- ``readings:WORLD`` or ``readings:WORLD:NOISE``: the world is rendered in domain WORLD,
  and the agent is fed synthetic images drawn from the arm's joint readings (plus
  Gaussian reading noise of NOISE radians), the fix Zhang et al. used on the real robot.
- ``BASE~FIELD[+FIELD...]``: appearance domain BASE (a preset or a file) with the named
  fields set back to the canonical look (``realistic~lighting``,
  ``realistic~lighting.headlight_ambient+camera``): which of a room's differences costs
  a policy its success. The episodes (poses, targets) are those of every other domain.
  In a list of domains (``reach eval``, ``reach frames``), ``BASE~*`` stands for one such
  domain per group in which BASE differs from the canonical look.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from reach.sim.physics import ArmPhysics
from reach.sim.registry import UnknownNameError
from reach.sim.render import Domains, MujocoRenderer, Renderer, RenderSettings, RenderTarget, provide_domains
from reach.vision.appearance import (
    AppearanceError,
    AppearanceSpec,
    Sampled,
    differing_groups,
    load_appearance,
    sample,
    with_canonical,
)
from reach.vision.apply import ModelHandles, camera_sees
from reach.vision.effects import CameraEffects
from reach.vision.presets import PRESETS
from reach.vision.rule import ContrastProbe, draw_solvable
from reach.vision.synthetic import SyntheticRenderer
from reach.vision.unseen import UNSEEN, UNSEEN_GROUP
from reach.vision.validation import VALIDATION, VALIDATION_GROUP

READINGS = "readings"
CANONICAL_MARK = "~"
APPEARANCE_SUFFIXES = (".yaml", ".yml", ".toml")
ROOM_GROUPS = {UNSEEN_GROUP: UNSEEN, VALIDATION_GROUP: VALIDATION}
"""Names that stand for every room of a fixed-room generator in a list of domains."""
VIEW_TRIES = 100
"""Camera redraws of a ``keep_in_view`` spec before it falls back to the scene's camera."""


class DomainRenderer:
    """MuJoCo render of the arm scene with an appearance spec applied per episode."""

    def __init__(self, target: RenderTarget, spec: AppearanceSpec, name: str | None = None) -> None:
        physics = _need_arm(target, name or spec.name)
        settings = RenderSettings(
            width=target.width,
            height=target.height,
            camera=target.camera,
            shadows=spec.needs_shadows(),
            reflections=spec.needs_reflections(),
            shadow_size=spec.lighting.shadow_size,
        )
        self.spec = spec
        self.physics = physics
        self.mujoco = MujocoRenderer(target.model, target.data, settings)
        self.handles = ModelHandles(target.model)
        self.effects: CameraEffects | None = None
        self.sampled: Sampled | None = None
        self.redraws = 0
        """Rooms of the last reset that broke the solvability rule before the one shown."""
        slots = ("table_texture", "background_texture")
        self.patterned = frozenset(key for key in slots if set(getattr(spec, key).kinds) - {"solid"})
        self.probe = ContrastProbe(physics, self.mujoco, self.handles, self.patterned)

    def reset(self, rng: np.random.Generator) -> None:
        """Sample this episode's appearance and write it into the model; a ``solvable`` spec
        draws again (from the same stream) until the room meets the rule."""
        if self.spec.solvable:
            sampled, self.redraws = draw_solvable(lambda: self._draw(rng), self.probe, self.spec.name)
        else:
            sampled = self._draw(rng)
        self.probe.write(sampled)
        self.sampled = sampled
        effects = CameraEffects(sampled.effects, np.random.default_rng(sampled.noise_seed))
        self.effects = effects if effects.active else None

    def _draw(self, rng: np.random.Generator) -> Sampled:
        sampled = sample(self.spec, rng, self.physics.target_xy())
        return self._in_view(sampled) if self.spec.camera.keep_in_view else sampled

    def _in_view(self, sampled: Sampled) -> Sampled:
        """``sampled`` with its camera redrawn (from a stream of the episode's own, at most
        :data:`VIEW_TRIES` times; else the scene's camera) until the workspace, the disc the
        fingertip can reach (every target's centre lies in it), is inside the image."""
        reach = float(np.sum(np.linalg.norm(np.diff(self.physics.joint_xy(), axis=0), axis=1)))
        angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        rim = np.stack([reach * np.cos(angles), reach * np.sin(angles), np.zeros_like(angles)], axis=1)
        camera, redraw = self.spec.camera, np.random.default_rng(sampled.texture_seed ^ 0xCA3E7A)
        for _ in range(VIEW_TRIES):
            if camera_sees(self.handles, sampled, rim):
                return sampled
            sampled = dataclasses.replace(
                sampled,
                camera_pos_offset=camera.pos_offset.sample(redraw),
                camera_rot_offset=camera.rot_offset.sample(redraw),
                camera_fovy=float(camera.fovy.sample(redraw)[0]),
            )
        if camera_sees(self.handles, sampled, rim):
            return sampled
        return dataclasses.replace(
            sampled, camera_pos_offset=np.zeros(3), camera_rot_offset=np.zeros(3), camera_fovy=50.0
        )

    def render(self) -> np.ndarray:
        """MuJoCo render, then this episode's camera effects."""
        image = self.mujoco.render()
        return self.effects(image) if self.effects is not None else image

    def close(self) -> None:
        """Free the GL context."""
        self.mujoco.close()


class ReadingsRenderer:
    """Synthetic images from joint readings, while the world is rendered in another domain.

    ``render`` returns what the agent sees (the synthetic image); :meth:`world_image` is
    the world camera's image of the same step, rendered on request (for recordings).
    """

    def __init__(self, world: Renderer, synthetic: SyntheticRenderer) -> None:
        self.world = world
        self.synthetic = synthetic

    def reset(self, rng: np.random.Generator) -> None:
        """Reset the world's appearance and the reading noise from separate streams."""
        world_rng, noise_rng = rng.spawn(2)
        self.world.reset(world_rng)
        self.synthetic.reset(noise_rng)

    def render(self) -> np.ndarray:
        """The agent's input: the synthetic image of the (noisy) joint readings."""
        return self.synthetic.render()

    def world_image(self) -> np.ndarray:
        """The world camera's image of the current state."""
        return self.world.render()

    def close(self) -> None:
        """Free the world renderer's resources."""
        self.world.close()


CANONICAL_TARGET = np.array(AppearanceSpec().colors.target.low)


def nominal_target_color(renderer: Renderer) -> np.ndarray:
    """The target's nominal colour in a renderer's current room: the albedo of
    ``colors.target`` (what a user names, "reach the red disc"), not how the camera shows it.
    The canonical look's for renderers without an appearance (``sim``, ``synthetic``)."""
    if isinstance(renderer, ReadingsRenderer):
        return nominal_target_color(renderer.world)
    sampled = getattr(renderer, "sampled", None)
    color = sampled.colors["target"] if sampled is not None else CANONICAL_TARGET
    return np.asarray(color, dtype=np.float32).copy()


def _need_arm(target: RenderTarget, name: str) -> ArmPhysics:
    if target.physics is None:
        raise ValueError(
            f"domain {name!r} needs an arm task (reach-3dof, reach-2dof); dm_control tasks support: sim"
        )
    return target.physics


def _sim(target: RenderTarget) -> Renderer:
    settings = RenderSettings(width=target.width, height=target.height, camera=target.camera)
    return MujocoRenderer(target.model, target.data, settings, share_context=True)


def _synthetic(target: RenderTarget) -> Renderer:
    return SyntheticRenderer(_need_arm(target, "synthetic"), target.width, target.height)


def _preset(name: str) -> Callable[[RenderTarget], Renderer]:
    def factory(target: RenderTarget) -> Renderer:
        return DomainRenderer(target, PRESETS[name], name)

    return factory


DOMAINS: dict[str, Callable[[RenderTarget], Renderer]] = {
    "synthetic": _synthetic,
    "sim": _sim,
    **{name: _preset(name) for name in PRESETS},
}


def domain_names() -> list[str]:
    """Registered domain names (appearance files and ``readings:WORLD`` come on top)."""
    return list(DOMAINS)


def is_path(name: str) -> bool:
    """Whether a domain name is an appearance file (a path or a YAML/TOML name)."""
    return name.lower().endswith(APPEARANCE_SUFFIXES) or "/" in name


def split_canonical(name: str) -> tuple[str, list[str]] | None:
    """``(BASE, fields)`` of a ``BASE~FIELD[+FIELD]`` name, or ``None`` (``~/room.yaml``, a
    file named ``a~b.yaml``, and any other name keep their meaning)."""
    base, mark, fields = name.rpartition(CANONICAL_MARK)
    if not mark or not base or fields.lower().endswith(APPEARANCE_SUFFIXES) or "/" in fields:
        return None
    return base, fields.split("+")


def _base_appearance(name: str, base: str) -> AppearanceSpec:
    """The spec of ``base``, the part of ``name`` before ``~``; refused clearly if it has none."""
    try:
        return appearance_of(base)
    except UnknownNameError:
        valid = ", ".join([*PRESETS, "PATH.yaml|.toml"])
        where = f"domain {name!r}: {base!r} is not an appearance domain"
        raise UnknownNameError(f"{where}; before {CANONICAL_MARK} give one of {valid}") from None


def appearance_of(name: str) -> AppearanceSpec:
    """The appearance spec of an appearance domain: a preset, a file or ``BASE~FIELDS``."""
    split = split_canonical(name)
    if split is not None:
        base, fields = split
        if not all(fields):
            raise ValueError(f"domain {name!r}: write BASE~FIELD or BASE~FIELD+FIELD")
        spec = _base_appearance(name, base)
        try:
            spec = with_canonical(spec, fields)
        except AppearanceError as exc:
            raise AppearanceError(f"domain {name!r}: {exc}") from None
        return dataclasses.replace(spec, name=name)
    if is_path(name):
        return load_appearance(Path(name))
    if name in PRESETS:
        return PRESETS[name]
    raise UnknownNameError(f"{name!r} is not an appearance domain")


def expand_domains(names: list[str]) -> list[str]:
    """``names`` with each ``BASE~*`` replaced by one ``BASE~GROUP`` per appearance group in
    which BASE differs from the canonical look (``realistic~*``: ``realistic~colors``, ...),
    ``unseen`` by every unseen test room (``unseen-00``, ...) and ``validation`` by every
    validation room."""
    out: list[str] = []
    for name in names:
        if name in ROOM_GROUPS:
            out.extend(ROOM_GROUPS[name])
            continue
        split = split_canonical(name)
        if split is None or split[1] != ["*"]:
            out.append(name)
            continue
        base = split[0]
        out.extend(f"{base}{CANONICAL_MARK}{g}" for g in differing_groups(_base_appearance(name, base)))
    return out


def domain_list(text: str) -> list[str]:
    """A comma-separated list of domains, ``BASE~*`` expanded, each checked."""
    names = expand_domains([d.strip() for d in text.split(",") if d.strip()])
    if not names:
        raise ValueError("domains: give at least one domain")
    for name in names:
        check_domain(name)
    return names


def _parse_readings(name: str) -> tuple[str, float]:
    parts = name.split(":")
    if len(parts) not in (2, 3) or not parts[1]:
        raise ValueError(f"domain {name!r}: write readings:WORLD or readings:WORLD:NOISE")
    world = parts[1]
    noise = 0.0
    if len(parts) == 3:
        try:
            noise = float(parts[2])
        except ValueError:
            raise ValueError(f"domain {name!r}: reading noise {parts[2]!r} is not a number") from None
        if noise < 0:
            raise ValueError(f"domain {name!r}: reading noise must be >= 0")
    if world.startswith(READINGS) or world == "synthetic":
        raise ValueError(f"domain {name!r}: the world domain must be a rendered one")
    return world, noise


def check_domain(name: str) -> None:
    """Raise a clear error for a domain that cannot be built, before any GL work."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"domain must be a non-empty string, got {name!r}")
    if name.startswith(f"{READINGS}:"):
        check_domain(_parse_readings(name)[0])
    elif split_canonical(name) is not None or is_path(name):
        appearance_of(name)
    elif name not in DOMAINS:
        valid = [*domain_names(), "readings:WORLD[:NOISE]", "PATH.yaml|.toml", "BASE~FIELD[+FIELD]"]
        raise UnknownNameError(f"unknown domain {name!r}; valid: {', '.join(valid)}")


def make_renderer(name: str, target: RenderTarget) -> Renderer:
    """The renderer of domain ``name`` for ``target`` (no GL work happens here)."""
    check_domain(name)
    if name.startswith(f"{READINGS}:"):
        world, noise = _parse_readings(name)
        physics = _need_arm(target, name)
        synthetic = SyntheticRenderer(physics, target.width, target.height, reading_noise=noise)
        return ReadingsRenderer(make_renderer(world, target), synthetic)
    if split_canonical(name) is not None or is_path(name):
        return DomainRenderer(target, appearance_of(name), name)
    return DOMAINS[name](target)


provide_domains(Domains(check=check_domain, renderer=make_renderer, target_color=nominal_target_color))
