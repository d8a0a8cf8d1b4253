"""``reach demo``: the README's main job, small enough for a 2-core CPU.

Until the agents and evaluation land it measures the simulator against its peers and
writes example frames; it grows into the short study as later issues land.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from reach.bench.env import BenchEnvConfig
from reach.bench.env import run as bench_env
from reach.vision.domains import domain_names
from reach.vision.frames import FramesConfig
from reach.vision.frames import run as frames


@dataclass(frozen=True)
class DemoConfig:
    """Run the small end-to-end job: env benchmark against peers, then an example frame grid."""

    out: Path = Path("demo")
    """Folder for the outputs (bench_env.json, frames.png)."""
    seed: int = 0
    """Seed of every episode and action sequence."""


def run(cfg: DemoConfig) -> None:
    """Benchmark the pixel env briefly and write a frame grid of every domain."""
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    cfg.out.mkdir(parents=True, exist_ok=True)
    bench_env(
        BenchEnvConfig(
            steps=1000, peer_steps=150, rounds=1, seed=cfg.seed, json_out=cfg.out / "bench_env.json"
        )
    )
    frames(FramesConfig(out=cfg.out / "frames.png", domains=",".join(domain_names()), seed=cfg.seed))
    print(f"demo outputs in {cfg.out}/")
