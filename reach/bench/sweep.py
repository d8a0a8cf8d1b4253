"""``reach bench sweep``: a local Ray sweep of a small grid against running the same trials
one after another, in one run.

The sequential baseline calls the same trial function in this process, one trial at a
time, each with every core for torch (what ``reach train`` then ``reach eval`` would
get). The sweep starts its embedded Ray inside the timed span, so its start-up counts.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from reach.bench.common import machine
from reach.io import atomic_write_json
from reach.sweep import Resources, SweepConfig, load_sweep, run_sweep, run_trial, trials

GRID_TOML = """agents = ["dqn"]
tasks = ["{task}"]
train_domains = ["sim", "synthetic"]
eval_domains = ["sim"]
seeds = [0, 1]
steps = {steps}
eval_episodes = {episodes}

[resources]
cpus = 1

[train]
eval_every = {steps}
eval_episodes = 5
checkpoint_every = {steps}
"""


@dataclass(frozen=True)
class BenchSweepConfig:
    """Wall clock of a 2-worker local Ray sweep of 4 trials against the same 4 one after another."""

    task: str = "reach-3dof"
    """Task of the grid (DQN on pixels; domains sim and synthetic, seeds 0 and 1)."""
    steps: int = 4000
    """Training steps per trial."""
    episodes: int = 20
    """Evaluation episodes per trial."""
    workers: int = 2
    """CPUs of the embedded Ray (one trial per CPU)."""
    json_out: Path | None = None
    """Also write the figures to this JSON file."""


def run(cfg: BenchSweepConfig) -> dict[str, object]:
    """Time both and print the ratio."""
    if cfg.steps < 1 or cfg.episodes < 1 or cfg.workers < 1:
        raise ValueError("steps, episodes and workers must be at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sweep_file = root / "grid.toml"
        sweep_file.write_text(GRID_TOML.format(task=cfg.task, steps=cfg.steps, episodes=cfg.episodes))
        spec = load_sweep(sweep_file)
        grid = trials(spec)
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        sequential_spec = dataclasses.replace(spec, resources=Resources(cpus=float(cores)))
        start = time.perf_counter()
        for trial in grid:
            run_trial(sequential_spec.to_json(), asdict(trial), str(root / "sequential"))
        sequential = time.perf_counter() - start
        start = time.perf_counter()
        run_sweep(SweepConfig(config=sweep_file, out=root / "sweep", num_cpus=cfg.workers, progress=False))
        swept = time.perf_counter() - start
    result = {
        "benchmark": "sweep",
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
        "machine": machine(),
        "trials": len(grid),
        "sequential_s": sequential,
        "sweep_s": swept,
        "ratio": swept / sequential,
    }
    m = result["machine"]
    print(f"\nreach bench sweep | {m['cores']} cores, {m['cpu']}, {m['date']}")
    print(f"  {len(grid)} trials of {cfg.steps} steps + {cfg.episodes} eval episodes (DQN, {cfg.task})")
    print(f"  one after another ({cores} torch threads each): {sequential:7.1f} s")
    print(f"  local Ray sweep, {cfg.workers} workers:        {swept:7.1f} s  ({swept / sequential:.2f}x)")
    if cfg.json_out:
        atomic_write_json(cfg.json_out, result)
    return result
