"""``reach eval``: a checkpoint's greedy policy on several domains, the same episode seeds
(initial pose and target) in every domain, in parallel worker processes.

Results do not depend on the number of workers: each episode is a pure function of the
checkpoint, the domain and its seed (torch runs single-threaded in the workers, so no
reduction order changes an argmax), and records are gathered in seed order.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import tyro
from tqdm import tqdm

from reach.checkpoint import load_checkpoint
from reach.eval.stats import paired_records, wilson_interval
from reach.io import atomic_write_json
from reach.train import env_kwargs_from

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
    progress: bool = True
    """Show a progress bar."""


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """The episode seeds, drawn from ``seed``: the same list for every domain."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(episodes, dtype=np.uint32)]


def load_run(run: Path, checkpoint: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    config_path = run / "config.json"
    if not config_path.is_file():
        raise FileNotFoundError(f"{run} is not a run directory (no config.json)")
    try:
        config = json.loads(config_path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{config_path} is not valid JSON: {exc}") from exc
    return config, load_checkpoint(checkpoint)


_AGENTS: dict[str, Any] = {}


def agent_for(run: str, checkpoint: str, config: dict[str, Any], env: gym.Env) -> Any:
    key = f"{run}|{checkpoint}"
    if key not in _AGENTS:
        import torch

        from reach.agents.ddpg import DDPGConfig
        from reach.agents.dqn import DQNConfig
        from reach.train import build_agent, saved_agent_values

        torch.set_num_threads(1)
        state = load_checkpoint(Path(checkpoint))
        name = config["agent"]
        values = {
            k: tuple(v) if isinstance(v, list) else v for k, v in saved_agent_values(config, name).items()
        }
        cfg_cls = DQNConfig if name == "dqn" else DDPGConfig
        agent = build_agent(
            cfg_cls(**values),
            config["task"],
            env.observation_space,
            env.action_space,
            config["steps"],
            torch.device("cpu"),
            0,
        )
        agent.load_state_dict(state["agent_state"])
        _AGENTS[key] = agent
    return _AGENTS[key]


def run_chunk(
    run: str, checkpoint: str, config: dict[str, Any], domain: str, seeds: list[int]
) -> list[dict[str, Any]]:
    """Greedy episodes of one domain on the given seeds (runs in a worker)."""
    import reach  # noqa: F401  (GL backend and env registration in a spawned worker)
    from reach.sim import make_env

    env = make_env(config["task"], **env_kwargs_from(config, domain))
    agent = agent_for(run, checkpoint, config, env)
    records = []
    for episode_seed in seeds:
        obs, info = env.reset(seed=episode_seed)
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs[None], eval_mode=True)[0])
            total += float(reward)
            steps += 1
            done = terminated or truncated
        records.append(
            {
                "episode_seed": episode_seed,
                "success": bool(info["success"]),
                "final_distance": float(info["distance"]),
                "steps": steps,
                "return": total,
            }
        )
    env.close()
    return records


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
        "per_episode": records,
    }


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
    checkpoint = cfg.checkpoint or cfg.run / "checkpoints" / "latest.pt"
    config, state = load_run(cfg.run, checkpoint)
    seeds = episode_seeds(cfg.seed, cfg.episodes)
    units = [(d, seeds[i : i + CHUNK]) for d in domains for i in range(0, len(seeds), CHUNK)]
    args = [(str(cfg.run), str(checkpoint), config, d, s) for d, s in units]
    bar = tqdm(total=len(units) * CHUNK, desc="eval", unit="ep", disable=not cfg.progress)
    results: list[list[dict[str, Any]]] = []
    if cfg.workers == 1:
        for a in args:
            results.append(run_chunk(*a))
            bar.update(len(a[4]))
    else:
        with ProcessPoolExecutor(cfg.workers, mp_context=mp.get_context("spawn")) as pool:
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
        "seed": cfg.seed,
        "episodes": cfg.episodes,
        "domains": {d: summarize(r) for d, r in per_domain.items()},
        "paired": {
            f"{a} - {b}": paired_records(per_domain[a], per_domain[b], cfg.seed)
            for a, b in combinations(domains, 2)
        },
    }
    atomic_write_json(cfg.out, out)
    width = max(24, *map(len, domains))
    for d, entry in out["domains"].items():
        lo, hi = entry["ci95"]
        print(
            f"  {d:<{width}} success {entry['success_rate']:6.1%} [{lo:.1%}, {hi:.1%}]  "
            f"final distance {entry['final_distance_mean']:.3f} m  steps {entry['steps_mean']:.1f}"
        )
    print(f"wrote {cfg.out}")
    return out


__all__ = [
    "EvalConfig",
    "agent_for",
    "episode_seeds",
    "evaluate_run",
    "load_run",
    "summarize",
]
