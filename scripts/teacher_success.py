"""Success of the scripted teachers on state observations: the ceiling every pixel policy of
the sim-to-real pipeline is compared with.

    python scripts/teacher_success.py --task reach-3dof --episodes 1000
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="reach-3dof", help="arm task")
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per action mode")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episode seeds")
    args = parser.parse_args()

    from reach.agents.teachers import make_teacher
    from reach.eval.harness import episode_seeds
    from reach.eval.stats import wilson_interval
    from reach.runs.rollout import rollout, success_summary
    from reach.sim import get_task, make_env

    out = {}
    for mode in ("discrete", "continuous"):
        teacher = make_teacher(get_task(args.task).config, mode)
        env = make_env(args.task, obs_mode="state", action_mode=mode)
        try:
            episodes = rollout(
                env, lambda obs, info, t=teacher: t.act(obs[None])[0], episode_seeds(args.seed, args.episodes)
            )
        finally:
            env.close()
        summary = success_summary(episodes)
        k = round(summary["success_rate"] * len(episodes))
        out[mode] = {**summary, "ci95": list(wilson_interval(k, len(episodes)))}
    print(json.dumps({"task": args.task, "episodes": args.episodes, "seed": args.seed, **out}, indent=1))


if __name__ == "__main__":
    main()
