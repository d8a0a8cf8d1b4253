"""``reach eval``: a checkpoint's greedy policy on several domains, the same episode seeds
(initial pose and target) in every domain, in parallel worker processes.

Results do not depend on the number of workers: each episode is a pure function of the
checkpoint, the domain and its seed (torch runs single-threaded in the workers, so no
reduction order changes an argmax), and records are gathered in seed order.
"""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from reach.eval.policy import PerceptionProbe, check_policy, policy_for
from reach.eval.rollout import arm_record, rollout
from reach.eval.stats import mean_interval, paired_records, wilson_interval
from reach.io import atomic_write_json
from reach.lifetime import die_with_parent
from reach.progress import progress_bar
from reach.training.checkpoint import CheckpointError, load_checkpoint
from reach.training.config import env_kwargs_from
from reach.training.rundir import RunDir, migrate
from reach.vision.unseen import UNSEEN, UNSEEN_GROUP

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
    modular-readings; an RL run its greedy policy."""
    progress: bool = True
    """Show a progress bar."""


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


def evaluate_run(cfg: EvalConfig) -> dict[str, Any]:
    """Run the evaluation and write the eval JSON atomically."""
    from reach.vision.domains import domain_list

    if cfg.episodes < 1 or cfg.workers < 1:
        raise ValueError("episodes and workers must be at least 1")
    if cfg.out.suffix.lower() != ".json":
        raise ValueError(f"out: expected a .json path, got {cfg.out}")
    domains = domain_list(cfg.domains)
    if len(set(domains)) != len(domains):
        raise ValueError(f"domains: each domain once, got {', '.join(domains)}")
    checkpoint = cfg.checkpoint or RunDir(cfg.run).latest
    config, state = load_run(cfg.run, checkpoint)
    seeds = episode_seeds(cfg.seed, cfg.episodes)
    units = [(d, seeds[i : i + CHUNK]) for d in domains for i in range(0, len(seeds), CHUNK)]
    policy = check_policy(config, cfg.policy)
    args = [(str(cfg.run), str(checkpoint), config, d, s, policy) for d, s in units]
    bar = progress_bar(total=len(units) * CHUNK, desc="eval", unit="ep", disable=not cfg.progress)
    results: list[list[dict[str, Any]]] = []
    if cfg.workers == 1:
        for a in args:
            results.append(run_chunk(*a))
            bar.update(len(a[4]))
    else:
        with ProcessPoolExecutor(
            cfg.workers, mp_context=mp.get_context("spawn"), initializer=die_with_parent
        ) as pool:
            futures = [pool.submit(run_chunk, *a) for a in args]
            for future in futures:  # in submission order: results independent of scheduling
                results.append(future.result())
                bar.update(CHUNK)
    bar.close()
    per_domain: dict[str, list[dict[str, Any]]] = {d: [] for d in domains}
    for (domain, _), records in zip(units, results, strict=True):
        per_domain[domain].extend(records)
    out = {
        "run": str(cfg.run),
        "checkpoint": str(checkpoint),
        "checkpoint_step": int(state["step"]),
        "policy": policy,
        "seed": cfg.seed,
        "episodes": cfg.episodes,
        "domains": {d: summarize(r) for d, r in per_domain.items()},
        "paired": {
            f"{a} - {b}": paired_records(per_domain[a], per_domain[b], cfg.seed)
            for a, b in combinations(domains, 2)
            if not (a in UNSEEN and b in UNSEEN)  # rooms of one group are compared to the rest only
        },
    }
    rooms = [d for d in domains if d in UNSEEN]
    if rooms:
        rates = [out["domains"][d]["success_rate"] for d in rooms]
        lo, hi = mean_interval(np.array(rates))
        out["groups"] = {
            UNSEEN_GROUP: {
                "rooms": len(rooms),
                "success_mean": float(np.mean(rates)),
                "ci95": [max(0.0, lo), min(1.0, hi)],
            }
        }
    atomic_write_json(cfg.out, out)
    width = max(24, *map(len, domains))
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
    print(f"wrote {cfg.out}")
    return out


__all__ = [
    "EvalConfig",
    "episode_seeds",
    "evaluate_run",
    "load_run",
    "summarize",
]
