"""Offscreen rendering: renderer objects that turn the current physics state into an image.

A renderer is chosen by domain (:mod:`reach.vision.domains`), never by flags inside the
task. The MuJoCo renderer creates its GL context lazily, on the first render, in the
process that renders: an env built in a parent and used in a forked or spawned worker
never carries a GL context across, and a pickled renderer drops its context.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from reach.sim.gl import GL_HELP, RenderBackendError


@runtime_checkable
class Renderer(Protocol):
    """What an env needs from a renderer."""

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: a randomising renderer samples its appearance from ``rng``."""

    def render(self) -> np.ndarray:
        """The current frame, ``(height, width, 3)`` uint8."""

    def close(self) -> None:
        """Free GL or other resources; rendering again recreates them."""


@dataclass(frozen=True)
class RenderSettings:
    """Offscreen render settings; the costly effects are off unless a domain asks."""

    width: int = 64
    """Image width in pixels."""
    height: int = 64
    """Image height in pixels."""
    camera: str = "fixed"
    """Name of the model camera to render from."""
    shadows: bool = False
    """Shadow mapping (up to 30x slower on a software rasteriser at 64x64)."""
    reflections: bool = False
    """Planar reflections of reflective materials."""
    skybox: bool = False
    """Draw the skybox texture, if the model has one."""
    shadow_size: int = 1024
    """Shadow map size when ``shadows`` is on."""

    def validate(self) -> None:
        """Refuse sizes a GL buffer cannot have."""
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"image {name} must be a positive integer, got {value!r}")


class MujocoRenderer:
    """MuJoCo offscreen render of ``(model, data)`` from a fixed camera."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, settings: RenderSettings):
        settings.validate()
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, settings.camera) < 0:
            raise ValueError(f"model has no camera named {settings.camera!r}")
        self.model = model
        self.data = data
        self.settings = settings
        # The MjrContext reads these when it is created; size the buffer to the image.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, settings.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, settings.height)
        model.vis.quality.offsamples = 0
        model.vis.quality.shadowsize = settings.shadow_size if settings.shadows else 0
        self._option: mujoco.MjvOption | None = None
        self._renderer: mujoco.Renderer | None = None
        self._pid: int | None = None

    def _context(self) -> mujoco.Renderer:
        if self._renderer is not None and self._pid == os.getpid():
            return self._renderer
        # A context inherited through fork belongs to the parent: drop it, never free it here.
        self._renderer = None
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        try:
            renderer = mujoco.Renderer(self.model, self.settings.height, self.settings.width)
        except Exception as exc:
            raise RenderBackendError(
                f"MuJoCo offscreen rendering failed with MUJOCO_GL={backend}: {exc}. {GL_HELP}"
            ) from exc
        option = mujoco.MjvOption()
        option.sitegroup[:] = 0  # sites are markers for code, not part of the scene
        flags = renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.settings.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.settings.reflections
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.settings.skybox
        self._renderer, self._option, self._pid = renderer, option, os.getpid()
        return renderer

    def reset(self, rng: np.random.Generator) -> None:
        """Fixed appearance: nothing to sample."""

    def upload_textures(self, texture_ids: list[int]) -> None:
        """Send rewritten ``model.tex_data`` to the GPU (a context made later reads it anyway)."""
        if not texture_ids or self._renderer is None or self._pid != os.getpid():
            return
        self._renderer._gl_context.make_current()  # mujoco.Renderer keeps these private
        for tex in texture_ids:
            mujoco.mjr_uploadTexture(self.model, self._renderer._mjr_context, tex)

    def render(self) -> np.ndarray:
        """Render the current state of ``data``."""
        renderer = self._context()
        renderer.update_scene(self.data, camera=self.settings.camera, scene_option=self._option)
        return renderer.render()

    def close(self) -> None:
        """Free the GL context (only in the process that created it)."""
        if self._renderer is not None and self._pid == os.getpid():
            self._renderer.close()
        self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.update(_renderer=None, _option=None, _pid=None)
        return state
