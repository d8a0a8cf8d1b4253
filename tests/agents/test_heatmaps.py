"""Tier 1-3: the keypoint network that sees the whole arm, its decoding, the camera
registered over an episode's frames, the target colour reaching the policy, and the refusal
of a perception checkpoint made for another set-up."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.agents.heatmaps import HeatmapNet, decode, heatmap_loss, levels_for
from reach.agents.modular import READINGS, CameraRegistration, ModularPolicy
from reach.agents.perception import consensus_similarity, image_plane, robust_similarity, weighted_median


def test_decode_takes_one_of_two_peaks_never_their_mean() -> None:
    logits = torch.full((1, 2, 16, 16), -20.0)
    logits[0, 0, 3, 2] = logits[0, 0, 12, 13] = 10.0  # two equal peaks far apart
    logits[0, 0, 12, 13] = 10.5
    logits[0, 1, 5, 5] = logits[0, 1, 5, 6] = 10.0  # one peak split over two cells
    cells, confidence = decode(logits)
    np.testing.assert_allclose(cells[0, 0].numpy(), [13.0, 12.0], atol=1e-4)
    np.testing.assert_allclose(cells[0, 1].numpy(), [5.5, 5.0], atol=1e-4)
    # the first map's mass is shared by its two peaks: the confidence says so
    assert confidence[0, 0] == pytest.approx(np.exp(0.5) / (1 + np.exp(0.5)), abs=1e-3)
    assert confidence[0, 1] == pytest.approx(1.0, abs=1e-4)


def test_decode_at_the_border_weighs_only_cells_inside() -> None:
    logits = torch.full((1, 1, 8, 8), -20.0)
    logits[0, 0, 0, 0] = 10.0
    cells, confidence = decode(logits)
    np.testing.assert_allclose(cells[0, 0].numpy(), [0.0, 0.0], atol=1e-4)
    assert confidence[0, 0] == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize(("size", "levels", "cells"), [(64, 3, 32), (96, 4, 48), (128, 4, 64), (160, 4, 80)])
def test_the_encoder_reaches_a_small_bottleneck_and_the_maps_are_at_half_resolution(
    size: int, levels: int, cells: int
) -> None:
    assert levels_for(size) == levels
    net = HeatmapNet(size, 3)
    logits = net(torch.zeros(2, size, size, 3, dtype=torch.uint8), torch.zeros(2, 3))
    assert logits.shape == (2, 5, cells, cells) and net.map_size == cells
    assert cells == size // 2


def test_bad_image_sizes_are_refused_naming_the_size() -> None:
    with pytest.raises(ValueError, match="image_size: at least 64"):
        HeatmapNet(48, 3)
    with pytest.raises(ValueError, match="multiple of 16"):
        HeatmapNet(100, 3)


def test_the_target_colour_changes_the_maps() -> None:
    torch.manual_seed(0)
    net = HeatmapNet(64, 3)
    images = torch.randint(0, 255, (1, 64, 64, 3), dtype=torch.uint8)
    red = net(images, torch.tensor([[0.9, 0.1, 0.1]]))
    blue = net(images, torch.tensor([[0.1, 0.1, 0.9]]))
    assert not torch.allclose(red, blue)


def test_a_fit_places_the_keypoints_of_a_drawn_dot_to_a_fraction_of_a_pixel() -> None:
    """A dot of the named colour on noise, a second dot of another colour: the net given
    the colour learns to find the named one."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)

    def batch(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        images = rng.integers(0, 60, (n, 64, 64, 3)).astype(np.uint8)
        colors = np.zeros((n, 3), np.float32)
        pixels = np.zeros((n, 5, 2), np.float32)
        for i in range(n):
            a, b = rng.uniform(6, 58, 2), rng.uniform(6, 58, 2)
            first = rng.random() < 0.5
            named, other = ((255, 40, 40), (40, 40, 255)) if first else ((40, 40, 255), (255, 40, 40))
            yy, xx = np.mgrid[0:64, 0:64] + 0.5
            images[i][(xx - a[0]) ** 2 + (yy - a[1]) ** 2 <= 4] = named
            images[i][(xx - b[0]) ** 2 + (yy - b[1]) ** 2 <= 4] = other
            colors[i] = np.array(named) / 255
            pixels[i] = a
        return images, colors, pixels

    net = HeatmapNet(64, 3)
    opt = torch.optim.Adam(net.parameters(), 3e-3)
    for _ in range(150):
        images, colors, pixels = batch(16)
        loss = heatmap_loss(
            net, net(torch.from_numpy(images), torch.from_numpy(colors)), torch.from_numpy(pixels)
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
    images, colors, pixels = batch(64)
    found, confidence = net.locate(images, colors)
    error = np.linalg.norm(found[:, 4] - pixels[:, 4], axis=1)
    assert np.median(error) < 1.0, np.median(error)
    assert confidence.shape == (64, 5) and np.all((confidence >= 0) & (confidence <= 1 + 1e-6))


def _similarity(points: np.ndarray, scale: float, angle: float, shift: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return scale * points @ np.array([[c, -s], [s, c]]).T + shift


def test_the_robust_fit_recovers_a_known_similarity_from_noisy_points_with_outliers() -> None:
    rng = np.random.default_rng(3)
    source = rng.uniform(-30, 30, (120, 2))
    truth = (0.02, 0.7, np.array([0.1, -0.3]))
    target = _similarity(source, *truth) + rng.normal(0, 0.002, (120, 2))
    target[:15] += rng.uniform(-0.5, 0.5, (15, 2))  # one point in eight is far off
    scale, rotation, shift = robust_similarity(source, target)
    assert scale == pytest.approx(0.02, rel=0.01)
    assert np.arctan2(rotation[1, 0], rotation[0, 0]) == pytest.approx(0.7, abs=0.01)
    np.testing.assert_allclose(shift, truth[2], atol=0.005)
    from reach.agents.perception import similarity

    plain_scale, _, _ = similarity(source, target)
    assert abs(plain_scale - 0.02) > abs(scale - 0.02)  # least squares alone is pulled off


def test_the_consensus_fit_finds_the_camera_when_half_of_every_frames_keypoints_are_wrong() -> None:
    """Four keypoints a frame, the two middle joints far off in every frame (the network on
    another thing): reweighted least squares is pulled off, the consensus of pairs is not."""
    rng = np.random.default_rng(5)
    truth = (0.018, -0.15, np.array([0.12, 0.28]))
    source, target, frames = [], [], []
    for f in range(12):
        arm = np.cumsum(np.vstack([[0, 0], rng.uniform(-0.3, 0.3, (3, 2))]), axis=0)
        pixels = (arm - truth[2]) @ np.array(  # the image plane the similarity maps from
            [[np.cos(truth[1]), -np.sin(truth[1])], [np.sin(truth[1]), np.cos(truth[1])]]
        ) / truth[0] + rng.normal(0, 0.3, (4, 2))
        pixels[1:3] += rng.uniform(-25, 25, (2, 2))
        source.append(pixels)
        target.append(arm)
        frames += [f] * 4
    source, target = np.concatenate(source), np.concatenate(target)
    np.testing.assert_allclose(_similarity(source[::4], *truth), target[::4], atol=0.03)  # the truth
    scale, rotation, shift = consensus_similarity(
        source, target, np.ones(len(source)), np.array(frames), 0.06
    )
    assert scale == pytest.approx(0.018, rel=0.02)
    assert np.arctan2(rotation[1, 0], rotation[0, 0]) == pytest.approx(-0.15, abs=0.02)
    np.testing.assert_allclose(shift, truth[2], atol=0.01)
    huber_scale, _, _ = robust_similarity(source, target)
    assert abs(huber_scale - 0.018) > 0.1 * 0.018


def test_weighted_median_by_hand() -> None:
    values = np.array([[0.0, 5.0], [1.0, 6.0], [10.0, 7.0]])
    np.testing.assert_allclose(weighted_median(values, np.array([1.0, 1.0, 1.0])), [1.0, 6.0])
    np.testing.assert_allclose(weighted_median(values, np.array([0.1, 0.1, 5.0])), [10.0, 7.0])


def test_the_registration_finds_the_target_over_frames_despite_bad_frames() -> None:
    """Camera: a similarity from the table to the image; the arm moves, the target stays.
    A quarter of the frames put the target keypoint on a distractor: the median ignores
    them, and a frame's wrong joint barely moves the fit."""
    rng = np.random.default_rng(1)
    size, angle, scale, shift = 64, 0.4, 30.0, np.array([2.0, -1.0])
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])

    def to_pixels(xy: np.ndarray) -> np.ndarray:
        plane = scale * xy @ rot.T + shift
        return np.stack([plane[:, 0] + size / 2, size / 2 - plane[:, 1]], axis=1)

    target = np.array([0.3, 0.5])
    reg = CameraRegistration(size, 1.0)
    for t in range(20):
        arm = np.cumsum(np.vstack([[0, 0], rng.uniform(-0.3, 0.3, (3, 2))]), axis=0)
        pixels = to_pixels(np.vstack([arm, target[None]])) + rng.normal(0, 0.3, (5, 2))
        if t % 4 == 1:
            pixels[4] = to_pixels(np.array([[-0.5, -0.4]]))[0]  # a distractor
        if t % 5 == 2:
            pixels[2] += 8.0  # a missed joint
        found = reg.add(pixels, np.ones(5), arm)
    assert np.linalg.norm(found - target) < 0.02  # the noise alone is 1 cm a frame
    np.testing.assert_allclose(image_plane(to_pixels(target[None]), size)[0], scale * rot @ target + shift)


def test_the_policy_reads_only_the_readings_and_the_target_colour() -> None:
    seen: list[dict] = []

    class Net:
        image_size = 64

        def eval(self):
            return self

        def locate(self, images, colors):
            seen.append({"colors": colors.copy()})
            return np.tile(
                np.array([[32.0, 32.0], [40, 32], [48, 32], [56, 32], [40, 40]]), (1, 1, 1)
            ), np.ones((1, 5))

    policy = ModularPolicy(Net(), lambda s: np.zeros((1, 1)), (0.36, 0.37, 0.23), 1.0, readings=True)
    room = {"table": "wood", "target": np.array([0.1, 0.2]), "fingertip": np.zeros(2), "distance": 0.3}
    info = {"joint_angles": np.zeros(3), "target_color": np.array([0.9, 0.1, 0.1]), "step": 0, **room}
    policy(np.zeros((64, 64, 3), np.uint8), info)
    np.testing.assert_allclose(seen[-1]["colors"], [[0.9, 0.1, 0.1]], atol=1e-6)
    assert set(READINGS) == {"joint_angles", "target_color", "step"}
    # the true target in info does not reach the estimate: the same call with only the
    # readings gives the same state, and the target is the keypoint's, not info's
    first = policy.last_estimate.copy()
    policy(np.zeros((64, 64, 3), np.uint8), {k: info[k] for k in READINGS})
    np.testing.assert_allclose(policy.last_estimate, first)
    assert not np.allclose(first[-2:], room["target"])


def test_a_heatmaps_student_acts_from_the_image_and_the_named_colour_alone() -> None:
    from reach.agents.student import StudentPolicy

    torch.manual_seed(0)
    net = HeatmapNet(64, 3, actions=9)
    images = torch.randint(0, 255, (2, 64, 64, 3), dtype=torch.uint8)
    logits, cells, out = net.act_outputs(images, torch.tensor([[0.9, 0.1, 0.1], [0.9, 0.1, 0.1]]))
    assert logits.shape == (2, 5, 32, 32) and out.shape == (2, 9)
    torch.testing.assert_close(cells, decode(logits)[0])
    _, _, blue = net.act_outputs(images, torch.tensor([[0.1, 0.1, 0.9], [0.1, 0.1, 0.9]]))
    assert not torch.allclose(out, blue), "the named colour reaches the action head"
    # the imitation loss trains the encoder too, through the decoded keypoints and features
    out.sum().backward()
    assert net.down[0][0].weight.grad is not None and net.down[0][0].weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="no action head"):
        HeatmapNet(64, 3).act_outputs(images, torch.zeros(2, 3))
    from reach.training.fit import batch_losses

    pixels, colors = torch.full((2, 5, 2), 30.0), torch.rand(2, 3)
    losses = batch_losses(net, images, torch.zeros(2, 10), torch.tensor([1, 4]), pixels, True, colors)
    assert set(losses) == {"heatmap", "action"} and losses["action"] > 0
    assert set(batch_losses(HeatmapNet(64, 3), images, None, None, pixels, True, colors)) == {"heatmap"}

    policy = StudentPolicy(net, discrete=True)
    image = images[0].numpy()
    room = {"target": np.array([0.1, 0.2]), "joint_angles": np.ones(3), "table": "wood", "step": 3}
    red = {"target_color": np.array([0.9, 0.1, 0.1])}
    action = policy(image, {**red, **room})
    assert action == policy(image, red), "nothing of the room but the colour reaches the student"
    assert policy.last_keypoints.shape == (5, 2)
    with pytest.raises(ValueError, match="told the target's colour"):
        policy.act(image[None])


