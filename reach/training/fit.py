"""The supervised fit of a perception network on labelled frames: state regression, the named
keypoints (their soft-argmax positions and their maps against a Gaussian at each label),
and for a student the teacher's actions (for the heatmaps network, its maps and, with a
student, the actions), under
colour jitter and a small random shift, with Adam on a cosine learning-rate schedule
(``torch.optim.lr_scheduler.CosineAnnealingLR``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from reach.agents import heatmaps
from reach.agents.heatmaps import HeatmapNet
from reach.agents.perception import KEYPOINT_WEIGHT, PerceptionNet, heatmap_loss, keypoint_loss, state_loss
from reach.agents.runtime import adam
from reach.training.supervised import Frames
from reach.vision.augment import color_jitter, random_shift_hwc_moved


@dataclass(frozen=True)
class FitConfig:
    """One supervised fit."""

    updates: int
    batch_size: int = 128
    learning_rate: float = 1e-3
    shift_pad: int = 2
    jitter: float = 0.2
    action_weight: float = 1.0
    """Weight of the imitation loss against the state loss (students only)."""


def augment(
    images: torch.Tensor, cfg: FitConfig, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Colour jitter and a random shift of a uint8 ``(B, H, W, 3)`` batch; the batch and how
    far each image moved ``(B, 2)`` in pixels (x, y)."""
    if cfg.jitter > 0:
        chw = color_jitter(images.permute(0, 3, 1, 2), cfg.jitter, cfg.jitter, cfg.jitter, generator)
        images = chw.permute(0, 2, 3, 1)
    return random_shift_hwc_moved(images.contiguous(), cfg.shift_pad, generator)


def action_loss(out: torch.Tensor, labels: torch.Tensor, discrete: bool) -> torch.Tensor:
    """Cross-entropy with the teacher's discrete actions, or the squared error of the tanh
    of the outputs against its continuous ones."""
    if discrete:
        return F.cross_entropy(out, labels.long())
    return F.mse_loss(torch.tanh(out), labels.float())


class FitStoppedError(Exception):
    """A fit stopped between batches on request; ``state`` continues it (:func:`fit`'s
    ``resume``): batches done, the batch generator's, optimiser's and schedule's state."""

    def __init__(self, state: dict[str, Any]) -> None:
        super().__init__(f"fit stopped after batch {state['done']}")
        self.state = state


def batch_losses(
    net: PerceptionNet | HeatmapNet,
    batch: torch.Tensor,
    states: torch.Tensor,
    actions: torch.Tensor,
    pixels: torch.Tensor,
    discrete: bool,
    colors: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The losses of one augmented batch: state, keypoints and heatmaps against the
    (shifted) keypoint ``pixels``, and the teacher's actions when the net has an action head;
    for a :class:`HeatmapNet` (given each frame's target ``colors``) its heatmaps, and the
    teacher's actions when it has an action head."""
    if isinstance(net, HeatmapNet):
        if net.action_head is None:
            return {"heatmap": heatmaps.heatmap_loss(net, net(batch, colors), pixels)}
        logits, _, out = net.act_outputs(batch, colors)
        return {
            "heatmap": heatmaps.heatmap_loss(net, logits, pixels),
            "action": action_loss(out, actions, discrete),
        }
    predicted, out, points = net(batch)
    losses = {
        "state": state_loss(predicted, states, net.n_joints),
        "keypoints": keypoint_loss(net, points, pixels),
        "heatmap": heatmap_loss(net, net.last_maps, pixels),
    }
    if out is not None:
        losses["action"] = action_loss(out, actions, discrete)
    return losses


def fit(
    net: PerceptionNet | HeatmapNet,
    frames: Frames,
    cfg: FitConfig,
    seed: int,
    discrete: bool = True,
    on_update: Callable[[int, dict[str, float]], None] | None = None,
    stop: Callable[[], bool] | None = None,
    resume: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Fit ``net`` to ``frames`` for ``cfg.updates`` batches drawn with ``seed``; returns the
    mean losses of the last 100 batches. ``on_update(i, losses)`` after each batch; when
    ``stop()`` is true after a batch, :class:`FitStoppedError` carries the state that ``resume``
    takes to go on exactly where it stopped."""
    if len(frames) == 0:
        raise ValueError("fit: no frames to fit")
    generator = torch.Generator().manual_seed(seed)
    optimizer = adam(net.parameters(), lr=cfg.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=max(1, cfg.updates))
    first = 0
    if resume is not None:
        first = int(resume["done"])
        generator.set_state(resume["generator"])
        optimizer.load_state_dict(resume["optimizer"])
        schedule.load_state_dict(resume["schedule"])
    images = torch.from_numpy(frames.images)
    states = torch.from_numpy(frames.states)
    actions = torch.from_numpy(frames.actions)
    pixels = torch.from_numpy(frames.pixels)
    colors = torch.from_numpy(frames.colors)
    weights = {"state": 1.0, "keypoints": KEYPOINT_WEIGHT, "heatmap": 1.0, "action": cfg.action_weight}
    recent: list[dict[str, float]] = []
    net.train()
    for i in range(first, cfg.updates):
        idx = torch.randint(len(frames), (cfg.batch_size,), generator=generator)
        batch, shift = augment(images[idx], cfg, generator)
        moved = pixels[idx] + shift[:, None, :]
        losses = batch_losses(net, batch, states[idx], actions[idx], moved, discrete, colors[idx])
        loss = sum(weights[k] * v for k, v in losses.items())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        schedule.step()
        values = {k: float(v.detach()) for k, v in losses.items()}
        recent = [*recent[-99:], values]
        if on_update is not None:
            on_update(i, values)
        if stop is not None and stop() and i + 1 < cfg.updates:
            net.eval()
            raise FitStoppedError(
                {
                    "done": i + 1,
                    "generator": generator.get_state(),
                    "optimizer": optimizer.state_dict(),
                    "schedule": schedule.state_dict(),
                }
            )
    net.eval()
    return {k: float(np.mean([r[k] for r in recent])) for k in recent[0]} if recent else {}
