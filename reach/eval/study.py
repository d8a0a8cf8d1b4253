"""``reach study``: Zhang et al. 2015 reproduced and extended, in one command.

1. DQN (the paper's learner; ``--agent ddpg`` for DDPG on continuous actions) trained on
   ``synthetic`` images; evaluated on ``synthetic``, ``sim``, ``realistic``
   and synthetic-from-readings inside ``realistic`` (``readings:realistic``): the paper's
   failure on real images and its fix.
2. The same agent trained on ``randomized`` (domain randomisation); evaluated on ``randomized``,
   ``sim``, ``realistic``, ``dim-room`` and ``moved-camera``.
3. The report over every evaluation, and recordings of the worst realistic episodes.

Every training run is a normal run directory: a study that is interrupted and started
again resumes unfinished runs and reuses finished ones and their evaluations.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from reach.agents.ddpg import DDPGConfig
from reach.agents.dqn import DQNConfig
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.record import RecordConfig, record_run
from reach.eval.report import ReportConfig, worst_episodes, write_report
from reach.train import TrainConfig, train, trained_to

ARMS: dict[str, tuple[str, str]] = {
    "synthetic": ("synthetic", "synthetic,sim,realistic,readings:realistic"),
    "randomized": ("randomized", "randomized,sim,realistic,dim-room,moved-camera"),
}


@dataclass(frozen=True)
class StudyConfig:
    """Train DQN (or DDPG) on synthetic and on randomized images, evaluate both across
    domains on the same episode seeds, and write the report and worst-episode recordings."""

    out: Path
    """Study folder (run directories, eval JSONs, report/, recordings)."""
    agent: Literal["dqn", "ddpg"] = "dqn"
    """Learner of both arms: dqn (the paper's, discrete) or ddpg (continuous; learns better here)."""
    steps: int = 150_000
    """Training steps per run."""
    seeds: tuple[int, ...] = (0,)
    """Training seeds (one run per arm and seed)."""
    episodes: int = 100
    """Evaluation episodes per domain."""
    train_eval_episodes: int = 20
    """Held-out episodes of each of the five evaluations during a run's training."""
    workers: int = 2
    """Evaluation worker processes."""
    progress: bool = True
    """Show progress bars."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """DQN hyperparameters of every run (``--agent dqn``)."""
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    """DDPG hyperparameters of every run (``--agent ddpg``)."""


def run_study(cfg: StudyConfig) -> list[Path]:
    """Run every arm and seed; returns the eval JSON paths."""
    if not cfg.seeds or min(cfg.steps, cfg.episodes, cfg.train_eval_episodes) < 1:
        raise ValueError("seeds, steps, episodes and train_eval_episodes must be given and positive")
    plan = []  # every run's training settings, checked before anything is written
    for arm, (domain, eval_domains) in ARMS.items():
        for seed in cfg.seeds:
            run = cfg.out / f"{cfg.agent}-{arm}-s{seed}"
            train_cfg = TrainConfig(
                out=run,
                agent=cfg.agent,
                domain=domain,
                steps=cfg.steps,
                seed=seed,
                reward="progress",
                resume=(run / "checkpoints" / "latest.pt").is_file(),
                eval_every=max(1, cfg.steps // 5),
                eval_episodes=cfg.train_eval_episodes,
                checkpoint_every=max(1, cfg.steps // 10),
                progress=cfg.progress,
                dqn=cfg.dqn,
                ddpg=cfg.ddpg,
            )
            train_cfg.validate()
            plan.append((train_cfg, eval_domains))
    cfg.out.mkdir(parents=True, exist_ok=True)
    evals = []
    for train_cfg, eval_domains in plan:
        run, seed = train_cfg.out, train_cfg.seed
        if not trained_to(run, cfg.steps):
            note = " (resuming)" if train_cfg.resume else ""
            print(f"== training {cfg.agent.upper()} on {train_cfg.domain}, seed {seed}{note}")
            train(train_cfg)
        eval_json = cfg.out / f"eval-{run.name}.json"
        if not eval_json.is_file():
            print(f"== evaluating {run.name} on {eval_domains}")
            evaluate_run(
                EvalConfig(
                    run=run,
                    out=eval_json,
                    domains=eval_domains,
                    episodes=cfg.episodes,
                    seed=seed,
                    workers=cfg.workers,
                    progress=cfg.progress,
                )
            )
        evals.append(eval_json)
    write_report(ReportConfig(inputs=tuple(evals), out=cfg.out / "report"))
    for path in evals:
        data = json.loads(path.read_text())
        worst = [w for w in worst_episodes([(path, data)]) if w["domain"] == "realistic"]
        if worst:
            record_run(
                RecordConfig(
                    run=Path(data["run"]),
                    out=path.with_name(path.stem + "-worst-realistic.rrd"),
                    domain="realistic",
                    episode_seeds=tuple(w["episode_seed"] for w in worst),
                )
            )
    return evals
