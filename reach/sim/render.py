"""Offscreen rendering: renderer objects that turn the current physics state into an image.

A renderer is chosen by domain, never by flags inside the task: the vision package
resolves a domain name (:func:`provide_domains`, :mod:`reach.vision.domains`). The MuJoCo
renderer creates its GL context lazily, on the first render, in the
process that renders: an env built in a parent and used in a forked or spawned worker
never carries a GL context across, and a pickled renderer drops its context.
"""

from __future__ import annotations

import hashlib
import os
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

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
class RenderTarget:
    """What a domain's renderer draws: a compiled scene, its live state and, for the arm
    tasks, the arm's queries (an :class:`reach.sim.physics.ArmPhysics`; ``None`` for the
    dm_control tasks)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    width: int
    height: int
    camera: str = "fixed"
    physics: Any = None


@dataclass(frozen=True)
class Domains:
    """How an env turns its ``domain`` name into a renderer. The layer above provides it
    (:mod:`reach.vision.domains`, imported by ``import reach``), so the simulator imports
    nothing of the vision package."""

    check: Callable[[str], None]
    """Refuse a domain that cannot be built, before any GL work."""
    renderer: Callable[[str, RenderTarget], Renderer]
    """The domain's renderer for a target."""
    target_color: Callable[[Renderer], np.ndarray]
    """The target's nominal colour in the renderer's current room."""


_PROVIDED: list[Domains] = []


def provide_domains(domains: Domains) -> None:
    """Install the domain resolver (the vision package does, once, when imported)."""
    _PROVIDED[:] = [domains]


def domains() -> Domains:
    """The installed domain resolver."""
    if not _PROVIDED:
        raise RuntimeError("no domains are installed: import reach (it installs reach.vision's)")
    return _PROVIDED[0]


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


def model_fingerprint(model: mujoco.MjModel) -> str:
    """Digest of the whole compiled model (``mj_saveModel`` bytes): equal digests, equal models."""
    buf = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return hashlib.blake2b(buf.tobytes(), digest_size=16).hexdigest()


@dataclass
class _Shared:
    """One GL context that several renderers of equal models render through."""

    renderer: mujoco.Renderer
    users: int


class _ContextPool:
    """This process's shared GL contexts, keyed by render settings and model fingerprint.

    Each context costs about 85 ms to make and, more to the point, a process with 16 envs
    each holding its own context rendered at 0.66x the speed of one env (mjr_render 0.34
    against 0.20 ms, `reach bench env` machine): every context has its own framebuffers,
    textures and meshes, so the caches go cold at each switch. Envs whose models are equal
    byte for byte draw the same textures and meshes, so one context serves them all: 16
    envs then ran at 0.93x one env. A pool inherited through fork belongs to the parent
    and is dropped, never freed, in the child.
    """

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.entries: dict[tuple, _Shared] = {}

    def _here(self) -> dict[tuple, _Shared]:
        if self.pid != os.getpid():
            self.pid, self.entries = os.getpid(), {}
        return self.entries

    def acquire(self, key: tuple, make: Callable[[], mujoco.Renderer]) -> mujoco.Renderer:
        """The context for ``key``, made with ``make`` if this process has none yet."""
        entries = self._here()
        entry = entries.get(key)
        if entry is None:
            entry = entries[key] = _Shared(make(), 0)
        entry.users += 1
        return entry.renderer

    def release(self, key: tuple) -> None:
        """One user fewer; the last one frees the context."""
        entries = self._here()
        entry = entries.get(key)
        if entry is None:
            return
        entry.users -= 1
        if entry.users <= 0:
            del entries[key]
            entry.renderer.close()

    def __len__(self) -> int:
        return len(self._here())


CONTEXTS = _ContextPool()


