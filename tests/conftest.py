"""Test set-up: headless GL before anything imports mujoco, and small shared helpers."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import reach  # noqa: F401  (registers the envs)
