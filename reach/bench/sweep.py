"""``reach bench sweep``: a local Ray sweep of a small grid against running the same trials
one after another, in one run.

Two sequential baselines call the same trial function in this process, one trial at a
time: first each trial with every core for torch (what ``reach train`` then ``reach eval``
would get; the headline ratio), then each with the sweep file's own resources (one CPU,
one torch thread; ``--no-same-resources`` leaves it out). The sweep starts its embedded
Ray inside the timed span, so its start-up counts. ``--rounds N`` interleaves the timings N
times and reports medians, the machine being noisy.
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from reach.bench.common import machine, median_of_rounds
from reach.cores import machine_cores
from reach.experiments.sweep import Resources, SweepConfig, load_sweep, run_sweep, run_trial, trials
from reach.io import atomic_write_json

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
    same_resources: bool = True
    """Also time the one-CPU-per-trial baseline (the sweep file's resources)."""
    rounds: int = 1
    """Interleaved rounds of the three timings; medians are reported (the machine is noisy)."""
    json_out: Path | None = None
    """Also write the figures to this JSON file."""


def _time_rounds(cfg: BenchSweepConfig, names: list[str]) -> tuple[dict[str, list[float]], int]:
    """Seconds of each way of running the grid in every round (interleaved, so the machine's
    drift reaches all alike), and the number of trials."""
    times: dict[str, list[float]] = {name: [] for name in names}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sweep_file = root / "grid.toml"
        sweep_file.write_text(GRID_TOML.format(task=cfg.task, steps=cfg.steps, episodes=cfg.episodes))
        spec = load_sweep(sweep_file)
        grid = trials(spec)
        specs = {
            "sequential": dataclasses.replace(spec, resources=Resources(cpus=float(machine_cores()))),
            "sequential_same_resources": spec,
        }
        for r in range(cfg.rounds):
            for name in names:
                start = time.perf_counter()
                if name == "sweep":
                    out = root / f"sweep-{r}"
                    run_sweep(SweepConfig(config=sweep_file, out=out, num_cpus=cfg.workers, progress=False))
                else:
                    for trial in grid:
                        run_trial(specs[name].to_json(), asdict(trial), str(root / f"{name}-{r}"))
                times[name].append(time.perf_counter() - start)
            print(
                f"  round {r + 1}: " + ", ".join(f"{k} {v[-1]:.1f} s" for k, v in times.items()), flush=True
            )
    return times, len(grid)


def run(cfg: BenchSweepConfig) -> dict[str, object]:
    """Time the three, interleaved over rounds, and print the median ratios."""
    if min(cfg.steps, cfg.episodes, cfg.workers, cfg.rounds) < 1:
        raise ValueError("steps, episodes, workers and rounds must be at least 1")
    names = (
        ["sequential", "sequential_same_resources", "sweep"]
        if cfg.same_resources
        else ["sequential", "sweep"]
    )
    times, n_trials = _time_rounds(cfg, names)
    ratio = {name: [w / q for w, q in zip(times["sweep"], times[name], strict=True)] for name in names[:-1]}
    med = median_of_rounds(times)
    result = {
        "benchmark": "sweep",
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
        "machine": machine(),
        "trials": n_trials,
        "rounds_s": times,
        **{f"{name}_s": med[name] for name in names},
        "ratio": statistics.median(ratio["sequential"]),
        "ratio_rounds": ratio["sequential"],
    }
    if cfg.same_resources:
        result["ratio_same_resources"] = statistics.median(ratio["sequential_same_resources"])
    m = result["machine"]
    print(f"\nreach bench sweep | {m['cores']} cores, {m['cpu']}, {m['date']}")
    print(f"  {n_trials} trials of {cfg.steps} steps + {cfg.episodes} eval episodes (DQN, {cfg.task})")
    print(f"  medians of {cfg.rounds} interleaved round(s):")
    print(f"  one after another ({machine_cores()} torch threads each):    {med['sequential']:7.1f} s")
    if cfg.same_resources:
        print(f"  one after another (1 CPU each, as in the sweep): {med['sequential_same_resources']:7.1f} s")
    print(f"  local Ray sweep, {cfg.workers} workers:               {med['sweep']:7.1f} s")
    for name, label in (("sequential", "the first"), ("sequential_same_resources", "the second")):
        if name in ratio:
            rounds = ", ".join(f"{x:.2f}" for x in ratio[name])
            print(f"  sweep / {label}: median {statistics.median(ratio[name]):.2f}x (rounds: {rounds})")
    if cfg.json_out:
        atomic_write_json(cfg.json_out, result)
    return result
