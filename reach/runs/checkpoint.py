"""Checkpoints: torch files loaded with ``weights_only=True``, written atomically, and
verified before use: every member of the archive must pass its CRC and every floating-point
tensor must be finite, so bytes damaged on disk are refused by name, never trained on."""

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


def _verify_archive(path: Path, data: bytes) -> None:
    """Refuse an archive that is not a zip or holds a member that fails its CRC."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            bad = archive.testzip()
    except (zipfile.BadZipFile, EOFError) as exc:
        raise CheckpointError(f"checkpoint {path} is corrupt or not a reach checkpoint: {exc}") from exc
    except (RuntimeError, ValueError, zipfile.LargeZipFile) as exc:  # a damaged member header
        raise CheckpointError(f"checkpoint {path} is damaged: {exc}") from exc
    if bad is not None:
        raise CheckpointError(f"checkpoint {path} is damaged: its member {bad} fails its CRC check")


def _non_finite(value: Any, where: str = "") -> str | None:
    """The first place in a payload holding a floating-point tensor with NaN or infinity."""
    if isinstance(value, torch.Tensor):
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            return where or "(top level)"
    elif isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{where}[{i}]")
            if found:
                return found
    return None


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint safely (no arbitrary pickles) after verifying it, or refuse it with
    a clear message."""
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        raw = path.read_bytes()  # read once: verified, then loaded
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path} is corrupt or not a reach checkpoint: {exc}") from exc
    _verify_archive(path, raw)
    try:
        data = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError, OSError) as exc:
        raise CheckpointError(f"checkpoint {path} is corrupt or not a reach checkpoint: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a reach checkpoint (format {FORMAT})")
    bad = _non_finite(data.get("agent_state"), "agent_state")
    if bad:
        raise CheckpointError(f"checkpoint {path} is damaged: {bad} holds NaN or infinite values")
    return data


def load_into(target: Any, state: Any, path: Path | str) -> None:
    """``target.load_state_dict(state)``, refused by name when the checkpoint's tensors are
    of another network (missing or unexpected keys, other shapes)."""
    try:
        target.load_state_dict(state)
    except (RuntimeError, KeyError, ValueError, TypeError, AttributeError) as exc:
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        detail = (lines[1] if len(lines) > 1 else lines[0] if lines else type(exc).__name__)[:200]
        raise CheckpointError(f"checkpoint {path} is of another network: {detail}") from None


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
