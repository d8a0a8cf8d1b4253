"""``reach frames``: a grid of observations, one row per domain, one column per episode."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from reach.io import atomic_write_bytes
from reach.sim import get_task, make_env
from reach.vision.domains import domain_list


@dataclass(frozen=True)
class FramesConfig:
    """Write a PNG grid of first observations: one row per domain, one column per episode."""

    out: Path
    """PNG file to write."""
    task: str = "reach-3dof"
    """Registered task name."""
    domains: str = "synthetic,sim,randomized,realistic"
    """Comma-separated domains, one row each (names, appearance files, readings:WORLD, BASE~FIELD, BASE~*)."""
    episodes: int = 6
    """Episodes (columns) per domain; episode i uses seed ``seed + i`` in every row."""
    seed: int = 0
    """First episode seed."""
    image_size: int = 64
    """Observation size in pixels."""
    scale: int = 2
    """Each observation is enlarged this many times (nearest neighbour) in the grid."""

    def domain_list(self) -> list[str]:
        """The domains, validated."""
        return domain_list(self.domains)


def observation_grid(cfg: FramesConfig) -> np.ndarray:
    """RGB uint8 grid of first observations with a label column."""
    domains = cfg.domain_list()
    get_task(cfg.task)
    if cfg.episodes < 1 or cfg.scale < 1:
        raise ValueError("episodes and scale must be at least 1")
    tile = cfg.image_size * cfg.scale
    label_w = 130
    rows = []
    for domain in domains:
        env = make_env(cfg.task, obs_mode="pixels", domain=domain, image_size=cfg.image_size)
        tiles = []
        for i in range(cfg.episodes):
            obs, _ = env.reset(seed=cfg.seed + i)
            tiles.append(cv2.resize(obs, (tile, tile), interpolation=cv2.INTER_NEAREST))
        env.close()
        label = np.full((tile + 4, label_w, 3), 255, np.uint8)
        domain = Path(domain).stem if domain.lower().endswith((".yaml", ".yml", ".toml")) else domain
        cv2.putText(
            label,
            domain,
            (6, tile // 2 + 7),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
        rows.append(
            np.hstack([label, *[np.pad(t, ((2, 2), (2, 2), (0, 0)), constant_values=255) for t in tiles]])
        )
    width = max(r.shape[1] for r in rows)
    return np.vstack(
        [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    )


def write_png(path: Path, rgb: np.ndarray) -> Path:
    """Encode an RGB image as PNG and write it atomically."""
    _check_png(path)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"could not encode {path}")
    return atomic_write_bytes(path, buf.tobytes())


def _check_png(path: Path) -> None:
    if path.suffix.lower() != ".png":
        raise ValueError(f"out: expected a .png path, got {path}")


def run(cfg: FramesConfig) -> Path:
    """Build the grid and write it to ``cfg.out``."""
    _check_png(cfg.out)
    path = write_png(cfg.out, observation_grid(cfg))
    print(f"wrote {path}")
    return path
