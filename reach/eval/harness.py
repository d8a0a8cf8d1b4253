"""``reach eval``: a checkpoint's greedy policy on several domains, the same episode seeds
(initial pose and target) in every domain, in parallel worker processes.

Results do not depend on the number of workers: each episode is a pure function of the
checkpoint, the domain and its seed (torch runs single-threaded in the workers, so no
reduction order changes an argmax), and records are gathered in seed order.
"""

from __future__ import annotations

import hashlib
import signal
import tempfile
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from reach.eval.parallel import Partial, run_in_workers
from reach.eval.stats import mean_interval, paired_records, wilson_interval
from reach.io import atomic_write_json
from reach.lifetime import RunStoppedError, WorkerError
from reach.pretrained import portable
from reach.progress import abandon, progress_bar
from reach.runs.checkpoint import CheckpointError, load_checkpoint
from reach.runs.config import env_kwargs_from
from reach.runs.policy import PerceptionProbe, check_policy, policy_for
from reach.runs.rollout import arm_record, rollout
from reach.runs.rundir import RunDir, migrate
from reach.vision.domains import ROOM_GROUPS

CHUNK = 10
"""Episodes per work unit."""


@dataclass(frozen=True)
class EvalConfig:
    """Evaluate a trained run greedily on several domains with the same episode seeds."""

    run: tyro.conf.Positional[Path]
    """Run directory written by reach train."""
    out: Path
    """Eval JSON to write."""
    domains: str = "sim"
    """Comma-separated domains (names, appearance files, readings:WORLD[:NOISE], BASE~FIELD[+FIELD]
    for BASE with those fields set back to the canonical look, BASE~* for one per differing group)."""
    episodes: int = 100
    """Episodes per domain."""
    seed: int = 0
    """Seed of the episode seeds (the same in every domain)."""
    checkpoint: Path | None = None
    """Checkpoint file (default: RUN/checkpoints/latest.pt)."""
    workers: int = 1
    """Worker processes."""
    policy: str | None = None
    """Which of the run's policies: a transfer run offers student (its default), modular and
    modular-readings; a heatmaps run modular-readings (its default), modular,
    modular-readings-maps and, with a student, student; an RL run its greedy policy."""
    worker_timeout: float = 600.0
    """Seconds a worker may spend on one unit of 10 episodes before it is reported stuck
    (and the evaluation stops, keeping what finished)."""
    progress: bool = True
    """Show a progress bar."""
    quiet: bool = False
    """Print nothing but errors: no progress, no summary (files are written as usual)."""


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """The episode seeds, drawn from ``seed``: the same list for every domain."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(episodes, dtype=np.uint32)]


def load_run(run: Path, checkpoint: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """A run's (migrated) configuration and the checkpoint to evaluate, refused clearly: a
    checkpoint of another run must share its task, agent, observations and network."""
    config = RunDir(run).read_config()
    state = load_checkpoint(checkpoint)
    saved = migrate(state["config"], checkpoint) if isinstance(state.get("config"), dict) else {}
    keys = ("task", "agent", "obs_mode", "image_size", "frame_stack")
    diffs = [f"{k} {saved.get(k)!r}, run {config.get(k)!r}" for k in keys if saved.get(k) != config.get(k)]
    agent = config.get("agent")
    if not diffs and saved.get(agent) != config.get(agent):
        diffs = [f"other {agent} hyperparameters"]
    if diffs:
        raise CheckpointError(f"checkpoint {checkpoint} is not of run {run}: {'; '.join(diffs)}")
    return config, state


def run_chunk(
    run: str,
    checkpoint: str,
    config: dict[str, Any],
    domain: str,
    seeds: list[int],
    policy: str | None = None,
) -> list[dict[str, Any]]:
    """Greedy episodes of one domain on the given seeds (runs in a worker); a policy with a
    state estimate adds its per-episode perception errors (``perception``)."""
    import reach  # noqa: F401  (GL backend and env registration in a spawned worker)
    from reach.sim import make_env

    env = make_env(config["task"], **env_kwargs_from(config, domain))
    try:
        probe = PerceptionProbe(env, policy_for(run, checkpoint, config, env, policy))
        records = [arm_record(e) for e in rollout(env, probe, seeds, on_step=probe.on_step)]
        for record, errors in zip(records, probe.episode_means(), strict=True):
            if errors:
                record["perception"] = errors
        return records
    finally:
        env.close()


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """One domain's entry of the eval JSON."""
    successes = [r["success"] for r in records]
    n, k = len(records), int(sum(successes))
    to_success = [r["steps"] for r in records if r["success"]]
    lo, hi = wilson_interval(k, n)
    return {
        "success_rate": k / n,
        "ci95": [lo, hi],
        "final_distance_mean": float(np.mean([r["final_distance"] for r in records])),
        "steps_mean": float(np.mean([r["steps"] for r in records])),
        "steps_to_success_mean": float(np.mean(to_success)) if to_success else None,
        "return_mean": float(np.mean([r["return"] for r in records])),
        **perception_summary(records),
        "per_episode": records,
    }


