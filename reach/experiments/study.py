"""``reach study``: Zhang et al. 2015 reproduced and extended, in one command.

1. DQN (the paper's learner; ``--agent ddpg`` for DDPG on continuous actions) trained on
   ``synthetic`` images; evaluated on ``synthetic``, ``sim``, ``realistic``
   and synthetic-from-readings inside ``realistic`` (``readings:realistic``): the paper's
   failure on real images and its fix.
2. The same agent trained on ``randomized`` (domain randomisation); evaluated on ``randomized``,
   ``sim``, ``realistic``, ``dim-room`` and ``moved-camera``.
3. The sim-to-real pipeline (``--agent transfer``: a teacher that sees the state, a
   perception network, a student distilled by DAgger) trained on ``randomized-broad``, a
   training distribution defined without any evaluation room; its distilled student, its
   modular policy (perception and the teacher) and the modular policy with the joint
   angles from the arm's readings (only the target from the image) are each evaluated on
   their own rooms, ``sim``, ``realistic``, ``dim-room``, ``moved-camera`` and the unseen
   test rooms.
4. The report over every evaluation (the transfer matrix, the perception errors), and
   recordings of the worst realistic episodes.

Every training run is a normal run directory: a study that is interrupted and started
again resumes unfinished runs and reuses finished ones, their evaluations and recordings.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from reach.agents.ddpg import DDPGConfig
from reach.agents.dqn import DQNConfig
from reach.agents.transfer import TransferConfig, policies_of
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.record import RecordConfig, record_run
from reach.eval.report import ReportConfig, read_eval, worst_episodes, write_report
from reach.pretrained import resolve
from reach.runs.checkpoint import CheckpointError
from reach.runs.config import TrainConfig
from reach.runs.rundir import RunDir
from reach.training.loop import train
from reach.training.resume import is_finished, resume_state
from reach.vision.domains import domain_list

SYNTHETIC_EVAL = ("synthetic", "sim", "realistic", "readings:realistic")
RANDOMIZED_EVAL = ("randomized", "sim", "realistic", "dim-room", "moved-camera")
TRANSFER_EVAL = ("sim", "realistic", "dim-room", "moved-camera", "unseen")
"""What each arm is evaluated on; the randomized and transfer arms' own domains come first."""


@dataclass(frozen=True)
class StudyConfig:
    """Train DQN (or DDPG) on synthetic and on randomized images and the sim-to-real pipeline
    on randomized-broad, evaluate every arm across domains on the same episode seeds, and
    write the report and worst-episode recordings."""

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
    quiet: bool = False
    """Print nothing but errors: no progress, no summary (files are written as usual)."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """DQN hyperparameters of every run (``--agent dqn``)."""
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    """DDPG hyperparameters of every run (``--agent ddpg``)."""
    transfer_domain: str = "randomized-broad"
    """What the sim-to-real arm trains on (empty: no such arm)."""
    transfer: TransferConfig = field(default_factory=TransferConfig)
    """The sim-to-real arm's hyperparameters (its actions follow --agent: discrete for dqn)."""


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
    step = RunDir(run).latest_step()
    wanted = {"seed": seed, "episodes": episodes, "domains": domain_list(domains), "checkpoint_step": step}
    found = {**data, "domains": list(data["domains"])}
    diffs = [f"{k} {found.get(k)!r}, now {v!r}" for k, v in wanted.items() if found.get(k) != v]
    return f" (again: {path.name} has {'; '.join(diffs)})" if diffs else None


def run_study(cfg: StudyConfig) -> list[Path]:
    """Run every arm and seed; returns the eval JSON paths."""
    if not cfg.seeds or min(cfg.steps, cfg.episodes, cfg.train_eval_episodes) < 1:
        raise ValueError("seeds, steps, episodes and train_eval_episodes must be given and positive")
    plan = study_plan(cfg)  # every run's training settings, checked before anything is written
    cfg.out.mkdir(parents=True, exist_ok=True)
    evals = []
    for train_cfg, eval_domains, finished, policies in plan:
        if not finished:
            note = " (resuming)" if train_cfg.resume else ""
            print(f"== training {train_cfg.agent.upper()} on {train_cfg.domain}, seed {train_cfg.seed}{note}")
            train(train_cfg)
        evals += [evaluate_arm(cfg, train_cfg, eval_domains, policy) for policy in policies]
    write_report(ReportConfig(inputs=tuple(evals), out=cfg.out / "report"))
    record_worst(evals)
    return evals


