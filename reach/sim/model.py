"""Build the compiled reaching scene from the MJCF parts with ``mujoco.MjSpec``."""

from __future__ import annotations

from pathlib import Path

import mujoco

from reach.sim.assets import asset_path
from reach.sim.task import ArmTaskConfig

MAX_LINKS = 3
CAMERA = "fixed"
ARM_PREFIX = "arm/"
"""Names of arm elements in the compiled model start with this (``arm/joint1``)."""


def _load_spec(path: Path) -> mujoco.MjSpec:
    if not Path(path).is_file():
        raise FileNotFoundError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise ValueError(f"cannot load MJCF {path}: {exc}") from exc


def arm_spec(cfg: ArmTaskConfig, arm_file: Path | None = None) -> mujoco.MjSpec:
    """The arm of ``assets/arm.xml`` with the preset's link lengths and joint limits.

    Links beyond ``cfg.n_joints`` are deleted and the fingertip site moves to the end of the
    last link kept, so one MJCF part serves every arm preset.
    """
    spec = _load_spec(arm_file or asset_path("arm.xml"))
    fingertip = spec.site("fingertip")
    for i, length in enumerate(cfg.link_lengths, start=1):
        spec.geom(f"link{i}").fromto = [0, 0, 0, length, 0, 0]
        spec.joint(f"joint{i}").range = list(cfg.joint_limits[i - 1])
        if i < MAX_LINKS and spec.body(f"link{i + 1}") is not None:
            spec.body(f"link{i + 1}").pos = [length, 0, 0]
    last = spec.body(f"link{cfg.n_joints}")
    marker = spec.geom("fingertip")
    if cfg.n_joints < MAX_LINKS:
        # Re-create the fingertip site and marker at the end of the last link kept.
        size, material = list(marker.size), marker.material
        spec.delete(fingertip)
        spec.delete(marker)
        spec.delete(spec.body(f"link{cfg.n_joints + 1}"))
        end = [cfg.link_lengths[-1], 0, 0]
        last.add_site(name="fingertip", pos=end, size=[0.01, 0, 0])
        last.add_geom(
            name="fingertip",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=size,
            pos=end,
            material=material,
            contype=0,
            conaffinity=0,
        )
    else:
        fingertip.pos = [cfg.link_lengths[-1], 0, 0]
        marker.pos = [cfg.link_lengths[-1], 0, 0]
    return spec


def build_model(
    cfg: ArmTaskConfig,
    width: int = 64,
    height: int = 64,
    scene_file: Path | None = None,
    arm_file: Path | None = None,
) -> mujoco.MjModel:
    """Compile scene plus arm, with the offscreen buffer sized to the observation.

    Args:
        cfg: the arm preset (link lengths, limits).
        width: offscreen buffer width in pixels (the observation width).
        height: offscreen buffer height in pixels.
        scene_file: another scene MJCF instead of ``assets/scene.xml``.
        arm_file: another arm MJCF instead of ``assets/arm.xml``.
    """
    cfg.validate()
    if width < 1 or height < 1:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    scene = _load_spec(scene_file or asset_path("scene.xml"))
    mount = scene.frame("arm_mount")
    if mount is None:
        raise ValueError(f"scene {scene_file or 'scene.xml'} has no frame named 'arm_mount'")
    scene.attach(arm_spec(cfg, arm_file), prefix=ARM_PREFIX, frame=mount)
    # A buffer the size of the observation: rendering into a 640x480 default and reading
    # back a corner costs several times more on a software rasteriser.
    scene.visual.global_.offwidth = width
    scene.visual.global_.offheight = height
    try:
        return scene.compile()
    except Exception as exc:
        raise ValueError(f"cannot compile the reach scene: {exc}") from exc
