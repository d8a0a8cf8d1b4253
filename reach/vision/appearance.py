"""Appearance specs: typed, frozen, declarative; loaded from YAML or TOML and validated.

Every randomisable quantity is a :class:`Range` (fixed when ``low == high``); a spec is
sampled per episode with an explicit ``np.random.Generator`` into a :class:`Sampled`
appearance that :mod:`reach.vision.apply` writes into compiled model fields.

File format (YAML shown; TOML has the same tables). A number or a list is a fixed value,
``[low, high]`` (numbers) or ``[[r, g, b], [r, g, b]]`` (vectors) or a table with ``low``
and ``high`` is a range; fields left out keep the defaults of the canonical ``sim`` look::

    name: my-room
    colors: {target: [[0.8, 0.0, 0.0], [1.0, 0.3, 0.3]]}
    table_texture: {kinds: [checker, noise], scale: [0.05, 0.3]}
    lighting: {count: [1, 3], shadows: false}
    camera: {pos_offset: [[-0.02, -0.02, -0.05], [0.02, 0.02, 0.05]]}
    effects: {gaussian_noise: [0, 6], jpeg_quality: 0}
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np
import yaml

from reach.vision.textures import TEXTURE_KINDS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

MAX_LIGHTS = 3
MAX_DISTRACTORS = 4
SHAPES: tuple[str, ...] = ("box", "sphere", "cylinder")
"""The distractor shapes drawn by default (the presets before lying shapes existed)."""
ALL_SHAPES: tuple[str, ...] = (*SHAPES, "capsule", "ellipsoid")
"""Every distractor shape: capsules and ellipsoids lie flat, turned about the vertical."""


class AppearanceError(ValueError):
    """A bad appearance file or spec; the message names the field."""


@dataclass(frozen=True)
class Range:
    """A value drawn uniformly in ``[low, high]`` per component; fixed when equal."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    @property
    def fixed(self) -> bool:
        """Whether every component has ``low == high``."""
        return self.low == self.high

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One draw. Always consumes the generator, fixed or not, so adding a range to one
        field does not shift what every other field draws."""
        return rng.uniform(np.array(self.low), np.array(self.high))

    def contains(self, value: np.ndarray | float) -> bool:
        """Whether ``value`` lies inside the range in every component."""
        v = np.atleast_1d(np.asarray(value, dtype=float))
        return bool(np.all(v >= np.array(self.low) - 1e-12) and np.all(v <= np.array(self.high) + 1e-12))


def fixed(*values: float) -> Range:
    """A fixed value (a scalar or a vector)."""
    return Range(tuple(float(v) for v in values), tuple(float(v) for v in values))


def span(low: float | tuple[float, ...], high: float | tuple[float, ...]) -> Range:
    """A range from scalars or equal-length tuples."""
    lo = (float(low),) if np.isscalar(low) else tuple(float(v) for v in low)
    hi = (float(high),) if np.isscalar(high) else tuple(float(v) for v in high)
    return Range(lo, hi)


def _r(default: Range, dim: int, lo: float, hi: float, doc: str) -> Any:
    return field(default=default, metadata={"dim": dim, "bounds": (lo, hi), "doc": doc})


def _color(r: float, g: float, b: float, doc: str) -> Any:
    return _r(fixed(r, g, b), 3, 0.0, 1.0, doc)


@dataclass(frozen=True)
class ColorsSpec:
    """RGB colours (0..1) of the arm and the target; table and background colours are
    their textures' colours."""

    link1: Range = _color(0.10, 0.35, 0.85, "first link")
    link2: Range = _color(0.10, 0.65, 0.30, "second link")
    link3: Range = _color(0.95, 0.75, 0.10, "third link and fingertip")
    joints: Range = _color(0.12, 0.12, 0.12, "joint markers")
    base: Range = _color(0.15, 0.15, 0.18, "base")
    target: Range = _color(0.90, 0.12, 0.10, "target disc")


@dataclass(frozen=True)
class TextureSpec:
    """A procedural texture, regenerated per episode when anything in it is random."""

    kinds: tuple[str, ...] = field(
        default=("solid",), metadata={"choices": TEXTURE_KINDS, "doc": "one drawn per episode"}
    )
    color1: Range = _color(0.62, 0.62, 0.60, "first colour (the solid colour)")
    color2: Range = _color(0.50, 0.50, 0.48, "second colour of the pattern")
    scale: Range = _r(fixed(0.125), 1, 0.01, 1.0, "pattern period as a fraction of the texture")


