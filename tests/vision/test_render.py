"""Domains and renderers: every appearance parameter changes the image when varied and not
otherwise; same seed, same images; the synthetic projection matches MuJoCo."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from reach.sim import make_env
from reach.sim.model import ARM_PREFIX, CAMERA, build_model
from reach.sim.physics import ArmPhysics
from reach.sim.registry import get_task
from reach.sim.render import MujocoRenderer, RenderSettings
from reach.vision.appearance import AppearanceSpec, appearance_groups, fixed
from reach.vision.domains import (
    DomainRenderer,
    ReadingsRenderer,
    RenderTarget,
    domain_list,
    domain_names,
    expand_domains,
)
from reach.vision.presets import CANONICAL
from reach.vision.synthetic import PinholeCamera, SyntheticRenderer

SIZE = 48
POSE = np.array([0.5, -0.9, 1.1])
TARGET = np.array([0.35, -0.45])


def _render(spec: AppearanceSpec, seed: int = 0) -> np.ndarray:
    physics = ArmPhysics(build_model(get_task("reach-3dof").config, SIZE, SIZE))
    physics.set_joint_angles(POSE)
    physics.set_target(TARGET)
    renderer = DomainRenderer(RenderTarget(physics.model, physics.data, SIZE, SIZE, CAMERA, physics), spec)
    renderer.reset(np.random.default_rng(seed))
    image = renderer.render()
    renderer.close()
    return image


def _set(spec: AppearanceSpec, path: str, value: object) -> AppearanceSpec:
    head, _, rest = path.partition(".")
    if not rest:
        return dataclasses.replace(spec, **{head: value})
    return dataclasses.replace(spec, **{head: _set(getattr(spec, head), rest, value)})


def _with(spec: AppearanceSpec, changes: dict[str, object]) -> AppearanceSpec:
    for path, value in changes.items():
        spec = _set(spec, path, value)
    return spec


# (parameter, new value, context that makes the parameter visible: applied to both images)
SPEC_VARIANTS = [
    ("colors.link1", fixed(0.9, 0.2, 0.2), {}),
    ("colors.link2", fixed(0.9, 0.2, 0.9), {}),
    ("colors.link3", fixed(0.2, 0.2, 0.9), {}),
    ("colors.joints", fixed(0.9, 0.9, 0.9), {}),
    ("colors.base", fixed(0.9, 0.9, 0.2), {}),
    ("colors.target", fixed(0.1, 0.9, 0.1), {}),
    ("table_texture.kinds", ("checker",), {}),
    ("table_texture.color1", fixed(0.3, 0.5, 0.7), {}),
    ("table_texture.color2", fixed(0.9, 0.1, 0.1), {"table_texture.kinds": ("checker",)}),
    ("table_texture.scale", fixed(0.3), {"table_texture.kinds": ("checker",)}),
    ("background_texture.color1", fixed(0.8, 0.2, 0.2), {}),
    ("background_texture.kinds", ("stripes",), {}),
    ("arm_material.specular", fixed(0.9), {}),
    ("arm_material.shininess", fixed(0.9), {"arm_material.specular": fixed(0.8)}),
    ("table_material.specular", fixed(0.8), {"table_material.shininess": fixed(0.5)}),
    ("table_material.reflectance", fixed(0.6), {}),
    ("background_material.specular", fixed(0.9), {"background_material.shininess": fixed(0.5)}),
    ("lighting.count", (2, 2), {}),
    ("lighting.pos_offset", fixed(1.5, 0.5, -1.0), {"lighting.diffuse": fixed(0.9, 0.9, 0.9)}),
    ("lighting.dir_offset", fixed(0.8, -0.6, 0.5), {"lighting.diffuse": fixed(0.9, 0.9, 0.9)}),
    ("lighting.diffuse", fixed(0.9, 0.5, 0.2), {}),
    ("lighting.ambient", fixed(0.3, 0.3, 0.3), {}),
    ("lighting.specular", fixed(0.9, 0.9, 0.9), {"arm_material.specular": fixed(0.9)}),
    ("lighting.headlight_ambient", fixed(0.7), {}),
    ("lighting.headlight_diffuse", fixed(0.1), {}),
    ("lighting.shadows", True, {"lighting.diffuse": fixed(0.9, 0.9, 0.9)}),
    ("lighting.shadow_chance", 0.0, {"lighting.shadows": True, "lighting.diffuse": fixed(0.9, 0.9, 0.9)}),
    ("lighting.shadow_size", 64, {"lighting.shadows": True, "lighting.diffuse": fixed(0.9, 0.9, 0.9)}),
    ("camera.pos_offset", fixed(0.1, 0.0, 0.0), {}),
    ("camera.rot_offset", fixed(0.0, 0.0, 10.0), {}),
    ("camera.fovy", fixed(60.0), {}),
    # a lens too narrow to see the workspace: keep_in_view falls back to the scene's camera
    ("camera.keep_in_view", True, {"camera.fovy": fixed(20.0)}),
    ("distractors.count", (2, 2), {}),
    ("distractors.size", fixed(0.1), {"distractors.count": (2, 2)}),
    ("distractors.color", fixed(0.9, 0.1, 0.9), {"distractors.count": (2, 2)}),
    (
        "distractors.shapes",
        ("sphere",),
        {"distractors.count": (2, 2), "distractors.shapes": ("box",)},
    ),
    ("distractors.shapes", ("capsule",), {"distractors.count": (2, 2), "distractors.shapes": ("box",)}),
    ("distractors.shapes", ("ellipsoid",), {"distractors.count": (2, 2), "distractors.shapes": ("box",)}),
    ("effects.brightness", fixed(0.2), {}),
    ("effects.contrast", fixed(1.5), {}),
    ("effects.gamma", fixed(1.5), {}),
    ("effects.hue_shift", fixed(60.0), {}),
    ("effects.saturation", fixed(0.3), {}),
    ("effects.vignetting", fixed(0.8), {}),
    ("effects.blur", fixed(1.0), {}),
    ("effects.gaussian_noise", fixed(8.0), {}),
    ("effects.shot_noise", fixed(0.8), {}),
    ("effects.jpeg_quality", fixed(20.0), {}),
]


def _all_leaf_paths() -> set[str]:
    paths = set()
    for f in dataclasses.fields(AppearanceSpec):
        if f.name in ("name", "solvable"):  # a label; a sampling rule (tests/vision/test_rule.py)
            continue
        sub = getattr(CANONICAL, f.name)
        paths |= {f"{f.name}.{g.name}" for g in dataclasses.fields(sub)}
    return paths


def test_variants_cover_every_parameter() -> None:
    tested = {path for path, _, _ in SPEC_VARIANTS}
    exempt = {
        "distractors.clearance",
        "background_texture.color2",
        "background_texture.scale",
        "background_material.shininess",
        "background_material.reflectance",
        "table_material.shininess",
        "arm_material.reflectance",
    }
    # The exempt ones are the same code path as a tested sibling (another surface's field).
    assert _all_leaf_paths() - tested <= exempt, _all_leaf_paths() - tested - exempt


@pytest.mark.parametrize(("path", "value", "context"), SPEC_VARIANTS, ids=[v[0] for v in SPEC_VARIANTS])
def test_each_parameter_changes_the_image_and_nothing_else_does(
    path: str, value: object, context: dict
) -> None:
    base = _with(CANONICAL, context)
    image = _render(base, seed=0)
    assert np.array_equal(image, _render(base, seed=0)), "same spec, same seed: must be identical"
    varied = _render(_set(base, path, value), seed=0)
    assert varied.shape == image.shape and varied.dtype == np.uint8
    assert not np.array_equal(varied, image), f"{path} did not change the image"


def test_a_fixed_spec_ignores_the_seed_except_for_noise() -> None:
    assert np.array_equal(_render(CANONICAL, seed=1), _render(CANONICAL, seed=2))


def test_canonical_spec_reproduces_the_sim_domain() -> None:
    physics = ArmPhysics(build_model(get_task("reach-3dof").config, SIZE, SIZE))
    physics.set_joint_angles(POSE)
    physics.set_target(TARGET)
    sim = MujocoRenderer(physics.model, physics.data, RenderSettings(SIZE, SIZE)).render()
    assert np.array_equal(sim, _render(CANONICAL))


@pytest.mark.parametrize("domain", [d for d in domain_names() if d != "sim"] + ["readings:realistic:0.05"])
def test_domains_are_seeded_byte_for_byte(domain: str) -> None:
    def frames(seed: int) -> list[bytes]:
        env = make_env("reach-3dof", domain=domain, image_size=32)
        out = [env.reset(seed=seed)[0].tobytes()]
        for a in (0, 5, 8):
            out.append(env.step(a)[0].tobytes())
        env.close()
        return out

    assert frames(5) == frames(5)
    assert frames(5)[0] != frames(6)[0]


def test_randomized_differs_between_episodes_in_appearance() -> None:
    env = make_env("reach-3dof", domain="randomized", image_size=32)
    tables = []
    for seed in range(4):
        env.reset(seed=seed)
        m = env.unwrapped.physics.model
        tables.append(m.mat_rgba[m.material("target").id].copy())
    assert len({t.tobytes() for t in tables}) == 4


def test_same_episode_in_every_domain() -> None:
    infos = []
    for domain in ("synthetic", "sim", "randomized", "realistic", "readings:realistic"):
        _, info = make_env("reach-3dof", domain=domain, image_size=32).reset(seed=9)
        infos.append((info["joint_angles"].tobytes(), info["target"].tobytes()))
    assert len(set(infos)) == 1


def _marker_centroids(physics: ArmPhysics, size: int) -> dict[str, np.ndarray]:
    """Centroid of each joint/fingertip marker in a MuJoCo segmentation render where every
    other geom is hidden (so no occlusion biases the centroid)."""
    model = physics.model
    names = [f"{ARM_PREFIX}joint{i + 1}" for i in range(physics.n_joints)] + [f"{ARM_PREFIX}fingertip"]
    out = {}
    renderer = mujoco.Renderer(model, size, size)
    renderer.enable_segmentation_rendering()
    groups = model.geom_group.copy()
    for name in names:
        gid = model.geom(name).id
        model.geom_group[:] = 5
        model.geom_group[gid] = 0
        renderer.update_scene(physics.data, CAMERA)
        seg = renderer.render()[..., 0]
        ys, xs = np.nonzero(seg == gid)
        assert len(xs) > 3, f"{name} not visible"
        out[name] = np.array([xs.mean() + 0.5, ys.mean() + 0.5])
    model.geom_group[:] = groups
    renderer.close()
    return out


@pytest.mark.parametrize("size", [64, 128])
@pytest.mark.parametrize("task", ["reach-3dof", "reach-2dof"])
def test_synthetic_projection_within_one_pixel_of_mujoco(task: str, size: int) -> None:
    cfg = get_task(task).config
    physics = ArmPhysics(build_model(cfg, size, size))
    synthetic = SyntheticRenderer(physics, size, size)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(10):
        physics.set_joint_angles(rng.uniform(-2.0, 2.0, cfg.n_joints))
        projected = synthetic.camera.project(synthetic.points())
        centroids = _marker_centroids(physics, size)
        for k, name in enumerate(centroids):
            worst = max(worst, float(np.linalg.norm(projected[k] - centroids[name])))
    assert worst <= 1.0, f"worst joint/fingertip error {worst:.2f} px"


def test_pinhole_camera_matches_moved_camera() -> None:
    physics = ArmPhysics(build_model(get_task("reach-3dof").config, 64, 64))
    model = physics.model
    cam = model.camera(CAMERA).id
    model.cam_pos[cam] += [0.1, -0.05, 0.2]
    model.cam_fovy[cam] = 58.0
    physics.forward()
    camera = PinholeCamera(model, physics.data, CAMERA, 64, 64)
    physics.set_joint_angles(np.array([0.3, 0.4, -0.5]))
    tip = physics.data.site_xpos[model.site(f"{ARM_PREFIX}fingertip").id]
    centroids = _marker_centroids(physics, 64)
    assert np.linalg.norm(camera.project(tip[None])[0] - centroids[f"{ARM_PREFIX}fingertip"]) <= 1.0


def test_readings_mode_feeds_synthetic_and_keeps_the_world() -> None:
    env = make_env("reach-3dof", domain="readings:realistic", image_size=32)
    obs, _ = env.reset(seed=0)
    synthetic = make_env("reach-3dof", domain="synthetic", image_size=32).reset(seed=0)[0]
    assert np.array_equal(obs, synthetic), "no reading noise: the agent sees the synthetic image"
    renderer = env.unwrapped._renderer
    assert isinstance(renderer, ReadingsRenderer)
    world = renderer.world_image()
    assert world.shape == obs.shape and not np.array_equal(world, obs)
    noisy = make_env("reach-3dof", domain="readings:realistic:0.1", image_size=32).reset(seed=0)[0]
    assert not np.array_equal(noisy, obs)


@pytest.mark.parametrize(
    ("domain", "match"),
    [
        ("readings:", "readings:WORLD"),
        ("readings:sim:lots", "not a number"),
        ("readings:sim:-1", ">= 0"),
        ("readings:synthetic", "rendered one"),
        ("readings:mars", "unknown domain 'mars'"),
        ("rooms/none.yaml", "not found"),
        ("realistic~light", "domain 'realistic~light': unknown appearance field 'light'"),
        ("realistic~lighting.glow", "lighting has count"),
        ("synthetic~lighting", "'synthetic' is not an appearance domain"),
        ("mars~camera", "'mars' is not an appearance domain"),
        ("realistic~", "BASE~FIELD"),
        ("realistic~camera+", "BASE~FIELD"),
        ("readings:realistic~light", "unknown appearance field 'light'"),
    ],
)
def test_bad_domain_names_are_refused(domain: str, match: str) -> None:
    with pytest.raises((ValueError, FileNotFoundError), match=match):
        make_env("reach-3dof", domain=domain)


def test_dm_control_tasks_refuse_arm_only_domains() -> None:
    with pytest.raises(ValueError, match="needs an arm task"):
        make_env("dmc-reacher-easy", domain="synthetic")


def test_appearance_file_as_domain(tmp_path) -> None:
    path = tmp_path / "green.toml"
    path.write_text("[colors]\ntarget = [0.1, 0.9, 0.1]\n")
    env = make_env("reach-3dof", domain=str(path), image_size=32)
    obs, _ = env.reset(seed=0)
    sim = make_env("reach-3dof", domain="sim", image_size=32).reset(seed=0)[0]
    assert obs.shape == sim.shape and not np.array_equal(obs, sim)


def test_canonical_fields_domain_takes_back_what_it_names() -> None:
    """``realistic~GROUPS`` with every group set back renders exactly ``sim``; one group set
    back changes the image and keeps the episode."""
    groups = appearance_groups()

    def first(domain: str) -> tuple[np.ndarray, dict]:
        env = make_env("reach-3dof", domain=domain, image_size=32)
        obs, info = env.reset(seed=3)
        env.close()
        return obs, info

    sim, sim_info = first("sim")
    assert np.array_equal(first("realistic~" + "+".join(groups))[0], sim)
    realistic, _ = first("realistic")
    no_camera, info = first("realistic~camera")
    assert not np.array_equal(no_camera, realistic) and not np.array_equal(no_camera, sim)
    assert np.array_equal(info["joint_angles"], sim_info["joint_angles"])
    assert np.array_equal(info["target"], sim_info["target"])
    assert np.array_equal(first("readings:realistic~camera")[0], first("readings:realistic")[0])


def test_canonical_fields_of_an_appearance_file(tmp_path) -> None:
    path = tmp_path / "green.toml"
    path.write_text("[colors]\ntarget = [0.1, 0.9, 0.1]\n")
    env = make_env("reach-3dof", domain=f"{path}~colors", image_size=32)
    sim = make_env("reach-3dof", domain="sim", image_size=32).reset(seed=0)[0]
    assert np.array_equal(env.reset(seed=0)[0], sim)


def test_star_expands_to_one_domain_per_group_that_differs() -> None:
    assert expand_domains(["sim", "dim-room~*", "moved-camera~*"]) == [
        "sim",
        "dim-room~lighting",
        "dim-room~effects",
        "moved-camera~camera",
    ]
    assert len(domain_list("realistic~*")) == 10
    with pytest.raises(ValueError, match="'synthetic' is not an appearance domain"):
        domain_list("sim,synthetic~*")
