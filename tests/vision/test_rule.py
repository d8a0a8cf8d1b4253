"""Tier 1-2: the solvability rule (:mod:`reach.vision.rule`) and the fixed-room generators.

Every generated room meets the rule; a drawn room that breaks it is drawn again; a spec in
which no room can meet it is refused in one line; no bound of the rule is a value an
evaluation room uses (a bound chosen to let a known room through would be).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach.sim import make_env
from reach.vision import rule
from reach.vision.appearance import (
    AppearanceSpec,
    ColorsSpec,
    DistractorSpec,
    LightingSpec,
    dump_appearance,
    fixed,
    sample,
    span,
)
from reach.vision.domains import appearance_of
from reach.vision.rooms import rule_breaks
from reach.vision.rule import (
    MIN_TARGET_DELTA_E,
    Contrast,
    RuleError,
    colour_breaks,
    delta_e,
    disc_mask,
    noise_sigma,
    target_contrast,
)
from reach.vision.textures import HELD_OUT_KINDS, VALIDATION_KINDS
from reach.vision.unseen import UNSEEN
from reach.vision.validation import VALIDATION

RED, ORANGE_RED, BLUE = (0.9, 0.12, 0.10), (0.92, 0.16, 0.12), (0.1, 0.2, 0.9)


def _sampled(spec: AppearanceSpec, seed: int = 0):
    return sample(spec, np.random.default_rng(seed), np.zeros(2))


def test_delta_e_of_known_colours() -> None:
    # CIELAB of sRGB white is L 100, a 0, b 0; of black L 0: their distance is 100.
    assert delta_e(np.ones(3), np.zeros(3)) == pytest.approx(100.0, abs=0.01)
    assert delta_e(np.array(RED), np.array(RED)) == 0.0
    assert (
        delta_e(np.array(RED), np.array(ORANGE_RED))
        < MIN_TARGET_DELTA_E
        < delta_e(np.array(RED), np.array(BLUE))
    )


def test_an_arm_part_or_distractor_of_the_target_colour_breaks_the_rule() -> None:
    plain = AppearanceSpec(colors=ColorsSpec(target=fixed(*RED)))
    assert colour_breaks(_sampled(plain)) == []
    arm = AppearanceSpec(colors=ColorsSpec(target=fixed(*RED), link2=fixed(*ORANGE_RED)))
    assert [b.split(" within")[0] for b in colour_breaks(_sampled(arm))] == ["link2"]
    clutter = dataclasses.replace(
        plain, distractors=DistractorSpec(count=(1, 1), shapes=("cylinder",), color=fixed(*ORANGE_RED))
    )
    assert colour_breaks(_sampled(clutter))[0].startswith("a distractor within")


def test_a_strong_colour_cast_breaks_the_rule_and_a_grey_light_does_not() -> None:
    cast = AppearanceSpec(
        lighting=LightingSpec(
            diffuse=fixed(0.9, 0.1, 0.1), headlight_ambient=fixed(0.0), headlight_diffuse=fixed(0.0)
        )
    )
    assert colour_breaks(_sampled(cast)) == ["light cast 9.0x"]
    assert colour_breaks(_sampled(AppearanceSpec())) == []


def test_noise_and_contrast_by_hand() -> None:
    effects = {"gaussian_noise": 4.0, "shot_noise": 0.0}
    assert noise_sigma(effects, 0.5) == pytest.approx(np.sqrt(16 + rule.NOISE_FLOOR**2))
    # shot noise: sqrt(level * 0.02 * strength) of full scale
    assert noise_sigma({"gaussian_noise": 0.0, "shot_noise": 0.5}, 0.4) == pytest.approx(
        np.sqrt((np.sqrt(0.4 * 0.01) * 255) ** 2 + rule.NOISE_FLOOR**2)
    )
    a = np.zeros((4, 4, 3), np.uint8)
    b = a.copy()
    a[1:3, 1:3] = (30, 10, 0)
    disc = np.zeros((4, 4), bool)
    disc[1:3, 1:3] = True
    c = target_contrast(a, b, disc, {"gaussian_noise": 0.0, "shot_noise": 0.0})
    assert (c.contrast, c.pixels) == (30.0, 4)
    assert c.ok  # 30 >= 3 x the 2-level floor
    assert not Contrast(5.0, 2.0, 4).ok and not Contrast(50.0, 2.0, 0).ok
    assert disc_mask(8, np.array([4.0, 4.0]), 1.5).sum() == 4  # radius 1: the four centres at 0.71


def test_no_bound_of_the_rule_is_a_value_an_evaluation_room_uses() -> None:
    from tests.vision.test_broad import EVALUATION_ROOMS, _values_by_path

    used = set()
    for room in EVALUATION_ROOMS:
        for values in _values_by_path(appearance_of(room)).values():
            used |= values
    bounds = (rule.MIN_TARGET_DELTA_E, rule.MAX_LIGHT_CAST, rule.CONTRAST_MULTIPLE, rule.NOISE_FLOOR)
    assert not set(bounds) & used


def test_a_room_that_breaks_the_rule_is_drawn_again(tmp_path) -> None:
    """A crafted appearance file: its target colour is drawn from a range about the first
    link's colour, so some draws break the rule; every room the env shows meets it."""
    spec = AppearanceSpec(
        name="crafted",
        colors=ColorsSpec(link1=fixed(*RED), target=span((0.5, 0.0, 0.0), (1.0, 0.3, 1.0))),
        solvable=True,
    )
    path = dump_appearance(spec, tmp_path / "crafted.yaml")
    env = make_env("reach-3dof", domain=str(path))
    renderer = env.unwrapped._renderer
    drawn_again = 0
    for seed in range(12):
        env.reset(seed=seed)
        assert colour_breaks(renderer.sampled) == []
        drawn_again += renderer.redraws
    assert drawn_again > 0  # the crafted file does break the rule in some draws
    env.close()