@dataclass(frozen=True)
class MaterialSpec:
    """Surface response to light."""

    specular: Range = _r(fixed(0.0), 1, 0.0, 1.0, "specular intensity")
    shininess: Range = _r(fixed(0.0), 1, 0.0, 1.0, "shininess")
    reflectance: Range = _r(fixed(0.0), 1, 0.0, 1.0, "planar reflection (costly to render)")


@dataclass(frozen=True)
class LightingSpec:
    """Scene lights (up to three: key, fill, rim) and the camera headlight."""

    count: tuple[int, int] = field(
        default=(1, 1),
        metadata={"bounds": (0, MAX_LIGHTS), "doc": "lights on, drawn in [low, high]"},
    )
    pos_offset: Range = _r(fixed(0.0, 0.0, 0.0), 3, -3.0, 3.0, "added to each light's position (m)")
    dir_offset: Range = _r(fixed(0.0, 0.0, 0.0), 3, -1.0, 1.0, "added to each light's direction")
    diffuse: Range = _r(fixed(0.55, 0.55, 0.55), 3, 0.0, 1.0, "diffuse RGB of the key light (others x0.55)")
    ambient: Range = _r(fixed(0.0, 0.0, 0.0), 3, 0.0, 1.0, "ambient RGB of each light")
    specular: Range = _r(fixed(0.1, 0.1, 0.1), 3, 0.0, 1.0, "specular RGB of each light")
    headlight_ambient: Range = _r(fixed(0.35), 1, 0.0, 1.0, "headlight ambient (grey)")
    headlight_diffuse: Range = _r(fixed(0.45), 1, 0.0, 1.0, "headlight diffuse (grey)")
    shadows: bool = field(default=False, metadata={"doc": "lights cast shadows (up to 30x slower)"})
    shadow_chance: float = field(
        default=1.0,
        metadata={"bounds": (0.0, 1.0), "doc": "with shadows on: the chance that an episode casts them"},
    )
    shadow_size: int = field(
        default=512,
        metadata={
            "bounds": (64, 4096),
            "doc": "shadow map side in texels (its render cost grows with the square)",
        },
    )


@dataclass(frozen=True)
class CameraSpec:
    """Offsets of the fixed camera from its pose in the scene."""

    pos_offset: Range = _r(fixed(0.0, 0.0, 0.0), 3, -1.0, 1.0, "position offset (m)")
    rot_offset: Range = _r(fixed(0.0, 0.0, 0.0), 3, -30.0, 30.0, "roll, pitch, yaw offsets (degrees)")
    fovy: Range = _r(fixed(50.0), 1, 10.0, 120.0, "vertical field of view (degrees)")
    keep_in_view: bool = field(
        default=False,
        metadata={"doc": "redraw the camera until the arm's whole reach lies inside the image"},
    )


@dataclass(frozen=True)
class DistractorSpec:
    """Extra shapes on the table, never colliding with anything, never above the arm."""

    count: tuple[int, int] = field(
        default=(0, 0),
        metadata={"bounds": (0, MAX_DISTRACTORS), "doc": "shapes shown, drawn in [low, high]"},
    )
    shapes: tuple[str, ...] = field(
        default=SHAPES, metadata={"choices": ALL_SHAPES, "doc": "shapes to draw from"}
    )
    size: Range = _r(fixed(0.05), 1, 0.01, 0.2, "half-size (m)")
    color: Range = _color(0.5, 0.5, 0.5, "RGB")
    clearance: float = field(
        default=0.15, metadata={"bounds": (0.0, 1.0), "doc": "min distance from the target (m)"}
    )


