"""The auxiliary localization loss, written once for every agent that uses it.

A head on an image encoder's features regresses what the simulator reports in ``info``:
the fingertip and target xy (metres), and optionally the direction of each arm link
(cosine and sine of its absolute angle). Its weighted mean squared error joins the
agent's own loss, which trains the encoder. The labels are privileged and used at training
time only: acting and evaluation see the images alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

AUX_DIM = 4
"""Labels of the loss: fingertip x, y and target x, y (metres); with link directions, two
more per joint (see :func:`aux_dim`)."""


def aux_dim(weight: float, links: bool, n_joints: int) -> int:
    """Width of the labels: 0 without the loss (``weight`` 0), else :data:`AUX_DIM` plus,
    with ``links``, the cosine and sine of each link's absolute angle."""
    if weight <= 0:
        return 0
    if not links:
        return AUX_DIM
    if n_joints < 1:
        raise ValueError("dqn.aux_links: needs an arm task (the number of joints is unknown)")
    return AUX_DIM + 2 * n_joints


def needs_images(agent: str) -> str:
    """The refusal of the loss on observations that are not images, for ``agent``'s flag."""
    return f"{agent}.aux_weight: the auxiliary localization loss is for image observations"


def aux_head(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    """The head: Linear, ReLU, Linear."""
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(), nn.Linear(hidden, out_dim))


def aux_loss(head: nn.Module, features: torch.Tensor, labels: np.ndarray | None, agent: str) -> torch.Tensor:
    """The head's mean squared error (m^2) on a batch's labels; refused without labels."""
    if labels is None:
        raise ValueError(f"{agent}.aux_weight > 0 needs batches with labels (a replay with aux_dim)")
    return F.mse_loss(head(features), torch.as_tensor(labels, device=features.device))


def aux_labels(info: dict[str, Any], links: bool = False) -> np.ndarray:
    """Labels from a vector env's ``info``: fingertip xy and target xy per env,
    ``(num_envs, 4)`` float32; with ``links``, then the cosine and sine of each link's
    absolute angle (the cumulative joint angles), ``(num_envs, 4 + 2n)``."""
    try:
        parts = [np.asarray(info[key], dtype=np.float32)[:, :2] for key in ("fingertip", "target")]
        if links:
            absolute = np.cumsum(np.asarray(info["joint_angles"], dtype=np.float64), axis=1)
            pairs = np.stack([np.cos(absolute), np.sin(absolute)], axis=2)
            parts.append(pairs.reshape(len(absolute), -1).astype(np.float32))
    except KeyError as exc:
        raise ValueError(
            f"aux_weight: the env's info has no {exc.args[0]!r}; the auxiliary localization "
            "loss needs the arm tasks' fingertip and target positions (and joint angles)"
        ) from None
    return np.concatenate(parts, axis=1)


def localization_errors(predicted: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Euclidean error (m) of the fingertip and of the target in each frame, ``(frames, 2)``,
    from the head's outputs and labels (their first :data:`AUX_DIM` columns; link
    directions, where present, are not scored)."""
    d = np.asarray(predicted)[:, :AUX_DIM] - np.asarray(labels)[:, :AUX_DIM]
    return np.linalg.norm(d.reshape(-1, 2, 2), axis=2)