class MujocoRenderer:
    """MuJoCo offscreen render of ``(model, data)`` from a fixed camera.

    ``share_context``: render through the process's shared context for an equal model (see
    :class:`_ContextPool`). Only for renderers that never rewrite their model after the
    first render (the ``sim`` domain): an appearance domain changes colours, textures and
    texture bindings per episode, and MuJoCo's GL state after such changes can differ from
    a fresh context's (see :func:`reach.vision.apply.apply`), so those keep their own.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        settings: RenderSettings,
        share_context: bool = False,
    ):
        settings.validate()
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, settings.camera)
        if camera_id < 0:
            raise ValueError(f"model has no camera named {settings.camera!r}")
        self.model = model
        self.data = data
        self.settings = settings
        self.share_context = share_context
        # The MjrContext reads these when it is created; size the buffer to the image.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, settings.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, settings.height)
        model.vis.quality.offsamples = 0
        model.vis.quality.shadowsize = settings.shadow_size if settings.shadows else 0
        self._camera_id = camera_id
        self._option: mujoco.MjvOption | None = None
        self._camera: mujoco.MjvCamera | None = None
        self._renderer: mujoco.Renderer | None = None
        self._release: weakref.finalize | None = None  # set while on a shared context
        self._pid: int | None = None

    def _make_context(self) -> mujoco.Renderer:
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        try:
            renderer = mujoco.Renderer(self.model, self.settings.height, self.settings.width)
        except Exception as exc:
            raise RenderBackendError(
                f"MuJoCo offscreen rendering failed with MUJOCO_GL={backend}: {exc}. {GL_HELP}"
            ) from exc
        flags = renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.settings.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.settings.reflections
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.settings.skybox
        return renderer

    def _forget(self) -> None:
        """Drop the context without freeing it (after a fork it is the parent's); a detached
        release no longer runs when this renderer is collected."""
        if self._release is not None:
            self._release.detach()
        self._renderer, self._release = None, None

    def _context(self) -> mujoco.Renderer:
        if self._renderer is not None and self._pid == os.getpid():
            return self._renderer
        self._forget()  # a context inherited through fork belongs to the parent
        if self.share_context:
            key = (self.settings, model_fingerprint(self.model))
            renderer = CONTEXTS.acquire(key, self._make_context)
            # An env dropped without close() still gives its share back when collected.
            self._release = weakref.finalize(self, CONTEXTS.release, key)
            self._release.atexit = False
        else:
            renderer = self._make_context()
        option = mujoco.MjvOption()
        option.sitegroup[:] = 0  # sites are markers for code, not part of the scene
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        camera.fixedcamid = self._camera_id
        self._renderer, self._option, self._camera = renderer, option, camera
        self._pid = os.getpid()
        return renderer

    def reset(self, rng: np.random.Generator) -> None:
        """Fixed appearance: nothing to sample."""

    def upload_textures(self, texture_ids: list[int]) -> None:
        """Send rewritten ``model.tex_data`` to the GPU (a context made later reads it anyway)."""
        if not texture_ids or self._renderer is None or self._pid != os.getpid():
            return
        if self._release is not None:  # a shared context holds the old pixels for other users
            self.close()
            self.share_context = False
            return
        self._renderer._gl_context.make_current()  # mujoco.Renderer keeps these private
        for tex in texture_ids:
            mujoco.mjr_uploadTexture(self.model, self._renderer._mjr_context, tex)

    def render(self) -> np.ndarray:
        """Render the current state of ``data``."""
        renderer = self._context()
        # This renderer's own model, not the context's: a shared context only holds the
        # textures and meshes, which equal models have in common.
        mujoco.mjv_updateScene(
            self.model,
            self.data,
            self._option,
            None,
            self._camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            renderer.scene,
        )
        return renderer.render()

    def close(self) -> None:
        """Free the GL context (only in the process that created it)."""
        if self._renderer is not None and self._pid == os.getpid():
            if self._release is not None:
                self._release()  # runs CONTEXTS.release once
            else:
                self._renderer.close()
        self._forget()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.update(_renderer=None, _option=None, _camera=None, _release=None, _pid=None)
        return state