def study_plan(cfg: StudyConfig) -> list[tuple[TrainConfig, str, bool, tuple[str | None, ...]]]:
    """Per arm and seed: the run's training settings, its evaluation domains, whether the
    folder already holds it finished, and the policies to score. A run the folder holds must
    have been trained with these settings: refused by name, before anything is written."""
    randomized_eval = [cfg.randomized_domain, *(d for d in RANDOMIZED_EVAL if d != cfg.randomized_domain)]
    arms = {
        "synthetic": ("synthetic", ",".join(SYNTHETIC_EVAL)),
        "randomized": (cfg.randomized_domain, ",".join(randomized_eval)),
    }
    if cfg.transfer_domain:
        arms["transfer"] = (cfg.transfer_domain, ",".join([cfg.transfer_domain, *TRANSFER_EVAL]))
    plan = []
    for arm, (domain, eval_domains) in arms.items():
        for seed in cfg.seeds:
            train_cfg = arm_config(cfg, arm, domain, seed)
            try:
                state = resume_state(train_cfg) if train_cfg.resume else None
            except CheckpointError as exc:
                raise CheckpointError(f"{exc}; use another --out, or remove {train_cfg.out}") from exc
            finished = state is not None and is_finished(train_cfg, state)
            transfer = train_cfg.agent == "transfer"
            policies = policies_of({"network": train_cfg.transfer.network}) if transfer else (None,)
            plan.append((train_cfg, eval_domains, finished, policies))
    return plan


def arm_config(cfg: StudyConfig, arm: str, domain: str, seed: int) -> TrainConfig:
    """The training settings of one arm's seed (validated)."""
    agent = "transfer" if arm == "transfer" else cfg.agent
    run = cfg.out / f"{agent}-{arm}-s{seed}" if arm != "transfer" else cfg.out / f"transfer-s{seed}"
    actions = "discrete" if cfg.agent == "dqn" else "continuous"
    train_cfg = TrainConfig(
        out=run,
        agent=agent,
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
        transfer=dataclasses.replace(cfg.transfer, actions=actions),
    )
    train_cfg.validate()
    return train_cfg


def evaluate_arm(cfg: StudyConfig, train_cfg: TrainConfig, eval_domains: str, policy: str | None) -> Path:
    """One run's (and policy's) eval JSON on the study's episodes, evaluated again only when
    the one the folder holds is stale."""
    run, seed = train_cfg.out, train_cfg.seed
    name = f"eval-{run.name}.json" if policy is None else f"eval-{run.name}-{policy}.json"
    eval_json = cfg.out / name
    stale = _stale_eval(eval_json, run, seed, cfg.episodes, eval_domains)
    if stale is not None:
        which = "" if policy is None else f" ({policy})"
        print(f"== evaluating {run.name}{which} on {eval_domains}{stale}")
        evaluate_run(
            EvalConfig(
                run=run,
                out=eval_json,
                domains=eval_domains,
                episodes=cfg.episodes,
                seed=seed,
                workers=cfg.workers,
                progress=cfg.progress,
                policy=policy,
            )
        )
    return eval_json


def record_worst(evals: list[Path], domain: str = "realistic") -> list[Path]:
    """A recording of each eval's worst failed episodes on ``domain`` beside its JSON
    (``NAME-worst-DOMAIN.rrd``), kept when newer than the JSON; the recordings' paths."""
    recordings = []
    for path in evals:
        rrd = path.with_name(f"{path.stem}-worst-{domain}.rrd")
        if rrd.is_file() and rrd.stat().st_mtime_ns > path.stat().st_mtime_ns:
            recordings.append(rrd)
            continue  # recorded after this evaluation was written: nothing in it changed
        data = json.loads(path.read_text())
        worst = [w for w in worst_episodes([(path, data)]) if w["domain"] == domain]
        if worst:
            record_run(
                RecordConfig(
                    run=resolve(data["run"]),
                    out=rrd,
                    domain=domain,
                    episode_seeds=tuple(w["episode_seed"] for w in worst),
                    policy=data.get("policy"),
                )
            )
            recordings.append(rrd)
        elif rrd.is_file():
            rrd.unlink()  # an earlier evaluation's failures; this one has none on the domain
    return recordings
