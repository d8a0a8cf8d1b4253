"""Tier 2-3: labelled frames for the sim-to-real pipeline: labels that line up with the
images, the same frames for any number of workers, DAgger's student-driven frames labelled
by the teacher, and the supervised fit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.agents.perception import PerceptionConfig, PerceptionNet, state_errors
from reach.agents.student import StudentPolicy
from reach.agents.teachers import make_teacher
from reach.agents.transfer import TransferConfig, network_arguments
from reach.sim import get_task
from reach.training.fit import FitConfig, FitStoppedError, fit
from reach.training.supervised import Frames, collect_frames, episode_seeds_for
from reach.vision.presets import CANONICAL

SIM = {"action_mode": "discrete", "domain": "sim", "image_size": 64}


def _frames(**kw: object) -> Frames:
    args = {"frames": 4, "explore": 0.2, "rng_seed": 3, "workers": 1, **kw}
    return collect_frames("reach-3dof", SIM, episode_seeds_for(0, 4, 1), **args)


def test_each_frames_labels_reproject_onto_its_pixels() -> None:
    frames = _frames()
    assert len(frames) == 16 and frames.images.dtype == np.uint8
    assert frames.pixels.shape == (16, 5, 2) and frames.states.shape == (16, 10)
    target = np.round(np.array(CANONICAL.colors.target.low) * 255)
    tip = np.round(np.array(CANONICAL.colors.link3.low) * 255)
    for image, px in zip(frames.images, frames.pixels, strict=True):
        # the target centre's pixel shows the target's red unless the arm covers it
        x, y = np.floor(px[4]).astype(int)
        ax, ay = np.floor(px[3]).astype(int)
        if np.hypot(x - ax, y - ay) > 4:
            assert np.abs(image[y, x].astype(float) - target).max() < 60
        # the fingertip's pixel shows the third link's yellow (shaded)
        assert np.abs(image[ay, ax].astype(float) - tip).max() < 90
        # and the base sits where the arm is mounted: the image centre
        np.testing.assert_allclose(px[0], [32, 32], atol=0.5)


def test_frames_are_the_same_for_any_number_of_workers() -> None:
    one, two = _frames(workers=1), _frames(workers=2)
    np.testing.assert_array_equal(one.images, two.images)
    np.testing.assert_array_equal(one.states, two.states)
    np.testing.assert_array_equal(one.actions, two.actions)
    np.testing.assert_array_equal(one.episode, two.episode)


def test_teacher_frames_are_labelled_with_the_teachers_action_on_the_true_state() -> None:
    frames = _frames()
    teacher = make_teacher(get_task("reach-3dof").config, "discrete")
    np.testing.assert_array_equal(frames.actions, teacher.act(frames.states))


def test_dagger_frames_are_the_students_states_with_the_teachers_labels() -> None:
    torch.manual_seed(0)
    arguments = network_arguments(64, 3, TransferConfig())
    student = StudentPolicy.from_state(arguments, _random_network(arguments).state_dict())
    driven = _frames(student=(arguments, student.net.state_dict()), beta=0.0, explore=0.0)
    teacher = make_teacher(get_task("reach-3dof").config, "discrete")
    np.testing.assert_array_equal(driven.actions, teacher.act(driven.states))  # the teacher's labels
    # ... on the states the student visited: its images are those its own policy acts on,
    # not the teacher's episodes (an untrained student does not reach the targets)
    teacher_led = _frames(explore=0.0)
    assert not np.array_equal(driven.states, teacher_led.states)
    assert teacher_led.success.all() and not driven.success.all()
    # aggregation keeps both, the episodes of the second numbered after the first's
    both = teacher_led.extend(driven)
    assert len(both) == len(teacher_led) + len(driven)
    assert both.episode.max() == teacher_led.episode.max() + 1 + driven.episode.max()


def _random_network(arguments: dict) -> PerceptionNet:
    cfg = PerceptionConfig(
        **{**arguments["perception"], "channels": tuple(arguments["perception"]["channels"])}
    )
    return PerceptionNet(64, 3, cfg, arguments["actions"])


def test_the_fit_learns_the_state_of_frames_it_sees() -> None:
    torch.manual_seed(0)
    frames = _frames()
    net = PerceptionNet(64, 3, PerceptionConfig(channels=(8, 16), keypoints=8, hidden=32), 9)
    before = state_errors(net.estimate(frames.images), frames.states, 3)["target_m"].mean()
    losses = fit(
        net, frames, FitConfig(updates=150, batch_size=16, learning_rate=3e-3, shift_pad=0, jitter=0.0), 0
    )
    after = state_errors(net.estimate(frames.images), frames.states, 3)["target_m"].mean()
    assert set(losses) == {"state", "keypoints", "heatmap", "action"}
    assert after < 0.5 * before


def test_a_fit_stopped_between_batches_resumes_to_the_uninterrupted_weights() -> None:
    frames = _frames()
    cfg = FitConfig(updates=12, batch_size=4)

    def net() -> PerceptionNet:
        torch.manual_seed(0)
        return PerceptionNet(64, 3, PerceptionConfig(channels=(8, 16), keypoints=8, hidden=32), 9)

    whole = net()
    fit(whole, frames, cfg, 3)
    stopped = net()
    with pytest.raises(FitStoppedError) as info:
        fit(stopped, frames, cfg, 3, stop=lambda: True)
    state = info.value.state
    assert state["done"] == 1
    for _ in range(3):  # stopped again and again, resumed each time
        with pytest.raises(FitStoppedError) as info:
            fit(stopped, frames, cfg, 3, stop=lambda: True, resume=state)
        assert info.value.state["done"] == state["done"] + 1
        state = info.value.state
    fit(stopped, frames, cfg, 3, resume=state)
    for a, b in zip(whole.state_dict().values(), stopped.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_perception_refuses_images_too_small_and_bad_shapes() -> None:
    with pytest.raises(ValueError, match="image_size: 16 is too small"):
        PerceptionNet(16, 3, PerceptionConfig())
    with pytest.raises(ValueError, match="channels: two positive widths"):
        PerceptionConfig(channels=(8, 0)).validate()
    with pytest.raises(ValueError, match="keypoints: at least 5"):
        PerceptionConfig(keypoints=3).validate()


def test_labelled_frames_carry_each_rooms_target_colour() -> None:
    from reach.training.supervised import collect_frames

    env = {"action_mode": "discrete", "domain": "randomized-broad", "image_size": 64}
    frames = collect_frames("reach-3dof", env, [11, 12, 13], 3, 0.2, 0, 1)
    assert frames.colors.shape == (len(frames), 3)
    for e in range(3):
        mine = frames.colors[frames.episode == e]
        assert np.all(mine == mine[0])  # one room, one colour, per episode
    assert len({tuple(c) for c in frames.colors}) == 3
