"""How a trained run's greedy policy fails on reach-3dof (figures in BENCHMARKS.md).

    python scripts/failure_modes.py RUN_DIR [--checkpoint PATH] [--episodes 50] [--seed 0]

Runs the latest (or the given) checkpoint greedily in the run's training domain on the episode seeds of
``reach eval --seed S`` and sorts each failed episode by what its last 10 actions do:

- ``stuck``: one action repeated while the joints do not move (a hold, or a push against a
  joint limit), so the arm stays where it is for the rest of the episode;
- ``repeat``: one action repeated that does move the arm (a sweep round a circle);
- ``two-cycle``: two actions alternating (back and forth between two poses);
- ``other``: anything else.

For continuous actions an action is told apart by its signs per joint.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

import reach  # noqa: F401  (registers the envs)
from reach.eval.harness import agent_for, episode_seeds
from reach.sim import make_env
from reach.training.config import env_kwargs_from


def classify(actions: list[object], angles: list[np.ndarray]) -> str:
    """Failure mode of an episode from its last 10 actions and joint angles."""
    tail = [str(a) for a in actions[-10:]]
    if len(set(tail)) == 1:
        still = all(np.array_equal(angles[-1], q) for q in angles[-10:])
        return "stuck" if still else "repeat"
    if len(set(tail)) == 2 and all(tail[i] != tail[i + 1] for i in range(len(tail) - 1)):
        return "two-cycle"
    return "other"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    config = json.loads((args.run / "config.json").read_text(encoding="utf-8"))
    env = make_env(config["task"], **env_kwargs_from(config, config["domain"]))
    checkpoint = args.checkpoint or args.run / "checkpoints" / "latest.pt"
    agent = agent_for(str(args.run), str(checkpoint), config, env)
    modes: Counter[str] = Counter()
    near = 0
    for episode_seed in episode_seeds(args.seed, args.episodes):
        obs, info = env.reset(seed=episode_seed)
        actions, angles, closest, done = [], [], np.inf, False
        while not done:
            action = agent.act(obs[None], eval_mode=True)[0]
            obs, _, terminated, truncated, info = env.step(action)
            actions.append(int(action) if np.ndim(action) == 0 else tuple(np.sign(action).astype(int)))
            angles.append(info["joint_angles"])
            closest = min(closest, info["distance"])
            done = terminated or truncated
        if not info["success"]:
            modes[classify(actions, angles)] += 1
            near += closest < 2 * env.unwrapped.cfg.success_radius
    failed = sum(modes.values())
    print(f"{args.run}: {args.episodes - failed} of {args.episodes} reached the target")
    for mode, count in modes.most_common():
        print(f"  {mode}: {count}")
    print(f"  failures that came within twice the success radius: {near} of {failed}")


if __name__ == "__main__":
    main()
