"""Synthetic schematic images (Zhang et al. 2015) drawn with OpenCV from joint angles.

Links are thick segments, joints and fingertip discs, the target a disc, on a plain
background: no GL. Points go through the same pinhole projection as the MuJoCo camera
(position, orientation and field of view read from the compiled model), so projected
joints and fingertip land within a pixel of where MuJoCo draws them.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import mujoco
import numpy as np

from reach.sim.model import ARM_PREFIX, CAMERA
from reach.sim.physics import ArmPhysics

_SHIFT = 4  # cv2 fixed-point bits: coordinates are drawn with 1/16-pixel precision
_SCALE = 1 << _SHIFT

# Schematic palette (RGB 0..255): the canonical link colours on a dark plain background.
BACKGROUND = (30, 30, 34)
LINK_COLORS = ((26, 89, 217), (26, 166, 77), (242, 191, 26))
JOINT_COLOR = (235, 235, 235)
TARGET_COLOR = (230, 31, 26)


class PinholeCamera:
    """The projection of one MuJoCo camera at its pose in the compiled model."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int):
        cam = model.camera(camera).id
        mujoco.mj_camlight(model, data)
        self.pos = data.cam_xpos[cam].copy()
        self.rot = data.cam_xmat[cam].reshape(3, 3).copy()  # columns: camera x, y, z in world
        self.width, self.height = width, height
        self.focal = (height / 2) / math.tan(math.radians(model.cam_fovy[cam]) / 2)
        # World -> pixel as one 3x4 matrix: u right, v down, pixel centres at +0.5.
        k = np.array([[self.focal, 0, width / 2], [0, -self.focal, height / 2], [0, 0, 1.0]])
        flip = np.diag([1.0, 1.0, -1.0])  # the camera looks along its -z axis
        r = flip @ self.rot.T
        self.matrix = k @ np.hstack([r, (-r @ self.pos)[:, None]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points ``(N, 3)`` to pixel coordinates ``(N, 2)`` (x right, y down)."""
        p = self.matrix[:, :3] @ np.asarray(points, dtype=np.float64).T + self.matrix[:, 3:]
        return (p[:2] / p[2]).T

    def pixel_radius(self, radius: float, depth_point: np.ndarray) -> float:
        """Projected size in pixels of a ``radius`` (metres) at a world point."""
        depth = float(-(self.rot.T @ (np.asarray(depth_point) - self.pos))[2])
        return radius * self.focal / depth


class SyntheticRenderer:
    """Draws the schematic image of the arm's current (or read) joint angles and target.

    Args:
        physics: the arm whose joint angles, link lengths and target are drawn.
        width: image width in pixels.
        height: image height in pixels.
        reading_noise: std (radians) of Gaussian noise added to each joint reading per
            frame; 0 draws the true angles.
    """

    def __init__(self, physics: ArmPhysics, width: int, height: int, reading_noise: float = 0.0):
        if reading_noise < 0:
            raise ValueError(f"reading noise must be >= 0, got {reading_noise}")
        self.physics = physics
        model = physics.model
        self.camera = PinholeCamera(model, physics.data, CAMERA, width, height)
        self.reading_noise = reading_noise
        n = physics.n_joints
        self.lengths = [
            float(np.linalg.norm(model.body(f"{ARM_PREFIX}link{i + 2}").pos))
            if i + 1 < n
            else float(np.linalg.norm(model.site(f"{ARM_PREFIX}fingertip").pos))
            for i in range(n)
        ]
        self.base = physics.data.xpos[model.body(f"{ARM_PREFIX}link1").id].copy()
        self.arm_z = float(self.base[2])
        link_r = float(model.geom_size[model.geom(f"{ARM_PREFIX}link1").id, 0])
        joint_r = float(model.geom_size[model.geom(f"{ARM_PREFIX}joint1").id, 0])
        tip_r = float(model.geom_size[model.geom(f"{ARM_PREFIX}fingertip").id, 0])
        target_geom = model.geom("target").id
        target_r = float(model.geom_size[target_geom, 0])
        self.target_z = float(physics.data.geom_xpos[target_geom, 2] + model.geom_size[target_geom, 1])
        c = self.camera
        self.link_px = max(1, round(2 * c.pixel_radius(link_r, self.base)))
        self.joint_px = c.pixel_radius(joint_r, self.base)
        self.tip_px = c.pixel_radius(tip_r, self.base)
        self.target_px = c.pixel_radius(target_r, np.array([0, 0, self.target_z]))
        self._background = np.empty((height, width, 3), np.uint8)
        self._background[:] = BACKGROUND
        self._rng = np.random.default_rng(0)
        # Hot path: plain floats and ints, no NumPy calls on a handful of numbers.
        self._m = [float(v) for v in (self.camera.matrix * _SCALE).ravel()]
        self._m[8:] = [float(v) for v in self.camera.matrix[2]]
        self._qpos_adr = [int(a) for a in physics._qpos_adr]
        self._target_mocap = int(physics._target_mocap)
        self._radii = (
            round(self.target_px * _SCALE),
            round(self.joint_px * _SCALE),
            round(self.tip_px * _SCALE),
        )
        self._base_xy = (float(self.base[0]), float(self.base[1]))
        self._base_px = self._pixel(*self._base_xy, self.arm_z)
        self._cached_target: tuple[float, float] | None = None
        self._cached_scene = self._background

    def reset(self, rng: np.random.Generator) -> None:
        """Seed the per-frame reading noise for this episode."""
        self._rng = np.random.default_rng(int(rng.integers(2**63)))

    def points(self, angles: np.ndarray | None = None) -> np.ndarray:
        """World positions ``(n_joints + 1, 3)`` of the joints and fingertip for ``angles``
        (default: the arm's joint readings, plus reading noise if set)."""
        q = self.physics.joint_angles() if angles is None else np.asarray(angles, dtype=np.float64)
        if self.reading_noise > 0 and angles is None:
            q = q + self._rng.normal(0.0, self.reading_noise, q.shape)
        x, y = float(self.base[0]), float(self.base[1])
        out = [(x, y, self.arm_z)]
        theta = 0.0
        for qi, length in zip(q.tolist(), self.lengths, strict=True):
            theta += qi
            x += length * math.cos(theta)
            y += length * math.sin(theta)
            out.append((x, y, self.arm_z))
        return np.array(out)

    def _pixel(self, x: float, y: float, z: float) -> tuple[int, int]:
        m = self._m
        w = m[8] * x + m[9] * y + m[10] * z + m[11]
        return (
            round((m[0] * x + m[1] * y + m[2] * z + m[3]) / w),
            round((m[4] * x + m[5] * y + m[6] * z + m[7]) / w),
        )

    def _scene(self, tx: float, ty: float) -> np.ndarray:
        """Background with the target drawn: it only moves at reset, so it is cached."""
        if self._cached_target != (tx, ty):
            img = self._background.copy()
            centre = self._pixel(tx, ty, self.target_z)
            cv2.circle(img, centre, self._radii[0], TARGET_COLOR, -1, cv2.LINE_8, _SHIFT)
            self._cached_scene, self._cached_target = img, (tx, ty)
        return self._cached_scene.copy()

    def render(self) -> np.ndarray:
        """The schematic image, ``(height, width, 3)`` uint8 RGB."""
        data = self.physics.data
        tx, ty = data.mocap_pos[self._target_mocap, :2].tolist()
        img = self._scene(tx, ty)
        qpos = data.qpos
        q = [qpos[a] for a in self._qpos_adr]
        if self.reading_noise > 0:
            q = (np.asarray(q) + self._rng.normal(0.0, self.reading_noise, len(q))).tolist()
        # 8-connected rasterisation: anti-aliasing would double the cost of each stroke,
        # and the 1/16-pixel fixed-point coordinates keep positions exact either way.
        line8, circle, line = cv2.LINE_8, cv2.circle, cv2.line
        m0, m1, m2, m3, m4, m5, m6, m7, m8, m9, m10, m11 = self._m
        z = self.arm_z
        x, y = self._base_xy
        prev = self._base_px
        joints = [prev]
        theta = 0.0
        for i, length in enumerate(self.lengths):
            theta += q[i]
            x += length * math.cos(theta)
            y += length * math.sin(theta)
            w = m8 * x + m9 * y + m10 * z + m11
            point = (
                round((m0 * x + m1 * y + m2 * z + m3) / w),
                round((m4 * x + m5 * y + m6 * z + m7) / w),
            )
            line(img, prev, point, LINK_COLORS[i % 3], self.link_px, line8, _SHIFT)
            joints.append(point)
            prev = point
        _, r_joint, r_tip = self._radii
        for j in joints[:-1]:
            circle(img, j, r_joint, JOINT_COLOR, -1, line8, _SHIFT)
        circle(img, prev, r_tip, LINK_COLORS[(len(joints) - 2) % 3], -1, line8, _SHIFT)
        return img

    def close(self) -> None:
        """Nothing to free (no GL)."""


def keypoint_pixels(env: Any) -> np.ndarray:
    """Pixel positions ``(n + 2, 2)`` of the base, each further joint, the fingertip and the
    target centre in the env's camera as it is now (after the episode's appearance)."""
    from reach.sim.model import CAMERA

    physics, size = env.unwrapped.physics, env.unwrapped.image_size
    camera = PinholeCamera(physics.model, physics.data, CAMERA, size, size)
    arm_z = float(physics.data.site_xpos[physics._fingertip, 2])
    joints = np.column_stack([physics.joint_xy(), np.full(physics.n_joints + 1, arm_z)])
    target = np.array([[*physics.target_xy(), float(physics.data.geom_xpos[physics._target_geom, 2])]])
    return camera.project(np.vstack([joints, target])).astype(np.float32)
