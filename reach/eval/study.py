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
from reach.checkpoint import CheckpointError, load_checkpoint
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.record import RecordConfig, record_run
from reach.eval.report import ReportConfig, read_eval, worst_episodes, write_report
from reach.train import RunDir, TrainConfig, resume_state, train
from reach.vision.domains import domain_list

SYNTHETIC_EVAL = ("synthetic", "sim", "realistic", "readings:realistic")
RANDOMIZED_EVAL = ("randomized", "sim", "realistic", "dim-room", "moved-camera")
"""What each arm is evaluated on; the randomized arm's own domain comes first."""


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
    image_size: int = 64
    """Square image size of both arms (their training and every evaluation)."""
    randomized_domain: str = "randomized"
    """What the second arm trains on: ``randomized`` or another randomized domain, such as
    ``randomized-wide`` or an appearance file. It is evaluated there first, then on
    ``randomized``, ``sim``, ``realistic``, ``dim-room`` and ``moved-camera``."""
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


def _stale_eval(path: Path, run: Path, seed: int, episodes: int, domains: str) -> str | None:
    """Why the run needs evaluating into ``path``: ``""`` when there is no eval JSON yet, a
    reason when the one there cannot stand for the run's latest checkpoint (written before
    the run trained further, or with other episodes or domains), ``None`` when it can."""
    if not path.is_file():
        return ""
    try:
        data = read_eval(path)
    except ValueError:
        return f" (again: {path.name} is not a readable eval JSON)"
    step = int(load_checkpoint(RunDir(run).latest)["step"])
    wanted = {"seed": seed, "episodes": episodes, "domains": domain_list(domains), "checkpoint_step": step}
    found = {**data, "domains": list(data["domains"])}
    diffs = [f"{k} {found.get(k)!r}, now {v!r}" for k, v in wanted.items() if found.get(k) != v]
    return f" (again: {path.name} has {'; '.join(diffs)})" if diffs else None


def run_study(cfg: StudyConfig) -> list[Path]:
    """Run every arm and seed; returns the eval JSON paths."""
    if not cfg.seeds or min(cfg.steps, cfg.episodes, cfg.train_eval_episodes) < 1:
        raise ValueError("seeds, steps, episodes and train_eval_episodes must be given and positive")
    randomized_eval = [cfg.randomized_domain, *(d for d in RANDOMIZED_EVAL if d != cfg.randomized_domain)]
    arms = {
        "synthetic": ("synthetic", ",".join(SYNTHETIC_EVAL)),
        "randomized": (cfg.randomized_domain, ",".join(randomized_eval)),
    }
    plan = []  # every run's training settings, checked before anything is written
    for arm, (domain, eval_domains) in arms.items():
        for seed in cfg.seeds:
            run = cfg.out / f"{cfg.agent}-{arm}-s{seed}"
            train_cfg = TrainConfig(
                out=run,
                agent=cfg.agent,
                domain=domain,
                steps=cfg.steps,
                seed=seed,
                image_size=cfg.image_size,
                reward="progress",
                resume=RunDir(run).resumable,  # a checkpoint, or a run killed before its first
                eval_every=max(1, cfg.steps // 5),
                eval_episodes=cfg.train_eval_episodes,
                checkpoint_every=max(1, cfg.steps // 10),
                progress=cfg.progress,
                dqn=cfg.dqn,
                ddpg=cfg.ddpg,
            )
            train_cfg.validate()
            # a run this folder already holds must have been trained with these settings:
            # refused by name here, before anything is written, not reused as it is
            try:
                state = resume_state(train_cfg) if train_cfg.resume else None
            except CheckpointError as exc:
                raise CheckpointError(f"{exc}; use another --out, or remove {run}") from exc
            plan.append((train_cfg, eval_domains, state is not None and int(state["step"]) >= cfg.steps))
    cfg.out.mkdir(parents=True, exist_ok=True)
    evals = []
    for train_cfg, eval_domains, finished in plan:
        run, seed = train_cfg.out, train_cfg.seed
        if not finished:
            note = " (resuming)" if train_cfg.resume else ""
            print(f"== training {cfg.agent.upper()} on {train_cfg.domain}, seed {seed}{note}")
            train(train_cfg)
        eval_json = cfg.out / f"eval-{run.name}.json"
        stale = _stale_eval(eval_json, run, seed, cfg.episodes, eval_domains)
        if stale is not None:
            print(f"== evaluating {run.name} on {eval_domains}{stale}")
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
