"""Baselines of reach-3dof that learn nothing (figures in BENCHMARKS.md, "How hard the task is").

    python scripts/task_baselines.py

1. Each constant action and a uniform random policy on the 100 episode seeds that
   `reach eval --seed 0` and the sweeps use.
2. A one-step greedy oracle (the action that most reduces the fingertip's distance) and a
   joint-space planner (the nearest of 400,000 sampled goal poses within the success
   radius, reached one 0.1 rad step at a time) on 500 / 300 sampled episodes.
"""

from __future__ import annotations

import numpy as np

import reach  # noqa: F401  (registers the envs)
from reach.eval.harness import episode_seeds
from reach.sim import make_env
from reach.sim import task as T


def policy_success(policy: object, seeds: list[int]) -> float:
    env = make_env("reach-3dof", obs_mode="state")
    wins = 0
    for seed in seeds:
        env.reset(seed=seed)
        done, info = False, {}
        while not done:
            _, _, terminated, truncated, info = env.step(policy())  # type: ignore[operator]
            done = terminated or truncated
        wins += bool(info["success"])
    return wins / len(seeds)


def main() -> None:
    seeds = episode_seeds(0, 100)
    for action in range(9):
        print(f"constant action {action}: {policy_success(lambda a=action: a, seeds):.0%}")
    rng = np.random.default_rng(0)
    print(f"uniform random: {policy_success(lambda: int(rng.integers(9)), seeds):.0%}")

    cfg = T.ArmTaskConfig()
    rng = np.random.default_rng(0)
    wins = 0
    for _ in range(500):
        q, goal = T.sample_episode(rng, cfg)
        for _ in range(cfg.max_steps):
            nxt = [T.apply_discrete(q, a, cfg.joint_step, cfg.joint_limits) for a in range(9)]
            q = min(nxt, key=lambda n: np.linalg.norm(T.planar_chain(n, cfg.link_lengths)[-1] - goal))
            if np.linalg.norm(T.planar_chain(q, cfg.link_lengths)[-1] - goal) <= cfg.success_radius:
                wins += 1
                break
    print(f"one-step greedy oracle: {wins / 500:.1%}")

    low = np.array([lo for lo, _ in cfg.joint_limits])
    high = np.array([hi for _, hi in cfg.joint_limits])
    poses = rng.uniform(low, high, size=(400_000, 3))
    angles = np.cumsum(poses, axis=1)
    lengths = np.array(cfg.link_lengths)
    tips = np.stack([(np.cos(angles) * lengths).sum(1), (np.sin(angles) * lengths).sum(1)], axis=1)
    steps = []
    for _ in range(300):
        q, goal = T.sample_episode(rng, cfg)
        inside = np.linalg.norm(tips - goal, axis=1) <= 0.8 * cfg.success_radius
        steps.append(np.ceil(np.abs(poses[inside] - q).sum(1) / cfg.joint_step).min())
    steps_arr = np.array(steps)
    print(
        f"joint-space planner: {np.mean(steps_arr <= cfg.max_steps):.0%} within {cfg.max_steps} steps; "
        f"steps median {np.median(steps_arr):.0f}, 99th percentile {np.percentile(steps_arr, 99):.0f}, "
        f"max {steps_arr.max():.0f}"
    )


if __name__ == "__main__":
    main()
