"""reach: vision-based robotic reaching with deep reinforcement learning.

Importing ``reach`` selects a headless GL backend (before ``mujoco`` is imported) and
registers the gymnasium environments under the ``reach/`` namespace. It also asks PyTorch's
CPU allocator to back tensors of 2 MB and more with transparent huge pages
(``THP_MEM_ALLOC_ENABLE=1``, unless set). PyTorch reads it when ``torch`` is first
imported, so only if ``reach`` comes first (measured: set after ``import torch``, it had no
effect). With it, a fresh 64 MB batch tensor costs 32 page faults instead of 16,384, and
its uint8-to-float conversion took 13 ms instead of 72 ms (BENCHMARKS.md, issue 4).
"""

import os as _os

_os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")

from reach.sim import gl as _gl

_gl.configure()
_gl.import_mujoco()

from reach.sim import register_envs  # noqa: E402  (must follow the GL choice)

register_envs()

__version__ = "0.1.0"
__all__ = ["__version__"]
