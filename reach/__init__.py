"""reach: vision-based robotic reaching with deep reinforcement learning.

Importing ``reach`` selects a headless GL backend (before ``mujoco`` is imported) and
registers the gymnasium environments under the ``reach/`` namespace.
"""

from reach.sim import gl as _gl

_gl.configure()
_gl.import_mujoco()

from reach.sim import register_envs  # noqa: E402  (must follow the GL choice)

register_envs()

__version__ = "0.1.0"
__all__ = ["__version__"]
