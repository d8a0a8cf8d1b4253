"""Write a sampled appearance into the compiled model's fields (no recompilation)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from reach.sim.model import ARM_PREFIX, CAMERA
from reach.vision.appearance import MAX_DISTRACTORS, MAX_LIGHTS, Sampled
from reach.vision.textures import make_texture

_COLOR_MATERIALS = {
    "link1": f"{ARM_PREFIX}link",
    "link2": f"{ARM_PREFIX}link2",
    "link3": f"{ARM_PREFIX}link3",
    "joints": f"{ARM_PREFIX}joint",
    "base": f"{ARM_PREFIX}base",
    "target": "target",
}
_ARM_MATERIALS = [f"{ARM_PREFIX}{m}" for m in ("link", "link2", "link3", "joint", "base")]
_LIGHTS = ("key", "fill", "rim")
_SHAPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}
_UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
_DISTRACTOR_TOP = 0.05  # below the top of the arm's links (z 0.06 + radius 0.05)
SHOWN_GROUP, HIDDEN_GROUP = 0, 5  # geom groups: MuJoCo draws groups 0-2 by default
_RGB = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)


@dataclass
class ModelHandles:
    """Ids and canonical values of everything an appearance writes, read once per model."""

    model: mujoco.MjModel

    def __post_init__(self) -> None:
        m = self.model
        self.color_mat = {k: m.material(v).id for k, v in _COLOR_MATERIALS.items()}
        self.arm_mats = [m.material(v).id for v in _ARM_MATERIALS]
        self.table_mat, self.floor_mat = m.material("table").id, m.material("floor").id
        self.textures = {
            "table_texture": m.texture("table").id,
            "background_texture": m.texture("floor").id,
        }
        self.lights = [m.light(name).id for name in _LIGHTS]
        assert len(self.lights) == MAX_LIGHTS
        self.light_pos0 = m.light_pos[self.lights].copy()
        self.light_dir0 = m.light_dir[self.lights].copy()
        self.camera = m.camera(CAMERA).id
        self.cam_pos0 = m.cam_pos[self.camera].copy()
        self.cam_quat0 = m.cam_quat[self.camera].copy()
        self.distractors = [m.geom(f"distractor{i}").id for i in range(MAX_DISTRACTORS)]


def camera_rotation(handles: ModelHandles, rot_offset: np.ndarray) -> np.ndarray:
    """The camera's orientation (3x3, columns its x, y, z axes in the world) after a roll,
    pitch and yaw offset in degrees, as :func:`apply` writes it."""
    offset, quat, mat = np.zeros(4), np.zeros(4), np.zeros(9)
    mujoco.mju_euler2Quat(offset, np.deg2rad(rot_offset), "xyz")
    mujoco.mju_mulQuat(quat, handles.cam_quat0, offset)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def camera_sees(handles: ModelHandles, a: Sampled, points: np.ndarray) -> bool:
    """Whether every world point ``(N, 3)`` lies inside the (square) image of ``a``'s camera:
    in front of it and within its field of view (the scene's camera sits in the world
    body, so its pose is the offset one)."""
    local = (
        np.asarray(points, dtype=np.float64) - (handles.cam_pos0 + a.camera_pos_offset)
    ) @ camera_rotation(handles, a.camera_rot_offset)
    depth = -local[:, 2]  # a MuJoCo camera looks along its -z axis
    half = np.tan(np.deg2rad(a.camera_fovy) / 2)
    return bool(np.all(depth > 0) and np.all(np.abs(local[:, :2]) <= half * depth[:, None]))


def apply(handles: ModelHandles, a: Sampled, patterned: frozenset[str] = frozenset()) -> list[int]:
    """Write ``a`` into the model; return the ids of textures whose pixels changed.

    ``patterned``: texture slots whose spec can draw a pattern. In those a plain colour is
    drawn as a one-colour texture; only a slot that is always plain unbinds its texture
    (``mat_texid`` -1, faster to render). Unbinding after a patterned episode left MuJoCo's
    GL context drawing the material differently from a fresh context in some resets, so
    images depended on the episodes before.
    """
    m = handles.model
    for key, mat in handles.color_mat.items():
        m.mat_rgba[mat, :3] = a.colors[key]
    for mats, key in (
        (handles.arm_mats, "arm_material"),
        ([handles.table_mat], "table_material"),
        ([handles.floor_mat], "background_material"),
    ):
        spec, shine, refl = a.materials[key]
        m.mat_specular[mats], m.mat_shininess[mats], m.mat_reflectance[mats] = spec, shine, refl
    changed = _apply_textures(handles, a, patterned)
    _apply_lights(handles, a)
    cam = handles.camera
    m.cam_pos[cam] = handles.cam_pos0 + a.camera_pos_offset
    offset = np.zeros(4)
    mujoco.mju_euler2Quat(offset, np.deg2rad(a.camera_rot_offset), "xyz")
    mujoco.mju_mulQuat(m.cam_quat[cam], handles.cam_quat0, offset)
    m.cam_fovy[cam] = a.camera_fovy
    for i, geom in enumerate(handles.distractors):
        if i >= len(a.distractors):
            m.geom_group[geom] = HIDDEN_GROUP
        else:
            _place_distractor(m, geom, *a.distractors[i])
    return changed


def _apply_textures(handles: ModelHandles, a: Sampled, patterned: frozenset[str]) -> list[int]:
    """The table's and background's textures (see :func:`apply`); the ids that changed."""
    m = handles.model
    rng = np.random.default_rng(a.texture_seed)
    changed = []
    for key, tex in handles.textures.items():
        kind, c1, c2, scale = a.textures[key]
        mat = handles.table_mat if key == "table_texture" else handles.floor_mat
        if kind == "solid" and key not in patterned:  # no texture sampling: faster render
            m.mat_texid[mat, _RGB] = -1
            m.mat_rgba[mat, :3] = c1
            continue
        m.mat_texid[mat, _RGB] = tex
        m.mat_rgba[mat, :3] = 1.0
        h, w, adr = int(m.tex_height[tex]), int(m.tex_width[tex]), int(m.tex_adr[tex])
        pixels = make_texture(kind, (h, w), c1, c2, scale, rng).ravel()
        if not np.array_equal(m.tex_data[adr : adr + pixels.size], pixels):
            m.tex_data[adr : adr + pixels.size] = pixels
            changed.append(tex)
    return changed


def _apply_lights(handles: ModelHandles, a: Sampled) -> None:
    """The scene lights (the key light at full diffuse, the others at 0.55) and headlight."""
    m = handles.model
    for i, light in enumerate(handles.lights):
        m.light_active[light] = i < a.lights_on
        m.light_pos[light] = handles.light_pos0[i] + a.light_pos_offset[i]
        direction = handles.light_dir0[i] + a.light_dir_offset[i]
        m.light_dir[light] = direction / max(1e-9, float(np.linalg.norm(direction)))
        m.light_diffuse[light] = a.light_diffuse * (1.0 if i == 0 else 0.55)
        m.light_ambient[light] = a.light_ambient
        m.light_specular[light] = a.light_specular
        m.light_castshadow[light] = a.shadows
    m.vis.headlight.ambient[:] = a.headlight[0]
    m.vis.headlight.diffuse[:] = a.headlight[1]


def _place_distractor(
    m: mujoco.MjModel, geom: int, shape: str, size: float, xy: np.ndarray, color: np.ndarray
) -> None:
    """Show one distractor geom as ``shape`` of ``size`` at ``xy`` on the table."""
    m.geom_group[geom] = SHOWN_GROUP
    half_h = _DISTRACTOR_TOP / 2
    m.geom_type[geom] = _SHAPES[shape]
    m.geom_quat[geom] = _UPRIGHT
    if shape == "sphere":
        r = min(size, half_h)
        m.geom_size[geom] = (r, 0, 0)
        m.geom_pos[geom] = (xy[0], xy[1], r)
    elif shape in ("capsule", "ellipsoid"):
        # Lying flat, turned by the bearing of its spot (no extra draw: the episodes of
        # specs without these shapes stay as they were).
        r = min(size, half_h)
        if shape == "capsule":
            m.geom_size[geom] = (r, max(size - r, 1e-3), 0)
            lie = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # axis along x
        else:
            m.geom_size[geom] = (size, 0.6 * size, r)
            lie = _UPRIGHT
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 0.0, 1.0]), float(np.arctan2(xy[1], xy[0])))
        mujoco.mju_mulQuat(m.geom_quat[geom], turn, lie)
        m.geom_pos[geom] = (xy[0], xy[1], r)
    else:
        m.geom_size[geom] = (size, size, half_h) if shape == "box" else (size, half_h, 0)
        m.geom_pos[geom] = (xy[0], xy[1], half_h)
    m.geom_rgba[geom] = (*color, 1.0)
    m.geom_matid[geom] = -1
    m.geom_rbound[geom] = 2 * max(size, half_h)
