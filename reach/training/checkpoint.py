"""Checkpoints: torch files loaded with ``weights_only=True``, written atomically."""

from __future__ import annotations

import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from reach.io import atomic_write_bytes

FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint that is corrupt, not ours, or from another configuration."""


def save_checkpoint(payload: dict[str, Any], *paths: Path) -> None:
    """Serialise ``payload`` (tensors, numbers, strings, lists, dicts) once and write it
    atomically to each path."""
    buf = io.BytesIO()
    torch.save({"format": FORMAT, **payload}, buf)
    data = buf.getvalue()
    for path in paths:
        atomic_write_bytes(path, data)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint safely (no arbitrary pickles) or refuse it with a clear message."""
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError, OSError) as exc:
        raise CheckpointError(f"checkpoint {path} is corrupt or not a reach checkpoint: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a reach checkpoint (format {FORMAT})")
    return data


def check_compatible(
    saved: dict[str, Any], current: dict[str, Any], keys: tuple[str, ...], path: Path
) -> None:
    """Refuse a checkpoint whose configuration differs from the current one in ``keys``."""
    diffs = [
        f"{k}: checkpoint {saved.get(k)!r}, now {current.get(k)!r}"
        for k in keys
        if saved.get(k) != current.get(k)
    ]
    if diffs:
        raise CheckpointError(f"checkpoint {path} does not match this run ({'; '.join(diffs)})")