def test_a_spec_no_room_of_which_meets_the_rule_is_refused_in_one_line() -> None:
    spec = AppearanceSpec(colors=ColorsSpec(link1=fixed(*RED), target=fixed(*RED)), solvable=True)
    with pytest.raises(
        RuleError, match=r"no room of 1000 drawn meets the solvability rule; most broken: link1"
    ) as e:
        rule.draw_solvable(lambda: _sampled(spec), None, "crafted")
    assert "\n" not in str(e.value)


def test_every_training_room_an_env_shows_meets_the_rule() -> None:
    env = make_env("reach-3dof", domain="randomized-broad")
    renderer = env.unwrapped._renderer
    for seed in range(8):
        env.reset(seed=seed)
        assert colour_breaks(renderer.sampled) == []
    env.close()


def test_every_unseen_and_validation_room_meets_the_rule_and_keeps_its_own_textures() -> None:
    for rooms, kinds in ((UNSEEN, HELD_OUT_KINDS), (VALIDATION, VALIDATION_KINDS)):
        for name, room in rooms.items():
            assert rule_breaks(room) == [], name
            assert set(room.table_texture.kinds) | set(room.background_texture.kinds) <= set(kinds), name
    assert len(VALIDATION) >= 10
    assert not set(HELD_OUT_KINDS) & set(VALIDATION_KINDS)


def test_the_target_colour_reaches_info_in_training_rooms_and_evaluation_rooms() -> None:
    from reach.vision.presets import REALISTIC

    env = make_env("reach-3dof", domain="randomized-broad")
    _, info = env.reset(seed=3)
    np.testing.assert_allclose(
        info["target_color"], env.unwrapped._renderer.sampled.colors["target"], atol=1e-6
    )
    _, _, _, _, after = env.step(0)
    np.testing.assert_allclose(after["target_color"], info["target_color"])  # one room per episode
    assert (info["step"], after["step"]) == (0, 1)
    env.close()
    env = make_env("reach-3dof", domain="realistic")
    _, info = env.reset(seed=3)
    np.testing.assert_allclose(info["target_color"], REALISTIC.colors.target.low, atol=1e-6)
    env.close()
    env = make_env("reach-3dof", domain="readings:realistic")
    _, info = env.reset(seed=3)
    np.testing.assert_allclose(info["target_color"], REALISTIC.colors.target.low, atol=1e-6)
    env.close()
