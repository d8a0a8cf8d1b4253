"""Headless OpenGL backend selection for MuJoCo offscreen rendering.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and PyOpenGL fixes its
platform at its own first import, so the choice must be made before either happens:
``reach/__init__.py`` calls :func:`configure` first thing. A backend cannot be switched
inside a running process afterwards, which is why the probe below is a cheap ``ctypes``
check of the system libraries instead of a trial render.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

BACKENDS = ("egl", "osmesa")

GL_HELP = (
    "Headless rendering needs EGL or OSMesa. Install the system libraries "
    "(Debian/Ubuntu: `apt-get install libegl1 libgl1 libgl1-mesa-dri libosmesa6`) and set "
    "MUJOCO_GL=egl (or MUJOCO_GL=osmesa with PYOPENGL_PLATFORM=osmesa) before Python starts. "
    "A machine with a display may use MUJOCO_GL=glfw."
)


class RenderBackendError(RuntimeError):
    """No OpenGL backend could create an offscreen context."""


def _egl_available() -> bool:
    name = ctypes.util.find_library("EGL")
    if name is None:
        return False
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        return False
    # A library that loads but has no display (no driver) is no use: ask for the default one.
    get_display = lib.eglGetDisplay
    get_display.restype = ctypes.c_void_p
    get_display.argtypes = [ctypes.c_void_p]
    return bool(get_display(None))


def _osmesa_available() -> bool:
    name = ctypes.util.find_library("OSMesa")
    if name is None:
        return False
    try:
        ctypes.CDLL(name)
    except OSError:
        return False
    return True


def configure() -> str:
    """Choose the GL backend before ``mujoco`` is imported and return its name.

    A ``MUJOCO_GL`` set by the user is respected. Otherwise EGL is used when its library and
    a display are present, then OSMesa; when neither is, EGL is set anyway and the first
    render raises :class:`RenderBackendError` with :data:`GL_HELP`.

    Also sets ``LP_NUM_THREADS=0`` unless given: Mesa's software rasteriser otherwise
    spawns one thread per core, which at 64x64 costs more in hand-offs than it saves
    (measured 2x slower) and competes with vector-env workers for the same cores.
    """
    os.environ.setdefault("LP_NUM_THREADS", "0")
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        if chosen == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        return chosen
    if "mujoco" in sys.modules:
        # Too late to choose; mujoco already picked its default. Leave it as it is.
        return os.environ.get("MUJOCO_GL", "")
    chosen = "egl" if _egl_available() or not _osmesa_available() else "osmesa"
    os.environ["MUJOCO_GL"] = chosen
    os.environ.setdefault("PYOPENGL_PLATFORM", chosen)
    return chosen


def import_mujoco() -> None:
    """Import ``mujoco`` once, turning a broken GL backend into :class:`RenderBackendError`.

    ``mujoco`` loads its GL backend at import, so a missing library fails there, deep in
    PyOpenGL, with a message that names neither the variable nor the package to install.
    """
    if "mujoco" in sys.modules:
        return
    try:
        import mujoco  # noqa: F401
    except (ImportError, AttributeError, RuntimeError, OSError) as exc:
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        raise RenderBackendError(f"cannot load MuJoCo with MUJOCO_GL={backend}: {exc!r}. {GL_HELP}") from exc
