"""Physics side of the reaching simulator: named geometric queries on a compiled model.

No RNG, no reward: :mod:`reach.sim.task` owns those (dm_control ``suite/reacher.py`` style).
The arm is position-controlled: joint commands are written to ``qpos`` and forward
kinematics is recomputed, as for the position-controlled Baxter of Zhang et al. 2015.
"""

from __future__ import annotations

import mujoco
import numpy as np

from reach.sim.model import ARM_PREFIX


class ArmPhysics:
    """A compiled arm scene (``model``, ``data``) with the queries the task needs."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.n_joints = model.njnt
        self._qpos_adr = np.array(
            [model.jnt_qposadr[model.joint(f"{ARM_PREFIX}joint{i + 1}").id] for i in range(self.n_joints)]
        )
        self._fingertip = model.site(f"{ARM_PREFIX}fingertip").id
        self._target_mocap = model.body_mocapid[model.body("target").id]
        self._target_geom = model.geom("target").id
        self._target_z = float(self.data.mocap_pos[self._target_mocap, 2])
        self.forward()

    # -- state --------------------------------------------------------------------------------
    def forward(self) -> None:
        """Recompute positions of bodies, sites, cameras and lights from ``qpos``."""
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def joint_angles(self) -> np.ndarray:
        """Joint angles in radians, shape ``(n_joints,)``."""
        return self.data.qpos[self._qpos_adr].copy()

    def set_joint_angles(self, angles: np.ndarray) -> None:
        """Write joint angles (radians) and update kinematics."""
        self.data.qpos[self._qpos_adr] = angles
        self.forward()

    def set_target(self, xy: np.ndarray) -> None:
        """Place the target centre at ``xy`` on the table."""
        self.data.mocap_pos[self._target_mocap] = [xy[0], xy[1], self._target_z]
        self.forward()

    # -- queries ------------------------------------------------------------------------------
    def fingertip_xy(self) -> np.ndarray:
        """Fingertip position on the table plane, shape ``(2,)``."""
        return self.data.site_xpos[self._fingertip, :2].copy()

    def target_xy(self) -> np.ndarray:
        """Target centre on the table plane, shape ``(2,)``."""
        return self.data.mocap_pos[self._target_mocap, :2].copy()

    def fingertip_to_target(self) -> float:
        """Euclidean distance from the fingertip to the target centre (metres)."""
        return float(np.linalg.norm(self.fingertip_xy() - self.target_xy()))

    def joint_xy(self) -> np.ndarray:
        """Positions of each joint then the fingertip, shape ``(n_joints + 1, 2)``."""
        links = [self.model.body(f"{ARM_PREFIX}link{i + 1}").id for i in range(self.n_joints)]
        return np.vstack([self.data.xpos[links, :2], self.fingertip_xy()[None]])