def test_fused_maps_find_a_faint_target_that_loses_most_single_frames() -> None:
    """The camera is fixed; each frame's target map holds the true target faintly plus a
    noise peak elsewhere that beats it. The median of per-frame peaks follows the noise;
    the sum of the frames' log-probability maps finds the target."""
    rng = np.random.default_rng(3)
    size, cells = 64, 32
    to_pixels = lambda xy: np.stack([xy[:, 0] * 20 + size / 2, size / 2 - xy[:, 1] * 20], axis=1)  # noqa: E731
    target = np.array([0.55, 0.45])  # pixel (43, 23): the centre of cell (21, 11)
    target_cell = (to_pixels(target[None])[0] / 2 - 0.5).round().astype(int)
    median, maps = CameraRegistration(size, 1.0), CameraRegistration(size, 1.0, fusion="maps")
    for _ in range(15):
        arm = np.cumsum(np.vstack([[0, 0], rng.uniform(-0.3, 0.3, (3, 2))]), axis=0)
        logits = torch.from_numpy(rng.normal(0.0, 1.0, (cells, cells)))
        logits[target_cell[1], target_cell[0]] += 4.0  # the target, there in every frame
        noise = rng.integers(0, cells, 2)
        logits[noise[1], noise[0]] += 6.0  # a peak on the noise, somewhere new each frame
        peak = np.unravel_index(int(logits.argmax()), logits.shape)
        pixels = to_pixels(np.vstack([arm, target[None]]))
        pixels[4] = (np.array([peak[1], peak[0]]) + 0.5) * 2  # the frame's own peak
        from_median = median.add(pixels, np.ones(5), arm)
        from_maps = maps.add(pixels, np.ones(5), arm, logits)  # 32 cells over 64 pixels
    assert np.linalg.norm(from_maps - target) < 0.05
    assert np.linalg.norm(from_median - target) > 0.2


def test_fusing_maps_needs_the_maps_and_a_known_fusion() -> None:
    with pytest.raises(ValueError, match="fusion: median or maps"):
        CameraRegistration(64, 1.0, fusion="mean")
    reg = CameraRegistration(64, 1.0, fusion="maps")
    with pytest.raises(ValueError, match="target map"):
        reg.add(np.zeros((5, 2)), np.ones(5), np.zeros((4, 2)))


def test_the_heatmaps_width_is_a_setting_and_older_runs_build_the_default() -> None:
    from reach.agents.student import build_network
    from reach.agents.transfer import TransferConfig, network_arguments

    cfg = TransferConfig(network="heatmaps", dagger_rounds=0, heatmap_channels=(24, 48, 96))
    arguments = network_arguments(64, 3, cfg)
    assert arguments["channels"] == [24, 48, 96]
    assert build_network(arguments).head.in_channels == 24
    older = {k: v for k, v in arguments.items() if k != "channels"}  # saved before the setting
    assert build_network(older).head.in_channels == 16
    with pytest.raises(ValueError, match=r"^transfer\.heatmap_channels: three positive widths"):
        TransferConfig(network="heatmaps", dagger_rounds=0, heatmap_channels=(24, 0, 96)).validate()
