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
from typing import Any

import numpy as np

import reach  # noqa: F401  (registers the envs)
from reach.eval.harness import episode_seeds, load_run
from reach.runs.config import env_kwargs_from
from reach.runs.policy import policy_for
from reach.runs.rollout import rollout
from reach.sim import make_env
from reach.sim import task as T


def classify(actions: list[object], angles: list[np.ndarray]) -> str:
    """Failure mode of an episode from its last 10 actions and joint angles."""
    tail = [str(a) for a in actions[-10:]]
    if len(set(tail)) == 1:
        still = all(np.array_equal(angles[-1], q) for q in angles[-10:])
        return "stuck" if still else "repeat"
    if len(set(tail)) == 2 and all(tail[i] != tail[i + 1] for i in range(len(tail) - 1)):
        return "two-cycle"
    return "other"


def blocked_at_reset(env: Any) -> bool:
    """Whether the episode the env was just reset to has its short way round blocked."""
    arm = env.unwrapped
    return T.short_way_blocked(arm.physics.joint_angles(), arm.physics.target_xy(), arm.cfg)


def tally_evals(paths: list[Path], task: str) -> None:
    """Print the evals' episodes and failures, split by whether the short way round was blocked."""
    env = make_env(task, obs_mode="state")
    counts: Counter[tuple[bool, bool]] = Counter()
    for path in paths:
        for domain in json.loads(path.read_text(encoding="utf-8"))["domains"].values():
            for episode in domain["per_episode"]:
                env.reset(seed=episode["episode_seed"])
                counts[blocked_at_reset(env), bool(episode["success"])] += 1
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
    act = policy_for(str(args.run), str(checkpoint), config, env)
    radius = env.unwrapped.cfg.success_radius
    # Per episode: whether its short way round is blocked, its actions, joint angles, closest distance.
    hard: list[bool] = []
    actions: list[list[object]] = []
    angles: list[list[np.ndarray]] = []
    closest: list[float] = []

    def on_step(episode: int, step: int, obs: Any, info: dict[str, Any], action: Any, reward: Any) -> None:
        if step == 0:
            hard.append(blocked_at_reset(env))
            actions.append([])
            angles.append([])
            closest.append(np.inf)
            return
        actions[episode].append(int(action) if np.ndim(action) == 0 else tuple(np.sign(action).astype(int)))
        angles[episode].append(info["joint_angles"])
        closest[episode] = min(closest[episode], info["distance"])

    episodes = rollout(env, act, episode_seeds(args.seed, args.episodes), on_step=on_step)
    failures = [i for i, e in enumerate(episodes) if not e.info["success"]]
    modes = Counter(classify(actions[i], angles[i]) for i in failures)
    near = sum(closest[i] < 2 * radius for i in failures)
    blocked, blocked_failed = sum(hard), sum(hard[i] for i in failures)
    failed = len(failures)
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
