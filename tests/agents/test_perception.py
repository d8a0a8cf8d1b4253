"""Tier 1-2: the perception module's geometry: keypoint units and pixels, the heatmap loss,
and lifting keypoints to the arm's state (sim labels give the true state back; a moved,
turned or zoomed camera changes nothing the controller needs)."""

from __future__ import annotations

import numpy as np
import torch

from reach.agents.modular import CameraRegistration
from reach.agents.perception import (
    PerceptionConfig,
    PerceptionNet,
    heatmap_loss,
    lift_keypoints,
    similarity,
    state_errors,
    target_depth_ratio,
)
from reach.sim import get_task
from reach.training.supervised import collect_frames, episode_seeds_for

LINKS = get_task("reach-3dof").config.link_lengths


def _sim_frames(domain: str = "sim"):
    env = {"action_mode": "discrete", "domain": domain, "image_size": 64}
    return collect_frames(
        "reach-3dof", env, episode_seeds_for(5, 6, 1), frames=3, explore=0.3, rng_seed=1, workers=1
    )


def test_keypoint_units_and_pixels_are_inverse() -> None:
    net = PerceptionNet(64, 3, PerceptionConfig(channels=(8, 8), keypoints=6, hidden=8))
    pixels = torch.tensor([[[0.5, 0.5], [32.0, 17.25], [63.5, 63.5]]])
    np.testing.assert_allclose(net.to_pixels(net.to_keypoint_units(pixels)), pixels.numpy(), atol=1e-5)


def test_the_heatmap_loss_is_least_for_maps_peaked_on_the_labels() -> None:
    net = PerceptionNet(64, 3, PerceptionConfig(channels=(8, 8), keypoints=6, hidden=8))
    h = net.map_size
    pixels = torch.tensor([[[10.0, 20.0], [30.0, 30.0], [40.0, 12.0], [50.0, 50.0], [5.0, 60.0]]])
    right = torch.full((1, 6, h, h), -20.0)
    wrong = right.clone()
    cell = 64 / h
    for k, (x, y) in enumerate(pixels[0].numpy()):
        right[0, k, int(y / cell), int(x / cell)] = 20.0
        wrong[0, k, int(y / cell), (int(x / cell) + 5) % h] = 20.0
    assert heatmap_loss(net, right, pixels) < heatmap_loss(net, wrong, pixels) - 1.0


def test_lifting_the_sim_labels_gives_the_true_state() -> None:
    frames = _sim_frames()
    lifted = lift_keypoints(frames.pixels, 64, LINKS, target_depth_ratio("reach-3dof"))
    errors = state_errors(lifted, frames.states, 3)
    assert errors["fingertip_m"].max() < 0.01
    assert errors["target_m"].max() < 0.01
    assert errors["joint_rad"].max() < np.radians(2)


def test_lifting_is_unchanged_by_camera_zoom_and_shift() -> None:
    frames = _sim_frames()
    moved = (frames.pixels - 32.0) * 0.7 + np.array([32.0 + 5.0, 32.0 - 3.0])
    a = lift_keypoints(frames.pixels, 64, LINKS)
    b = lift_keypoints(moved, 64, LINKS)
    np.testing.assert_allclose(a[:, :6], b[:, :6], atol=1e-5)  # joint angles
    np.testing.assert_allclose(a[:, 6:8], b[:, 6:8], atol=1e-5)  # fingertip


def test_the_target_from_one_frames_readings_undoes_any_camera_similarity() -> None:
    rng = np.random.default_rng(0)
    arm = rng.normal(size=(4, 2))
    target = rng.normal(size=2)
    angle, scale, shift = 0.4, 23.0, np.array([30.0, 34.0])
    turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    plane = np.vstack([arm, target]) @ turn.T * scale + shift - 32.0
    pixels = np.stack([plane[:, 0] + 32.0, 32.0 - plane[:, 1]], axis=1)
    found = CameraRegistration(64, 1.0).add(pixels, np.ones(len(pixels)), arm)
    np.testing.assert_allclose(found, target, atol=1e-9)
    s, r, t = similarity(arm, arm * 2.0 + 1.0)
    assert np.isclose(s, 2.0) and np.allclose(r, np.eye(2)) and np.allclose(t, 1.0)


def test_the_targets_depth_ratio_is_the_discs_depth_over_the_arms() -> None:
    ratio = target_depth_ratio("reach-3dof")
    assert 1.0 < ratio < 1.1
