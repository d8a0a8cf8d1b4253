"""The sim-to-real pipeline's policy kinds and hyperparameters (``reach train --agent
transfer``, flags ``--transfer.*``).

One network (:class:`reach.agents.perception.PerceptionNet`) is trained by
:mod:`reach.training.distill` and serves three policies of the same run:

- ``student`` (the default): the distilled pixel student, its action head alone;
- ``modular``: its state estimate fed to the run's state controller (the teacher);
- ``modular-readings``: as a real arm has it, the joint angles from the arm's own readings
  and only the target from the camera image, fed to the controller.

The ``heatmaps`` network (:class:`reach.agents.heatmaps.HeatmapNet`, told the target's
colour) serves ``modular-readings`` (its default) and ``modular``, and with
``--transfer.student`` also a ``student`` through an action head of its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from reach.agents.heatmaps import HeatmapConfig
from reach.agents.perception import PerceptionConfig

POLICIES: tuple[str, ...] = ("student", "modular", "modular-readings")
"""The policies a transfer run of the ``keypoints`` network offers (``reach eval --policy``)."""
HEATMAP_POLICIES: tuple[str, ...] = ("modular-readings", "modular", "modular-readings-maps")
"""The policies a run of the ``heatmaps`` network offers, its default first; one trained
with a student (``--transfer.student``) offers ``student`` after them. ``modular-readings-maps``
is ``modular-readings`` taking the target from the sum of the episode's target maps instead
of the median of its per-frame peaks (:class:`reach.agents.modular.CameraRegistration`)."""
NETWORKS: tuple[str, ...] = ("keypoints", "heatmaps")
PERCEPTION_KEYS: tuple[str, ...] = ("network", "image_size", "n_joints", "conditioning")
"""What a heatmaps checkpoint must share with the run that loads it (kept beside its weights)."""


@dataclass(frozen=True)
class TransferConfig:
    """The sim-to-real pipeline: a teacher that sees the true state, a perception network
    fitted on rendered frames, and a pixel student distilled from the teacher by DAgger."""

    network: Literal["keypoints", "heatmaps"] = "keypoints"
    """keypoints (with a student), or heatmaps (told the target colour; a student by --transfer.student)."""
    student: bool = False
    """heatmaps network: also train an action head (the pixel student) and allow DAgger."""
    actions: Literal["discrete", "continuous"] = "discrete"
    """Teacher's and student's actions: Zhang et al.'s joint steps, or changes in [-1, 1]."""
    teacher: str = "oracle"
    """oracle (the scripted planner), or a run trained on state with the same task and actions."""
    rooms: int = 8000
    """Teacher episodes rendered for the first fit, each in a room of its own."""
    frames_per_room: int = 10
    """Frames kept per teacher episode."""
    explore: float = 0.2
    """Share of uniform random actions in the teacher's episodes (states off its path)."""
    updates: int = 12000
    """Batches of the first fit (perception and behaviour cloning)."""
    batch_size: int = 64
    """Frames per batch."""
    learning_rate: float = 1e-3
    """Adam step size at the start of each fit (cosine schedule to 0)."""
    shift_pad: int = 2
    """Random shift of training images by up to this many pixels (0: off)."""
    jitter: float = 0.2
    """Colour jitter strength of training images (brightness, contrast, saturation)."""
    dagger_rounds: int = 2
    """DAgger rounds after the first fit: the student drives, the teacher labels."""
    dagger_rooms: int = 1000
    """Student episodes per DAgger round, each in a room of its own."""
    dagger_frames: int = 10
    """Frames kept per student episode."""
    dagger_updates: int = 3000
    """Batches of the fit after each DAgger round, on every frame gathered so far."""
    dagger_beta: float = 0.5
    """Chance the teacher's action is taken in the first DAgger round (halved each round)."""
    action_weight: float = 1.0
    """Weight of the imitation loss against the perception losses."""
    channels: tuple[int, int] = PerceptionConfig.channels
    """Perception network: widths of its half-resolution stem and quarter-resolution layers."""
    keypoints: int = PerceptionConfig.keypoints
    """Perception network: soft-argmax keypoints (the first n_joints + 2 named)."""
    hidden: int = PerceptionConfig.hidden
    """Perception network: units of the heads' hidden layers."""
    heatmap_channels: tuple[int, int, int] = HeatmapConfig.channels
    """Heatmaps network: widths of its encoder's last three stages (the decoder mirrors them)."""

    @property
    def perception(self) -> PerceptionConfig:
        """The perception network's shape."""
        return PerceptionConfig(channels=tuple(self.channels), keypoints=self.keypoints, hidden=self.hidden)

    @property
    def discrete(self) -> bool:
        """Whether the actions are the discrete joint steps."""
        return self.actions == "discrete"

    def validate(self) -> None:
        """Refuse values that cannot train, naming the field."""
        if self.network not in NETWORKS:
            raise ValueError(f"transfer.network: {' or '.join(NETWORKS)}, got {self.network!r}")
        if self.network == "heatmaps" and self.dagger_rounds and not self.student:
            raise ValueError(
                "transfer.dagger_rounds: this heatmaps network has no student to drive DAgger; "
                "set --transfer.dagger-rounds 0 or add --transfer.student"
            )
        if self.actions not in ("discrete", "continuous"):
            raise ValueError(f"transfer.actions: discrete or continuous, got {self.actions!r}")
        for name in ("rooms", "frames_per_room", "updates", "batch_size", "dagger_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"transfer.{name}: must be at least 1, got {getattr(self, name)}")
        for name in ("dagger_rounds", "dagger_rooms", "dagger_updates", "shift_pad"):
            if getattr(self, name) < 0:
                raise ValueError(f"transfer.{name}: must be >= 0, got {getattr(self, name)}")
        for name in ("explore", "dagger_beta", "jitter"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"transfer.{name}: in [0, 1], got {getattr(self, name)}")
        if not self.learning_rate > 0:
            raise ValueError(f"transfer.learning_rate: must be positive, got {self.learning_rate}")
        if not self.action_weight >= 0:
            raise ValueError(f"transfer.action_weight: must be >= 0, got {self.action_weight}")
        self.perception.validate()
        HeatmapConfig(tuple(self.heatmap_channels)).validate("transfer.heatmap_channels")
        if self.teacher != "oracle" and not (Path(self.teacher) / "config.json").is_file():
            raise ValueError(
                f"transfer.teacher: oracle or the directory of a state-observation run; "
                f"{self.teacher} holds no run"
            )


def network_arguments(image_size: int, n_joints: int, cfg: TransferConfig) -> dict[str, Any]:
    """What builds a transfer run's network (the student's and the modular policy's)."""
    actions = 3 * n_joints if cfg.discrete else n_joints
    if cfg.network == "heatmaps":
        heatmaps = {
            "network": "heatmaps",
            "image_size": image_size,
            "n_joints": n_joints,
            "conditioning": "target_color",
            "channels": list(cfg.heatmap_channels),
        }
        return {**heatmaps, "actions": actions, "discrete": cfg.discrete} if cfg.student else heatmaps
    return {
        "image_size": image_size,
        "n_joints": n_joints,
        "perception": {"channels": list(cfg.channels), "keypoints": cfg.keypoints, "hidden": cfg.hidden},
        "actions": actions,
        "discrete": cfg.discrete,
    }


def policies_of(transfer: dict[str, Any]) -> tuple[str, ...]:
    """The policies a transfer run offers, from its configuration's ``transfer`` fields."""
    if transfer.get("network", "keypoints") != "heatmaps":
        return POLICIES
    return (*HEATMAP_POLICIES, "student") if transfer.get("student") else HEATMAP_POLICIES


def as_state_batch(states: np.ndarray) -> np.ndarray:
    """State vectors as a float32 batch ``(B, 2n + 4)``."""
    return np.atleast_2d(np.asarray(states, dtype=np.float32))