def perception_summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The mean perception errors of a domain's episodes, with their 95% intervals across
    episodes (``{}`` when the policy makes no state estimate)."""
    scored = [r["perception"] for r in records if r.get("perception")]
    if not scored:
        return {}
    out = {}
    for key in scored[0]:
        values = np.array([p[key] for p in scored])
        out[key] = float(values.mean())
        out[f"{key}_ci95"] = list(mean_interval(values))
    return {"perception": out}


def group_of(domain: str) -> str | None:
    """The fixed-room group (``unseen``, ``validation``) a domain belongs to, if any."""
    return next((name for name, members in ROOM_GROUPS.items() if domain in members), None)


def check_out(out: Path) -> None:
    """Refuse an ``--out`` that cannot be written before any episode runs: not a .json path,
    a folder, or under a folder that is not writable."""
    if out.suffix.lower() != ".json":
        raise ValueError(f"out: expected a .json path, got {out}")
    if out.is_dir():
        raise FileExistsError(f"out: {out} is a folder")
    folder = out.parent.resolve()
    while not folder.exists():  # written at the end with its missing folders
        folder = folder.parent
    try:
        if not folder.is_dir():
            raise NotADirectoryError(folder)
        with tempfile.TemporaryFile(dir=folder):  # what the atomic write will need there
            pass
    except OSError as exc:
        raise ValueError(f"out: cannot write under {folder} ({exc.strerror or 'not a folder'})") from None


def evaluate_run(cfg: EvalConfig) -> dict[str, Any]:
    """Run the evaluation and write the eval JSON atomically. Finished episodes are kept in
    ``OUT.partial.jsonl`` as they come, so the same command again resumes an interrupted
    evaluation; a worker that dies or stalls is reported by name."""
    from reach.vision.domains import domain_list

    if cfg.episodes < 1 or cfg.workers < 1:
        raise ValueError("episodes and workers must be at least 1")
    if not cfg.worker_timeout > 0:
        raise ValueError(f"worker_timeout: must be a positive number of seconds, got {cfg.worker_timeout}")
    check_out(cfg.out)
    domains = domain_list(cfg.domains)
    if len(set(domains)) != len(domains):
        raise ValueError(f"domains: each domain once, got {', '.join(domains)}")
    checkpoint = cfg.checkpoint or RunDir(cfg.run).latest
    config, state = load_run(cfg.run, checkpoint)
    seeds = episode_seeds(cfg.seed, cfg.episodes)
    units = [(d, seeds[i : i + CHUNK]) for d in domains for i in range(0, len(seeds), CHUNK)]
    policy = check_policy(config, cfg.policy)
    args = [(str(cfg.run), str(checkpoint), config, d, s, policy) for d, s in units]
    identity = {
        "run": str(cfg.run.resolve()),
        "checkpoint": str(checkpoint.resolve()),
        "checkpoint_sha256": hashlib.sha256(checkpoint.read_bytes()).hexdigest(),
        "policy": policy,
        "seed": cfg.seed,
        "episodes": cfg.episodes,
        "domains": domains,
    }
    partial = Partial(cfg.out.with_name(cfg.out.name + ".partial.jsonl"), identity, len(units))
    results = _play(cfg, partial, args, total=len(seeds) * len(domains))
    per_domain: dict[str, list[dict[str, Any]]] = {d: [] for d in domains}
    for (domain, _), records in zip(units, results, strict=True):
        per_domain[domain].extend(records)
    out = {
        "run": portable(cfg.run),  # pretrained:NAME for a shipped policy, on any install
        "checkpoint": portable(checkpoint),
        "checkpoint_step": int(state["step"]),
        "policy": policy,
        "seed": cfg.seed,
        "episodes": cfg.episodes,
        **scored(per_domain, cfg.seed),
    }
    atomic_write_json(cfg.out, out)
    partial.path.unlink(missing_ok=True)
    print_scores(out)
    print(f"wrote {cfg.out}")
    return out


def _play(
    cfg: EvalConfig, partial: Partial, args: list[tuple[Any, ...]], total: int
) -> list[list[dict[str, Any]]]:
    """Every unit's episode records, in unit order (independent of scheduling): those the
    partial file kept, then the rest, in worker processes when there are several; ``total``
    episodes in all, for the progress bar."""
    done = partial.load()
    bar = progress_bar(
        total=total,
        initial=sum(len(r) for r in done.values()),
        desc="eval",
        unit="ep",
        disable=not cfg.progress,
    )

    def finished(index: int, records: list[dict[str, Any]]) -> None:
        partial.add(index, records)
        done[index] = records
        bar.update(len(records))

    todo = [i for i in range(len(args)) if i not in done]
    try:
        if cfg.workers == 1 or len(todo) <= 1:
            for i in todo:
                finished(i, run_chunk(*args[i]))
        else:
            run_in_workers({i: args[i] for i in todo}, cfg.workers, cfg.worker_timeout, finished, run_chunk)
    except BaseException as exc:
        abandon(bar)  # the one-line error follows, not a last progress line
        if isinstance(exc, KeyboardInterrupt):
            message = f"eval: interrupted; {partial.kept()} run the same command to resume"
            raise RunStoppedError(signal.SIGINT, message) from None
        if isinstance(exc, WorkerError):
            raise WorkerError(f"{exc}; {partial.kept()} run the same command to resume") from None
        raise
    bar.close()
    return [done[i] for i in range(len(args))]


def scored(per_domain: dict[str, list[dict[str, Any]]], seed: int) -> dict[str, Any]:
    """The eval JSON's ``domains``, ``paired`` and (when a room group was evaluated)
    ``groups`` entries of every domain's episode records."""
    domains = list(per_domain)
    out: dict[str, Any] = {
        "domains": {d: summarize(r) for d, r in per_domain.items()},
        "paired": {
            f"{a} - {b}": paired_records(per_domain[a], per_domain[b], seed)
            for a, b in combinations(domains, 2)
            if group_of(a) is None or group_of(a) != group_of(b)  # a group's rooms: compared to the rest only
        },
    }
    groups = {}
    for name, members in ROOM_GROUPS.items():
        rooms = [d for d in domains if d in members]
        if rooms:
            rates = [out["domains"][d]["success_rate"] for d in rooms]
            lo, hi = mean_interval(np.array(rates))
            groups[name] = {
                "rooms": len(rooms),
                "success_mean": float(np.mean(rates)),
                "ci95": [max(0.0, lo), min(1.0, hi)],
            }
    if groups:
        out["groups"] = groups
    return out


def print_scores(out: dict[str, Any]) -> None:
    """One line per domain and per room group of an eval JSON."""
    width = max(24, *map(len, out["domains"]))
    for d, entry in out["domains"].items():
        lo, hi = entry["ci95"]
        print(
            f"  {d:<{width}} success {entry['success_rate']:6.1%} [{lo:.1%}, {hi:.1%}]  "
            f"final distance {entry['final_distance_mean']:.3f} m  steps {entry['steps_mean']:.1f}"
        )
    for name, group in out.get("groups", {}).items():
        lo, hi = group["ci95"]
        label = f"{name} ({group['rooms']} rooms)"
        print(
            f"  {label:<{width}} mean success {group['success_mean']:.1%} [{lo:.1%}, {hi:.1%}] across rooms"
        )


__all__ = [
    "EvalConfig",
    "episode_seeds",
    "evaluate_run",
    "load_run",
    "summarize",
]
