"""The scene builder, the asset path helper and the GL backend choice."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reach.sim import gl
from reach.sim.assets import asset_path, assets_dir
from reach.sim.model import build_model
from reach.sim.physics import ArmPhysics
from reach.sim.registry import get_task
from reach.sim.task import planar_chain


@pytest.mark.parametrize("task", ["reach-3dof", "reach-2dof"])
def test_mujoco_kinematics_match_planar_chain(task: str) -> None:
    cfg = get_task(task).config
    physics = ArmPhysics(build_model(cfg))
    assert physics.n_joints == cfg.n_joints
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-2, 2, cfg.n_joints)
        physics.set_joint_angles(q)
        np.testing.assert_allclose(physics.joint_xy(), planar_chain(q, cfg.link_lengths), atol=1e-9)


def test_offscreen_buffer_is_sized_to_the_observation() -> None:
    model = build_model(get_task("reach-3dof").config, width=48, height=40)
    assert (model.vis.global_.offwidth, model.vis.global_.offheight) == (48, 40)
    assert model.vis.quality.shadowsize == 0 and model.vis.quality.offsamples == 0


def test_assets_are_found_through_one_helper() -> None:
    assert asset_path("scene.xml").parent == assets_dir()
    with pytest.raises(FileNotFoundError, match=r"nope\.xml"):
        asset_path("nope.xml")


def test_broken_asset_is_refused_clearly(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "scene.xml").write_text("<mujoco><worldbody><geom type='sphere'")
    (tmp_path / "arm.xml").write_text(asset_path("arm.xml").read_text())
    monkeypatch.setenv("REACH_ASSETS", str(tmp_path))
    with pytest.raises(ValueError, match=r"cannot load MJCF .*scene\.xml"):
        build_model(get_task("reach-3dof").config)


def test_missing_asset_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"arm\.xml"):
        build_model(get_task("reach-3dof").config, arm_file=tmp_path / "arm.xml")


def test_zero_image_size_is_refused() -> None:
    with pytest.raises(ValueError, match="image size"):
        build_model(get_task("reach-3dof").config, width=0)


def test_configure_respects_the_users_choice(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    assert gl.configure() == "osmesa"
    assert os.environ["PYOPENGL_PLATFORM"] == "osmesa"


def test_failed_gl_backend_gives_help(monkeypatch: pytest.MonkeyPatch) -> None:
    import mujoco

    from reach.sim.render import MujocoRenderer, RenderSettings

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("eglInitialize failed")

    physics = ArmPhysics(build_model(get_task("reach-3dof").config))
    monkeypatch.setattr(mujoco, "Renderer", broken)
    renderer = MujocoRenderer(physics.model, physics.data, RenderSettings())
    with pytest.raises(gl.RenderBackendError, match=r"libegl1 .*MUJOCO_GL=egl"):
        renderer.render()


@pytest.mark.skipif(gl._osmesa_available(), reason="OSMesa is installed here")
def test_missing_backend_fails_with_help_in_a_fresh_process() -> None:
    env = {**os.environ, "MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    code = "import reach, gymnasium as g; e = g.make('reach/Reach3DoF-v0'); e.reset(seed=0)"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "libosmesa6" in proc.stderr or "OSMesa" in proc.stderr
