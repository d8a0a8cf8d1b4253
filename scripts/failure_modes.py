"""How a trained run's greedy policy fails on reach-3dof (figures in BENCHMARKS.md).

    python scripts/failure_modes.py RUN_DIR [--checkpoint PATH] [--episodes 50] [--seed 0]
    python scripts/failure_modes.py --evals EVAL_JSON [EVAL_JSON ...] [--task reach-3dof]

Runs the latest (or the given) checkpoint greedily in the run's training domain on the episode seeds of
``reach eval --seed S`` and sorts each failed episode by what its last 10 actions do:

- ``stuck``: one action repeated while the joints do not move (a hold, or a push against a
  joint limit), so the arm stays where it is for the rest of the episode;
- ``repeat``: one action repeated that does move the arm (a sweep round a circle);
- ``two-cycle``: two actions alternating (back and forth between two poses);
- ``other``: anything else.

For continuous actions an action is told apart by its signs per joint. It also counts the
episodes whose target lies round the base the short way blocked by the first joint's limit
(turning the base by the bearing from the fingertip to the target would leave its range),
and the failures among them. With ``--evals`` it counts the same from the episodes that
``reach eval`` JSONs record (their seeds give the start pose and target), pooled over the files.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

import reach  # noqa: F401  (registers the envs)
from reach.eval.harness import episode_seeds, load_run
from reach.eval.policy import load_agent
from reach.sim import make_env
from reach.sim import task as T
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


def tally_evals(paths: list[Path], task: str) -> None:
    """Print the evals' episodes and failures, split by whether the short way round was blocked."""
    env = make_env(task, obs_mode="state")
    counts: Counter[tuple[bool, bool]] = Counter()
    for path in paths:
        for domain in json.loads(path.read_text(encoding="utf-8"))["domains"].values():
            for episode in domain["per_episode"]:
                _, info = env.reset(seed=episode["episode_seed"])
                hard = T.short_way_blocked(
                    info["joint_angles"], env.unwrapped.physics.target_xy(), env.unwrapped.cfg
                )
                counts[hard, bool(episode["success"])] += 1
    for hard, label in ((True, "short way round blocked"), (False, "the others")):
        failed, total = counts[hard, False], counts[hard, True] + counts[hard, False]
        print(f"{label}: {total} episodes, {failed} failed ({failed / max(total, 1):.1%})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, nargs="?")
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--evals", type=Path, nargs="+", default=None)
    parser.add_argument("--task", default="reach-3dof", help="the task the --evals ran on")
    args = parser.parse_args()
    if args.evals:
        tally_evals(args.evals, args.task)
        return
    if args.run is None:
        parser.error("give a run directory or --evals")
    checkpoint = args.checkpoint or args.run / "checkpoints" / "latest.pt"
    config, _ = load_run(args.run, checkpoint)
    env = make_env(config["task"], **env_kwargs_from(config, config["domain"]))
    agent = load_agent(str(args.run), str(checkpoint), config, env)
    task = env.unwrapped.cfg
    modes: Counter[str] = Counter()
    near, blocked, blocked_failed = 0, 0, 0
    for episode_seed in episode_seeds(args.seed, args.episodes):
        obs, info = env.reset(seed=episode_seed)
        hard = T.short_way_blocked(info["joint_angles"], env.unwrapped.physics.target_xy(), task)
        blocked += hard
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
            near += closest < 2 * task.success_radius
            blocked_failed += hard
    failed = sum(modes.values())
    print(f"{args.run}: {args.episodes - failed} of {args.episodes} reached the target")
    for mode, count in modes.most_common():
        print(f"  {mode}: {count}")
    print(f"  failures that came within twice the success radius: {near} of {failed}")
    print(
        f"  episodes with the short way round blocked: {blocked}, of which {blocked_failed} failed; "
        f"the others: {args.episodes - blocked}, of which {failed - blocked_failed} failed"
    )


if __name__ == "__main__":
    main()
