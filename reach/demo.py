"""``reach demo``: the README's main job, small enough for a 2-core CPU (about 5 minutes).

1. the simulator's speed against gymnasium and dm_control (``reach bench env``, short);
2. a frame grid of every domain;
3. the short version of ``reach study``: DQN on synthetic and on randomized images,
   evaluated on the same episode seeds across domains, the report and recordings;
4. a policy shipped with the package (``pretrained:dqn-synthetic``) evaluated on the same
   episodes and recorded, so the report shows a policy that reaches beside the short runs.

The study's training runs are far too short for good policies: they show the pipeline,
not the study's result (BENCHMARKS.md has the measured figures). The report labels the
shipped policy's rows as shipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from reach.agents.dqn import DQNConfig
from reach.bench.env import BenchEnvConfig
from reach.bench.env import run as bench_env
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.record import RecordConfig, record_run
from reach.eval.report import ReportConfig, write_report
from reach.eval.study import SYNTHETIC_EVAL, StudyConfig, run_study
from reach.pretrained import PREFIX, available
from reach.vision.domains import domain_names
from reach.vision.frames import FramesConfig
from reach.vision.frames import run as frames

PRETRAINED = "dqn-synthetic"
"""The shipped policy the demo evaluates and records."""


@dataclass(frozen=True)
class DemoConfig:
    """Run the small end-to-end job: env benchmark, frame grid, and the short study (DQN on
    synthetic and on randomized images, evaluated across domains, report, recordings)."""

    out: Path = Path("demo")
    """Folder for every output."""
    seed: int = 0
    """Seed of every episode, network and action sequence."""
    steps: int = 10_000
    """DQN training steps per study run (the default takes a few minutes on 2 cores)."""
    episodes: int = 30
    """Evaluation episodes per domain."""


def run(cfg: DemoConfig) -> None:
    """Every step in order; outputs land in ``cfg.out``."""
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    cfg.out.mkdir(parents=True, exist_ok=True)
    print("== simulator speed against its peers")
    bench_env(
        BenchEnvConfig(
            steps=1000, peer_steps=150, rounds=1, seed=cfg.seed, json_out=cfg.out / "bench_env.json"
        )
    )
    print("== frames of every domain")
    rooms = [d for d in domain_names() if not d.startswith("unseen-")]
    domains = ",".join([*rooms, "unseen-00", "unseen-01", "readings:realistic"])
    frames(FramesConfig(out=cfg.out / "frames.png", domains=domains, seed=cfg.seed))
    print(f"== the short study: {cfg.steps} steps per run")
    dqn = DQNConfig(
        learning_starts=min(2_000, cfg.steps // 4), buffer_size=max(1_000, min(100_000, cfg.steps))
    )
    evals = run_study(
        # the sim-to-real arm takes most of an hour (reach study or reach train --agent transfer)
        StudyConfig(
            out=cfg.out / "study",
            steps=cfg.steps,
            seeds=(cfg.seed,),
            episodes=cfg.episodes,
            dqn=dqn,
            transfer_domain="",
        )
    )
    shown = show_pretrained(cfg, evals)
    print(
        f"demo outputs in {cfg.out}/: bench_env.json, frames.png, study/ (runs, evals, report/, recordings)"
        + (f", {shown.name}" if shown else "")
    )


def show_pretrained(cfg: DemoConfig, evals: list[Path]) -> Path | None:
    """Evaluate the shipped policy on the study's episodes, record a few of its episodes and
    write the study's report again with its rows (marked shipped); the recording's path, or
    ``None`` (with a line saying so) when this reach ships no such policy."""
    shipped = available().get(PRETRAINED)
    if shipped is None:
        print(f"== no pretrained policy {PREFIX}{PRETRAINED} is shipped with this reach; skipped")
        return None
    print(f"== the shipped policy {PREFIX}{PRETRAINED} on the study's episodes")
    pretrained_eval = cfg.out / "study" / f"eval-pretrained-{PRETRAINED}.json"
    evaluate_run(
        EvalConfig(
            run=shipped.path,
            out=pretrained_eval,
            domains=",".join(SYNTHETIC_EVAL),
            episodes=cfg.episodes,
            seed=cfg.seed,
        )
    )
    recording = cfg.out / f"pretrained-{PRETRAINED}.rrd"
    domain = shipped.meta["recorded"]["domain"]  # the one it was trained on
    record_run(RecordConfig(run=shipped.path, out=recording, domain=domain, episodes=3, seed=cfg.seed))
    write_report(ReportConfig(inputs=(*evals, pretrained_eval), out=cfg.out / "study" / "report"))
    return recording
