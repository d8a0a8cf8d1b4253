"""reach: vision-based robotic reaching with deep reinforcement learning.

Importing ``reach`` selects a headless GL backend (before ``mujoco`` is imported) and
registers the gymnasium environments under the ``reach/`` namespace. It also asks PyTorch's
CPU allocator to back tensors of 2 MB and more with transparent huge pages
(``THP_MEM_ALLOC_ENABLE=1``, unless set). PyTorch reads it when ``torch`` is first
imported, so it takes effect only if ``reach`` comes first. A fresh batch tensor then costs
a page fault per 2 MB instead of one per 4 kB, which makes the replay's uint8-to-float
conversion of a batch several times faster (BENCHMARKS.md has the measurement).
"""

import os as _os

_os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")

from reach.sim import gl as _gl

_gl.configure()
_gl.import_mujoco()

from reach.sim import register_envs  # noqa: E402  (must follow the GL choice)
from reach.vision import domains as _domains  # noqa: E402, F401  (installs the envs' domains)

register_envs()

__version__ = "0.1.0"
__all__ = ["__version__"]