@dataclass(frozen=True)
class EffectsSpec:
    """Image-level camera effects, applied after rendering (uint8 in, uint8 out)."""

    brightness: Range = _r(fixed(0.0), 1, -1.0, 1.0, "added, as a fraction of full scale")
    contrast: Range = _r(fixed(1.0), 1, 0.0, 3.0, "multiplier about mid-grey")
    gamma: Range = _r(fixed(1.0), 1, 0.2, 5.0, "output = input ** gamma")
    hue_shift: Range = _r(fixed(0.0), 1, -180.0, 180.0, "hue rotation (degrees)")
    saturation: Range = _r(fixed(1.0), 1, 0.0, 3.0, "saturation multiplier")
    vignetting: Range = _r(fixed(0.0), 1, 0.0, 1.0, "corner darkening strength")
    blur: Range = _r(fixed(0.0), 1, 0.0, 5.0, "Gaussian blur sigma (pixels)")
    gaussian_noise: Range = _r(fixed(0.0), 1, 0.0, 64.0, "read-noise std (of 255)")
    shot_noise: Range = _r(fixed(0.0), 1, 0.0, 1.0, "photon noise strength (0 = off)")
    jpeg_quality: Range = _r(fixed(0.0), 1, 0.0, 100.0, "JPEG quality 1..100, 0 = no compression")


