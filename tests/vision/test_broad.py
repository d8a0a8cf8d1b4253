"""Tier 1-2: the sim-to-real training rooms (``randomized-broad``) and the unseen test rooms.

The training distribution must be defined without looking at any room it is judged on:
no range of ``randomized-broad`` may end on a value that an evaluation room uses (a range
grown to cover a known room ends there), its module must not import the presets, and the
unseen rooms draw from textures and photographs training never shows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from reach.vision import broad, photos
from reach.vision.appearance import AppearanceSpec, Range, sample
from reach.vision.broad import BROAD, TRAINING_KINDS
from reach.vision.domains import appearance_of
from reach.vision.textures import HELD_OUT_KINDS, make_texture
from reach.vision.unseen import UNSEEN, UNSEEN_ROOMS

EVALUATION_ROOMS = ("realistic", "dim-room", "moved-camera", *UNSEEN)


def _ranges(spec: object, path: str = "") -> Iterator[tuple[str, Range, tuple[float, float]]]:
    """Every range of a spec with its field path and its field's physical bounds."""
    for f in dataclasses.fields(spec):
        value = getattr(spec, f.name)
        where = f"{path}{f.name}"
        if isinstance(value, Range):
            yield where, value, f.metadata.get("bounds", (-np.inf, np.inf))
        elif dataclasses.is_dataclass(value):
            yield from _ranges(value, where + ".")


def _values_by_path(spec: AppearanceSpec) -> dict[str, set[float]]:
    """Every value a spec's ranges start or end on, by field path and component."""
    out: dict[str, set[float]] = {}
    for where, r, _ in _ranges(spec):
        for i, values in enumerate(zip(r.low, r.high, strict=True)):
            out.setdefault(f"{where}[{i}]", set()).update(round(v, 9) for v in values)
    return out


def test_no_broad_range_ends_on_a_value_an_evaluation_room_uses() -> None:
    used: dict[str, set[float]] = {}
    for room in EVALUATION_ROOMS:
        for where, values in _values_by_path(appearance_of(room)).items():
            used.setdefault(where, set()).update(values)
    checked = 0
    for where, r, (lo, hi) in _ranges(BROAD):
        for i, ends in enumerate(zip(r.low, r.high, strict=True)):
            for v in ends:
                if lo < v < hi:  # an end set by the field's physical bounds says nothing
                    checked += 1
                    used_here = used.get(f"{where}[{i}]", set())
                    assert round(v, 9) not in used_here, f"{where}[{i}] ends on {v}, a value of an eval room"
    assert checked > 40


def test_broad_ranges_are_set_by_hand_not_computed_from_a_room() -> None:
    """Every end inside its field's bounds is a round number (two decimals at most): a range
    computed to cover a room, as ``randomized-wide``'s hull of ``realistic`` plus a margin,
    ends on values no one would set by hand."""
    from reach.vision.presets import RANDOMIZED_WIDE

    def computed(spec: AppearanceSpec) -> list[tuple[str, float]]:
        return [
            (where, v)
            for where, r, (lo, hi) in _ranges(spec)
            for v in (*r.low, *r.high)
            if lo < v < hi and abs(v * 100 - round(v * 100)) > 1e-6
        ]

    assert computed(BROAD) == []
    assert len(computed(RANDOMIZED_WIDE)) > 10  # the check sees a derived preset


def test_broad_module_reads_no_evaluation_room() -> None:
    source = Path(broad.__file__).read_text()
    for name in ("presets", "REALISTIC", "DIM_ROOM", "MOVED_CAMERA", "unseen", "_cover"):
        assert f"import {name}" not in source and f"{name}," not in source.split('"""', 2)[2]


def test_broad_covers_the_whole_colour_space_and_never_draws_held_out_textures() -> None:
    for where, r, _ in _ranges(BROAD.colors):
        assert r.low == (0.0, 0.0, 0.0) and r.high == (1.0, 1.0, 1.0), where
    assert not set(TRAINING_KINDS) & set(HELD_OUT_KINDS)
    assert "wood" not in TRAINING_KINDS
    assert not set(photos.TRAINING_PHOTOS) & set(photos.HELD_OUT_PHOTOS)
    for room in UNSEEN.values():
        assert set(room.table_texture.kinds) <= set(HELD_OUT_KINDS)
        assert set(room.background_texture.kinds) <= set(HELD_OUT_KINDS)


def test_a_run_of_broad_rooms_draws_over_a_thousand_distinct_textures() -> None:
    rng = np.random.default_rng(0)
    drawn = set()
    for _ in range(700):
        s = sample(BROAD, rng, np.zeros(2))
        for kind, c1, c2, scale in s.textures.values():
            key = (kind, *np.round(c1, 6)) if kind == "solid" else (kind, *np.round(c1, 6), *np.round(c2, 6))
            drawn.add((*key, round(scale, 6), s.texture_seed))
    assert len(drawn) >= 1000


@pytest.mark.parametrize("name", photos.TRAINING_PHOTOS[:3] + photos.HELD_OUT_PHOTOS[:2])
def test_bundled_photographs_load_as_rgb_in_the_unit_range(name: str) -> None:
    image = photos.load_photo(name)
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.float32
    assert image.min() >= 0.0 and image.max() <= 1.0 and image.std() > 0.02


def test_photo_textures_differ_per_draw_and_held_out_kinds_render() -> None:
    rng = np.random.default_rng(1)
    white, black = np.ones(3), np.zeros(3)
    a = make_texture("photo", (32, 32), white, black, 0.2, rng)
    b = make_texture("photo", (32, 32), white, black, 0.2, rng)
    assert a.shape == (32, 32, 3) and not np.array_equal(a, b)
    for kind in HELD_OUT_KINDS:
        t = make_texture(kind, (32, 32), white, black, 0.2, rng)
        assert t.shape == (32, 32, 3) and t.std() > 0


def test_the_unseen_suite_is_fixed_and_has_twenty_rooms() -> None:
    from reach.vision.unseen import unseen_room

    assert len(UNSEEN) == UNSEEN_ROOMS >= 20
    assert unseen_room(3) == unseen_room(3)
    assert len({room.colors for room in UNSEEN.values()}) == UNSEEN_ROOMS
    with pytest.raises(ValueError, match="unseen room"):
        unseen_room(UNSEEN_ROOMS)
