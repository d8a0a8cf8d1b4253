"""Domains: a name that chooses the renderer (and its appearance) for an env.

Every env asks :func:`make_renderer` for its renderer; the task never branches on vision.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco

from reach.sim.registry import refuse_unknown
from reach.sim.render import MujocoRenderer, Renderer, RenderSettings


@dataclass(frozen=True)
class RenderTarget:
    """What a domain's renderer draws: a compiled scene and its live state."""

    model: mujoco.MjModel
    data: mujoco.MjData
    width: int
    height: int
    camera: str = "fixed"


def _sim(target: RenderTarget) -> Renderer:
    """Clean MuJoCo render with the scene's canonical appearance and no costly effects."""
    settings = RenderSettings(width=target.width, height=target.height, camera=target.camera)
    return MujocoRenderer(target.model, target.data, settings)


DOMAINS: dict[str, Callable[[RenderTarget], Renderer]] = {"sim": _sim}


def domain_names() -> list[str]:
    """Registered domain names."""
    return list(DOMAINS)


def check_domain(name: str) -> None:
    """Raise a clear error for an unknown domain, listing the valid ones."""
    if name not in DOMAINS:
        raise refuse_unknown("domain", name, domain_names())


def make_renderer(name: str, target: RenderTarget) -> Renderer:
    """The renderer of domain ``name`` for ``target`` (no GL work happens here)."""
    check_domain(name)
    return DOMAINS[name](target)
