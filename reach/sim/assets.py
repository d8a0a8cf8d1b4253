"""The one path helper for the MJCF scene parts under ``assets/``."""

from __future__ import annotations

import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent


def assets_dir() -> Path:
    """Return the folder holding the scene parts.

    Looked up in order: ``$REACH_ASSETS``; ``reach/_assets`` (inside an installed wheel);
    ``assets/`` at the repository root (a source checkout or editable install).
    """
    override = os.environ.get("REACH_ASSETS")
    candidates = [Path(override)] if override else []
    candidates += [_PACKAGE / "_assets", _PACKAGE.parent / "assets"]
    for path in candidates:
        if (path / "scene.xml").is_file():
            return path
    tried = ", ".join(str(p) for p in candidates)
    raise FileNotFoundError(f"reach assets not found (looked for scene.xml in: {tried})")


def asset_path(name: str) -> Path:
    """Return the path of one asset file, refusing a missing one by name."""
    path = assets_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"asset {name!r} not found at {path}")
    return path