@dataclass(frozen=True)
class AppearanceSpec:
    """Everything a MuJoCo-rendered domain can vary. The defaults are the canonical look."""

    name: str = "custom"
    colors: ColorsSpec = field(default_factory=ColorsSpec)
    table_texture: TextureSpec = field(default_factory=TextureSpec)
    background_texture: TextureSpec = field(
        default_factory=lambda: TextureSpec(color1=fixed(0.25, 0.27, 0.30), color2=fixed(0.20, 0.22, 0.25))
    )
    arm_material: MaterialSpec = field(default_factory=lambda: MaterialSpec(specular=fixed(0.1)))
    table_material: MaterialSpec = field(default_factory=MaterialSpec)
    background_material: MaterialSpec = field(default_factory=MaterialSpec)
    lighting: LightingSpec = field(default_factory=LightingSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    distractors: DistractorSpec = field(default_factory=DistractorSpec)
    effects: EffectsSpec = field(default_factory=EffectsSpec)
    solvable: bool = field(
        default=False,
        metadata={
            "doc": "draw each episode's room again until it meets the solvability rule (reach.vision.rule)"
        },
    )

    def needs_shadows(self) -> bool:
        """Whether any episode may cast shadows (the GL context must allocate a shadow map)."""
        return self.lighting.shadows and self.lighting.shadow_chance > 0

    def needs_reflections(self) -> bool:
        """Whether any episode may have a reflective surface."""
        mats = (self.arm_material, self.table_material, self.background_material)
        return any(max(m.reflectance.high) > 0 for m in mats)


def appearance_groups() -> list[str]:
    """The groups of an appearance spec (``colors``, ``table_texture``, ..., ``effects``)."""
    return [f.name for f in dataclasses.fields(AppearanceSpec) if f.name not in ("name", "solvable")]


def differing_groups(spec: AppearanceSpec) -> list[str]:
    """The groups in which ``spec`` differs from the canonical look."""
    canonical = AppearanceSpec()
    return [g for g in appearance_groups() if getattr(spec, g) != getattr(canonical, g)]


def with_canonical(spec: AppearanceSpec, fields: list[str] | tuple[str, ...]) -> AppearanceSpec:
    """``spec`` with each named field set back to the canonical look's value: a group
    (``lighting``, ``table_texture``, ...) or one field of a group (``lighting.diffuse``).
    The question it answers: how much of a domain's effect does this field carry?"""
    canonical = AppearanceSpec()
    groups = appearance_groups()
    for path in fields:
        group, _, leaf = path.partition(".")
        if group not in groups:
            raise AppearanceError(
                f"unknown appearance field {path!r}; valid: {', '.join(groups)} (or GROUP.FIELD)"
            )
        if not leaf:
            spec = dataclasses.replace(spec, **{group: getattr(canonical, group)})
            continue
        sub, canonical_sub = getattr(spec, group), getattr(canonical, group)
        leaves = [f.name for f in dataclasses.fields(sub)]
        if leaf not in leaves:
            raise AppearanceError(f"unknown appearance field {path!r}; {group} has {', '.join(leaves)}")
        spec = dataclasses.replace(
            spec, **{group: dataclasses.replace(sub, **{leaf: getattr(canonical_sub, leaf)})}
        )
    return spec


# --- parsing -----------------------------------------------------------------------------------


MAX_FILE_BYTES = 1_000_000
"""Largest appearance file read."""
MAX_ALIASES = 100
"""Most YAML aliases an appearance file may use (a few nested aliases expand a short file
into gigabytes of values)."""


def _excerpt(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters, for error messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _finite(x: float, where: str) -> float:
    if not np.isfinite(x):
        raise AppearanceError(f"{where}: must be a finite number, got {x}")
    return float(x)


def _parse_range(value: Any, dim: int, bounds: tuple[float, float], where: str) -> Range:
    def vec(v: Any) -> tuple[float, ...]:
        if isinstance(v, bool):
            raise AppearanceError(f"{where}: expected numbers, got {_excerpt(v)}")
        if np.isscalar(v) and isinstance(v, (int, float)):
            if dim != 1:
                raise AppearanceError(f"{where}: expected {dim} numbers, got {_excerpt(v)}")
            return (_finite(v, where),)
        if (
            isinstance(v, (list, tuple))
            and len(v) == dim
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        ):
            return tuple(_finite(x, where) for x in v)
        raise AppearanceError(
            f"{where}: expected {'a number' if dim == 1 else f'{dim} numbers'}, got {_excerpt(v)}"
        )

    if isinstance(value, Range):
        low, high = value.low, value.high
    elif isinstance(value, dict):
        extra = set(value) - {"low", "high"}
        if extra or not {"low", "high"} <= set(value):
            raise AppearanceError(
                f"{where}: a range table needs exactly 'low' and 'high', got {sorted(value)}"
            )
        low, high = vec(value["low"]), vec(value["high"])
    elif (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and (dim == 1 or all(isinstance(v, (list, tuple)) for v in value))
    ):
        low, high = vec(value[0]), vec(value[1])
    else:
        low = high = vec(value)
    if len(low) != dim or len(high) != dim:
        raise AppearanceError(f"{where}: expected {dim} components")
    if any(lo > hi for lo, hi in zip(low, high, strict=True)):
        raise AppearanceError(f"{where}: low {list(low)} is above high {list(high)}")
    lo_b, hi_b = bounds
    if min(low) < lo_b or max(high) > hi_b:
        raise AppearanceError(f"{where}: values must lie in [{lo_b}, {hi_b}], got {list(low)}..{list(high)}")
    return Range(low, high)


def _parse(cls: type, data: Any, where: str) -> Any:
    if isinstance(data, cls):
        data = to_data(data)
    if not isinstance(data, dict):
        raise AppearanceError(f"{where or 'appearance'}: expected a table of fields, got {_excerpt(data)}")
    hints = get_type_hints(cls)
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise AppearanceError(
            f"{where + '.' if where else ''}{unknown[0]}: unknown field; valid: {', '.join(names)}"
        )
    kwargs = {
        name: _parse_field(hints[name], names[name].metadata, value, f"{where}.{name}" if where else name)
        for name, value in data.items()
    }
    return dataclasses.replace(cls(), **kwargs)


def _parse_field(hint: Any, meta: Any, value: Any, here: str) -> Any:
    """One field's value, by its type: a range, a nested table, a flag, a string, a bounded
    number, names from a list of choices, or a [low, high] pair of counts."""
    if hint is Range:
        return _parse_range(value, meta["dim"], meta["bounds"], here)
    if dataclasses.is_dataclass(hint):
        return _parse(hint, value, here)
    if hint is bool:
        if not isinstance(value, bool):
            raise AppearanceError(f"{here}: expected true or false, got {_excerpt(value)}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise AppearanceError(f"{here}: expected a string, got {_excerpt(value)}")
        return value
    if hint in (int, float):
        return _parse_number(hint, meta, value, here)
    if "choices" in meta:
        return _parse_choices(meta["choices"], value, here)
    return _parse_counts(meta["bounds"], value, here)


def _parse_number(hint: type, meta: Any, value: Any, here: str) -> Any:
    if hint is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise AppearanceError(f"{here}: expected an integer, got {_excerpt(value)}")
    if hint is float and (isinstance(value, bool) or not isinstance(value, (int, float))):
        raise AppearanceError(f"{here}: expected a number, got {_excerpt(value)}")
    lo, hi = meta["bounds"]
    if not lo <= value <= hi:
        raise AppearanceError(f"{here}: must lie in [{lo}, {hi}], got {value}")
    return float(value) if hint is float else value


def _parse_choices(choices: tuple[str, ...], value: Any, here: str) -> tuple[str, ...]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items or not all(isinstance(v, str) for v in items):
        raise AppearanceError(f"{here}: expected a list of names from {', '.join(choices)}")
    bad = [v for v in items if v not in choices]
    if bad:
        raise AppearanceError(f"{here}: unknown {bad[0]!r}; valid: {', '.join(choices)}")
    return tuple(items)


def _parse_counts(bounds: tuple[int, int], value: Any, here: str) -> tuple[int, int]:
    """``(low, high)`` integer counts from an integer or a pair."""
    lo, hi = bounds
    pair = [value, value] if isinstance(value, int) and not isinstance(value, bool) else value
    if (
        not isinstance(pair, (list, tuple))
        or len(pair) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in pair)
    ):
        raise AppearanceError(f"{here}: expected an integer or [low, high] integers, got {_excerpt(value)}")
    if not lo <= pair[0] <= pair[1] <= hi:
        raise AppearanceError(f"{here}: need {lo} <= low <= high <= {hi}, got {list(pair)}")
    return int(pair[0]), int(pair[1])


def parse_appearance(data: Any) -> AppearanceSpec:
    """Build and validate a spec from plain data (a dict as read from YAML or TOML)."""
    return _parse(AppearanceSpec, data, "")


def to_data(spec: Any) -> Any:
    """Plain data (dicts, lists, numbers) that :func:`parse_appearance` reads back."""
    if isinstance(spec, Range):
        one = lambda v: v[0] if len(v) == 1 else list(v)  # noqa: E731
        return one(spec.low) if spec.fixed else {"low": one(spec.low), "high": one(spec.high)}
    if dataclasses.is_dataclass(spec):
        return {f.name: to_data(getattr(spec, f.name)) for f in dataclasses.fields(spec)}
    if isinstance(spec, tuple):
        return list(spec)
    return spec


def load_appearance(path: str | Path) -> AppearanceSpec:
    """Read a YAML (``.yaml``, ``.yml``) or TOML (``.toml``) appearance file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"appearance file not found: {path}")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise AppearanceError(f"{path}: larger than {MAX_FILE_BYTES} bytes; not an appearance file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise AppearanceError(f"{path}: not UTF-8 text ({exc.reason})") from None
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            aliases = sum(isinstance(e, yaml.AliasEvent) for e in yaml.parse(text, Loader=yaml.SafeLoader))
            if aliases > MAX_ALIASES:
                raise AppearanceError(f"{path}: {aliases} YAML aliases, at most {MAX_ALIASES}")
            data = yaml.safe_load(text)
        elif path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        else:
            raise AppearanceError(f"{path}: appearance files are .yaml, .yml or .toml")
    except (yaml.YAMLError, tomllib.TOMLDecodeError) as exc:
        raise AppearanceError(
            f"{path}: not valid {path.suffix[1:].upper()}: {_excerpt(str(exc), 200)}"
        ) from None
    if not data:
        raise AppearanceError(f"{path}: holds no fields (the canonical look is the domain sim)")
    try:
        spec = parse_appearance(data)
    except AppearanceError as exc:
        raise AppearanceError(f"{path}: {exc}") from None
    return spec if "name" in data else dataclasses.replace(spec, name=path.stem)


def dump_appearance(spec: AppearanceSpec, path: str | Path, header: str = "") -> Path:
    """Write ``spec`` as YAML or TOML (by suffix), atomically; ``header``'s lines open the file
    as comments (``# ...``, read back by neither format)."""
    from reach.io import atomic_write_text

    path = Path(path)
    data = to_data(spec)
    if path.suffix.lower() in (".yaml", ".yml"):
        text = yaml.safe_dump(data, sort_keys=False)
    elif path.suffix.lower() == ".toml":
        import tomli_w

        text = tomli_w.dumps(data)
    else:
        raise AppearanceError(f"{path}: appearance files are .yaml, .yml or .toml")
    comments = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return atomic_write_text(path, comments + text)


# --- sampling ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sampled:
    """One episode's concrete appearance."""

    colors: dict[str, np.ndarray]
    textures: dict[str, tuple[str, np.ndarray, np.ndarray, float]]
    materials: dict[str, tuple[float, float, float]]
    lights_on: int
    light_pos_offset: np.ndarray
    light_dir_offset: np.ndarray
    light_diffuse: np.ndarray
    light_ambient: np.ndarray
    light_specular: np.ndarray
    headlight: tuple[float, float]
    shadows: bool
    camera_pos_offset: np.ndarray
    camera_rot_offset: np.ndarray
    camera_fovy: float
    distractors: list[tuple[str, float, np.ndarray, np.ndarray]]
    effects: dict[str, float]
    texture_seed: int
    noise_seed: int


def sample(spec: AppearanceSpec, rng: np.random.Generator, target_xy: np.ndarray) -> Sampled:
    """Draw one episode's appearance (every draw happens whatever is fixed, but see shadows),
    in a fixed order: colours, textures, materials, lights, camera, distractors, effects."""
    colors = {f.name: getattr(spec.colors, f.name).sample(rng) for f in dataclasses.fields(spec.colors)}
    textures = {
        name: _sample_texture(getattr(spec, name), rng) for name in ("table_texture", "background_texture")
    }
    materials = {
        name: tuple(
            float(getattr(getattr(spec, name), k).sample(rng)[0])
            for k in ("specular", "shininess", "reflectance")
        )
        for name in ("arm_material", "table_material", "background_material")
    }
    lights = _sample_lights(spec.lighting, rng)
    cam = spec.camera
    cam_pos, cam_rot, fovy = (
        cam.pos_offset.sample(rng),
        cam.rot_offset.sample(rng),
        float(cam.fovy.sample(rng)[0]),
    )
    distractors = _sample_distractors(spec.distractors, rng, target_xy)
    effects = {
        f.name: float(getattr(spec.effects, f.name).sample(rng)[0]) for f in dataclasses.fields(spec.effects)
    }
    texture_seed, noise_seed = (int(s) for s in rng.integers(2**63, size=2))
    # Drawn last and only for a chance strictly between 0 and 1, so that specs without one
    # sample exactly the episodes they sampled before the field existed.
    shadows = spec.needs_shadows()
    if shadows and spec.lighting.shadow_chance < 1:
        shadows = bool(rng.random() < spec.lighting.shadow_chance)
    return Sampled(
        colors=colors,
        textures=textures,
        materials=materials,
        **lights,
        shadows=shadows,
        camera_pos_offset=cam_pos,
        camera_rot_offset=cam_rot,
        camera_fovy=fovy,
        distractors=distractors,
        effects=effects,
        texture_seed=texture_seed,
        noise_seed=noise_seed,
    )


def _sample_texture(t: TextureSpec, rng: np.random.Generator) -> tuple[str, np.ndarray, np.ndarray, float]:
    kind = t.kinds[int(rng.integers(len(t.kinds)))]
    return kind, t.color1.sample(rng), t.color2.sample(rng), float(t.scale.sample(rng)[0])


def _sample_lights(lt: LightingSpec, rng: np.random.Generator) -> dict[str, Any]:
    """The lights' fields of :class:`Sampled`: how many are on, every light's offsets, the
    colours and the headlight."""
    lights_on = int(rng.integers(lt.count[0], lt.count[1] + 1))
    light_pos = np.stack([lt.pos_offset.sample(rng) for _ in range(MAX_LIGHTS)])
    light_dir = np.stack([lt.dir_offset.sample(rng) for _ in range(MAX_LIGHTS)])
    diffuse, ambient, specular = lt.diffuse.sample(rng), lt.ambient.sample(rng), lt.specular.sample(rng)
    headlight = (float(lt.headlight_ambient.sample(rng)[0]), float(lt.headlight_diffuse.sample(rng)[0]))
    return {
        "lights_on": lights_on,
        "light_pos_offset": light_pos,
        "light_dir_offset": light_dir,
        "light_diffuse": diffuse,
        "light_ambient": ambient,
        "light_specular": specular,
        "headlight": headlight,
    }


def _sample_distractors(
    ds: DistractorSpec, rng: np.random.Generator, target_xy: np.ndarray
) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """The episode's distractors: all :data:`MAX_DISTRACTORS` are drawn (so the count does
    not shift later draws), the first ``count`` kept, each placed away from the target."""
    n_distractors = int(rng.integers(ds.count[0], ds.count[1] + 1))
    distractors = []
    for _ in range(MAX_DISTRACTORS):
        shape = ds.shapes[int(rng.integers(len(ds.shapes)))]
        size = float(ds.size.sample(rng)[0])
        color = ds.color.sample(rng)
        for _ in range(100):  # a spot on the table away from the target
            xy = rng.uniform(-0.95, 0.95, size=2)
            if np.linalg.norm(xy - target_xy) >= ds.clearance + size:
                break
        distractors.append((shape, size, xy, color))
    return distractors[:n_distractors]
