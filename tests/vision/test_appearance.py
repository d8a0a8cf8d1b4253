"""Appearance specs: files round-trip, bad ones are refused naming the field, and the
realistic preset lies outside what randomized samples."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from reach.vision.appearance import (
    AppearanceError,
    AppearanceSpec,
    Range,
    appearance_groups,
    dump_appearance,
    load_appearance,
    parse_appearance,
    sample,
    to_data,
    with_canonical,
)
from reach.vision.presets import CANONICAL, PRESETS, RANDOMIZED, RANDOMIZED_WIDE, REALISTIC


@pytest.mark.parametrize("suffix", [".yaml", ".toml"])
@pytest.mark.parametrize("name", ["sim", *PRESETS])
def test_presets_round_trip_through_files(tmp_path: Path, name: str, suffix: str) -> None:
    spec = CANONICAL if name == "sim" else PRESETS[name]
    path = dump_appearance(spec, tmp_path / f"a{suffix}", header="written by a test\nsecond line")
    assert path.read_text().startswith("# written by a test\n# second line\n")
    assert load_appearance(path) == spec


def test_partial_file_keeps_defaults_and_takes_name_from_file(tmp_path: Path) -> None:
    path = tmp_path / "my-room.yaml"
    path.write_text("effects:\n  blur: [0.5, 1.5]\n  jpeg_quality: 40\nlighting: {count: [1, 3]}\n")
    spec = load_appearance(path)
    assert spec.name == "my-room"
    assert spec.effects.blur == Range((0.5,), (1.5,)) and spec.effects.jpeg_quality.fixed
    assert spec.lighting.count == (1, 3)
    assert spec.colors == CANONICAL.colors


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("colors: {lnk1: [1, 0, 0]}", "colors.lnk1: unknown field; valid: link1"),
        ("colors: {link1: [1, 0]}", "colors.link1: expected 3 numbers"),
        ("colors: {link1: [1.5, 0, 0]}", r"colors.link1: values must lie in \[0.0, 1.0\]"),
        ("effects: {blur: [2, 1]}", "effects.blur: low .* is above high"),
        ("effects: {blur: fuzzy}", "effects.blur: expected a number"),
        ("lighting: {count: [0, 7]}", r"lighting.count: need 0 <= low <= high <= 3"),
        ("lighting: {shadows: 1}", "lighting.shadows: expected true or false"),
        ("table_texture: {kinds: [zigzag]}", "table_texture.kinds: unknown 'zigzag'; valid: solid"),
        ("camera: {fovy: {low: 40}}", "camera.fovy: a range table needs exactly 'low' and 'high'"),
        ("distractors: {clearance: 9}", r"distractors.clearance: must lie in \[0.0, 1.0\]"),
        ("sky: blue", "sky: unknown field"),
        ("- 1\n- 2", "expected a table of fields"),
    ],
)
def test_bad_files_are_refused_naming_the_field(tmp_path: Path, text: str, field: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(AppearanceError, match=field):
        load_appearance(path)


def test_bad_toml_syntax_and_suffix_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("effects = [")
    with pytest.raises(AppearanceError, match="not valid TOML"):
        load_appearance(bad)
    other = tmp_path / "a.json"
    other.write_text("{}")
    with pytest.raises(AppearanceError, match=r"\.yaml, \.yml or \.toml"):
        load_appearance(other)
    with pytest.raises(FileNotFoundError, match=r"nothing\.yaml"):
        load_appearance(tmp_path / "nothing.yaml")


def _leaves(spec: object, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for f in dataclasses.fields(spec):
        value = getattr(spec, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, Range):
            out.update(_leaves(value, path + "."))
        else:
            out[path] = value
    return out


# Fields where realistic cannot lie outside randomized, and why.
NOT_COMPARED = {
    "name": "a label",
    "distractors.shapes": "both draw from every shape",
    "distractors.clearance": "a placement rule, not an appearance",
    "arm_material.reflectance": "MuJoCo draws reflections on planes and boxes, not capsules",
    "lighting.shadow_chance": "read only with shadows on, which randomized never has",
    "lighting.shadow_size": "a render setting (the shadow map's resolution), not a value of the room",
    "camera.keep_in_view": "a sampling rule, not a value of the room",
    "solvable": "a sampling rule (the solvability rule), not a value of the room",
}


def test_realistic_lies_outside_randomized_field_by_field() -> None:
    rand, real = _leaves(RANDOMIZED), _leaves(REALISTIC)
    assert rand.keys() == real.keys()
    for path, r in rand.items():
        if path in NOT_COMPARED:
            continue
        v = real[path]
        if isinstance(r, Range):
            assert v.fixed, f"{path}: realistic is a fixed preset"
            assert not r.contains(np.array(v.low)), f"{path}: realistic {v.low} inside randomized"
        elif path.endswith("kinds"):
            assert not set(v) & set(r), f"{path}: realistic kinds {v} overlap randomized"
        elif path.endswith("count"):
            assert not r[0] <= v[0] <= r[1], f"{path}: realistic count {v} inside randomized {r}"
        else:
            assert v != r, f"{path}: realistic equals randomized ({v})"


def test_randomized_wide_takes_in_randomized_and_realistic_field_by_field() -> None:
    wide, rand, real = _leaves(RANDOMIZED_WIDE), _leaves(RANDOMIZED), _leaves(REALISTIC)
    assert wide.keys() == rand.keys() == real.keys()
    for path, w in wide.items():
        if path in NOT_COMPARED or path == "effects.jpeg_quality":
            continue
        r, v = rand[path], real[path]
        if isinstance(w, Range):
            for end in (r.low, r.high):
                assert w.contains(np.array(end)), f"{path}: randomized {end} outside {w}"
            assert w.contains(np.array(v.low)), f"{path}: realistic {v.low} outside {w}"
        elif path.endswith("kinds"):
            assert set(r) | set(v) <= set(w), f"{path}: {w} lacks some of {r} and {v}"
        elif path.endswith("count"):
            assert w[0] <= min(r[0], v[0]) and max(r[1], v[1]) <= w[1], f"{path}: {w}"
        elif path == "lighting.shadows":
            assert w is True
    # JPEG: off in randomized, quality 50 in realistic; wide compresses at 40 to 100.
    assert RANDOMIZED_WIDE.effects.jpeg_quality.contains(50.0)
    assert not RANDOMIZED_WIDE.effects.jpeg_quality.contains(10.0)
    # Shadows fall in about half the episodes; realistic's stay on.
    cast = [sample(RANDOMIZED_WIDE, np.random.default_rng(i), np.zeros(2)).shadows for i in range(200)]
    assert 70 < sum(cast) < 130
    assert all(sample(REALISTIC, np.random.default_rng(i), np.zeros(2)).shadows for i in range(5))


def test_shadow_chance_draw_leaves_every_other_field_and_the_generator_alone() -> None:
    """Specs without a chance strictly between 0 and 1 sample what they did before it."""
    off = dataclasses.replace(REALISTIC, lighting=dataclasses.replace(REALISTIC.lighting, shadows=False))
    half = dataclasses.replace(REALISTIC, lighting=dataclasses.replace(REALISTIC.lighting, shadow_chance=0.5))
    rngs = [np.random.default_rng(7) for _ in range(3)]
    specs = (REALISTIC, off, half)
    on, no, mid = (sample(spec, rng, np.zeros(2)) for spec, rng in zip(specs, rngs, strict=True))
    assert on.shadows and not no.shadows
    assert to_data_equal(dataclasses.replace(on, shadows=False), no)
    assert to_data_equal(dataclasses.replace(mid, shadows=False), no)
    assert rngs[0].random() == rngs[1].random()  # on and off consumed the same draws
    assert not off.needs_shadows() and half.needs_shadows()
    no_chance = dataclasses.replace(REALISTIC.lighting, shadow_chance=0.0)
    never = dataclasses.replace(REALISTIC, lighting=no_chance)
    assert not never.needs_shadows() and not sample(never, np.random.default_rng(7), np.zeros(2)).shadows


def test_sampling_is_seeded_and_covers_the_ranges() -> None:
    a = sample(RANDOMIZED, np.random.default_rng(3), np.zeros(2))
    b = sample(RANDOMIZED, np.random.default_rng(3), np.zeros(2))
    c = sample(RANDOMIZED, np.random.default_rng(4), np.zeros(2))
    assert to_data_equal(a, b) and not to_data_equal(a, c)
    for _ in range(50):
        s = sample(RANDOMIZED, np.random.default_rng(_), np.array([0.3, 0.3]))
        assert RANDOMIZED.colors.target.contains(s.colors["target"])
        assert 1 <= s.lights_on <= 2 and len(s.distractors) <= 3
        for _, size, xy, _ in s.distractors:
            assert np.linalg.norm(xy - np.array([0.3, 0.3])) >= RANDOMIZED.distractors.clearance + size


def to_data_equal(a: object, b: object) -> bool:
    return repr(a) == repr(b)


def test_parse_accepts_ranges_as_tables_and_pairs() -> None:
    spec = parse_appearance(
        {
            "camera": {"fovy": {"low": 45, "high": 55}},
            "colors": {"target": [[0.8, 0, 0], [1, 0.2, 0.2]]},
        }
    )
    assert spec.camera.fovy == Range((45.0,), (55.0,))
    assert spec.colors.target == Range((0.8, 0.0, 0.0), (1.0, 0.2, 0.2))
    assert parse_appearance(to_data(spec)) == spec
    assert parse_appearance({}) == AppearanceSpec()


def test_with_canonical_sets_back_a_group_or_one_field_and_nothing_else() -> None:
    group = with_canonical(REALISTIC, ["lighting"])
    assert group.lighting == CANONICAL.lighting
    leaf = with_canonical(REALISTIC, ["lighting.headlight_ambient", "camera"])
    assert leaf.lighting.headlight_ambient == CANONICAL.lighting.headlight_ambient
    assert leaf.lighting.diffuse == REALISTIC.lighting.diffuse
    assert leaf.camera == CANONICAL.camera
    for spec in (group, leaf):
        changed = {
            f.name for f in dataclasses.fields(spec) if getattr(spec, f.name) != getattr(REALISTIC, f.name)
        }
        assert changed == ({"lighting"} if spec is group else {"lighting", "camera"})
    everything = appearance_groups()
    assert dataclasses.replace(with_canonical(REALISTIC, everything), name="sim") == CANONICAL


@pytest.mark.parametrize(
    ("field", "match"),
    [("light", "unknown appearance field 'light'; valid: colors"), ("lighting.glow", "lighting has count")],
)
def test_with_canonical_refuses_unknown_fields_naming_them(field: str, match: str) -> None:
    with pytest.raises(AppearanceError, match=match):
        with_canonical(REALISTIC, [field])


def test_the_lit_room_file_is_what_its_script_writes_and_draws_near_realistic() -> None:
    root = Path(__file__).resolve().parents[2]
    spec_of = importlib.util.spec_from_file_location("make_room", root / "scripts" / "make_room_wide_lit.py")
    script = importlib.util.module_from_spec(spec_of)  # type: ignore[arg-type]
    spec_of.loader.exec_module(script)  # type: ignore[union-attr]
    written = load_appearance(root / "docs" / "rooms" / "randomized-wide-lit.yaml")
    assert written == script.wide_lit(), "docs/rooms/randomized-wide-lit.yaml is stale: run the script"
    assert dataclasses.replace(written, lighting=RANDOMIZED_WIDE.lighting, name="x") == dataclasses.replace(
        RANDOMIZED_WIDE, name="x"
    ), "only the lighting differs from randomized-wide"
    for f in dataclasses.fields(written.lighting):
        lit, wide = getattr(written.lighting, f.name), getattr(RANDOMIZED_WIDE.lighting, f.name)
        if isinstance(lit, Range):
            real = np.array(getattr(REALISTIC.lighting, f.name).low)
            assert lit.contains(real), f.name
            assert wide.contains(np.array(lit.low)) and wide.contains(np.array(lit.high)), f.name
            width = np.array(wide.high) - np.array(wide.low)
            assert np.all(np.array(lit.high) - np.array(lit.low) <= 0.3 * width + 1e-4), f.name
