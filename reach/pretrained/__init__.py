"""Pretrained policies shipped inside the package: ``pretrained:NAME`` wherever a run
directory is read (``reach eval``, ``reach record``, ``reach report``).

Each one is a folder ``reach/pretrained/NAME/`` laid out as a run directory (config.json,
checkpoints/latest.pt) with ``pretrained.json`` beside it: the recipe and command that
trained it and the success it scored when it was shipped (domain, episodes, evaluation
seed, interval). The checkpoints hold the policy's weights only (no optimiser moments or
replay), are verified and loaded with ``weights_only=True`` like any checkpoint, and are
written by ``scripts/export_pretrained.py``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PREFIX = "pretrained:"
ROOT = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Pretrained:
    """One shipped policy."""

    name: str
    path: Path
    meta: dict[str, Any]

    @property
    def size_bytes(self) -> int:
        """Bytes on disk of its files."""
        return sum(p.stat().st_size for p in self.path.rglob("*") if p.is_file())


def available() -> dict[str, Pretrained]:
    """The shipped policies by name."""
    found = {}
    for meta_file in sorted(ROOT.glob("*/pretrained.json")):
        found[meta_file.parent.name] = Pretrained(
            meta_file.parent.name, meta_file.parent, json.loads(meta_file.read_text())
        )
    return found


def resolve(path: Path | str) -> Path:
    """The folder of ``pretrained:NAME`` (or a file in it, ``pretrained:NAME/checkpoints/...``);
    any other path unchanged. An unknown name is refused, listing the shipped ones."""
    text = str(path)
    if not text.startswith(PREFIX):
        return Path(path)
    name, _, rest = text[len(PREFIX) :].partition("/")
    shipped = available()
    if name not in shipped:
        names = ", ".join(PREFIX + n for n in shipped) or "none"
        raise ValueError(f"unknown pretrained policy {PREFIX + name!r}; shipped: {names}")
    return shipped[name].path / rest if rest else shipped[name].path


def portable(path: Path | str) -> str:
    """``path`` as an eval JSON stores it: ``pretrained:NAME[/rest]`` for a shipped policy's
    folder or a file in it, so the JSON names the policy on any install; else the path as
    given."""
    text = str(path)
    if text.startswith(PREFIX):
        return text
    try:
        parts = Path(path).resolve().relative_to(ROOT).parts
    except ValueError:
        return text
    return PREFIX + "/".join(parts) if parts else text


def shipped_name(path: Path | str) -> str | None:
    """``pretrained:NAME`` when ``path`` names a shipped policy (as ``pretrained:NAME`` or as
    its folder under this install), else ``None``."""
    text = portable(path)
    return text.partition("/")[0] if text.startswith(PREFIX) else None


@dataclass(frozen=True)
class PretrainedConfig:
    """List the pretrained policies shipped with reach: each one's recorded success and the
    command that trained it (use one as pretrained:NAME wherever a run directory goes)."""


def run(_: PretrainedConfig) -> None:
    """Print each shipped policy."""
    shipped = available()
    if not shipped:
        print("no pretrained policies are shipped with this reach")
        return
    for name, p in shipped.items():
        rec = p.meta["recorded"]
        lo, hi = rec["ci95"]
        print(f"{PREFIX}{name}  ({p.size_bytes / 1e6:.1f} MB)")
        print(f"  {p.meta['about']}")
        print(
            f"  recorded: {rec['success_rate']:.0%} [{lo:.0%}, {hi:.0%}] greedy success on "
            f"{rec['domain']}, {rec['episodes']} episodes, reach eval --seed {rec['seed']}"
        )
        print(f"  trained by: {p.meta['command']}")
        print(f"  try: reach eval {PREFIX}{name} --domains {rec['domain']} --episodes 20 --out eval.json")
