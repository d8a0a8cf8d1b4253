"""Where a heatmaps run's ``modular-readings`` policy puts the target, episode by episode, and
how its failures come about (figures in BENCHMARKS.md).

    python scripts/target_estimates.py runs/heatmaps-160-s0 --domain randomized-broad \\
        --episodes 100 --seed 300 --json-out docs/results/transfer2/estimates.json

It plays the episodes of ``reach eval --seed S`` (choose a stream that reports nothing: 100
reports, 200 validates) and records, at every step, how far the policy's target estimate
(the confidence-weighted median over the episode's frames so far) lies from the true
target. A failed episode is

- ``locked``: the estimate is off by more than the success radius at its first step and at
  its last (the network placed the target on something else and the frames agreed);
- ``late``: off at first, within the radius by the end, too late to reach it;
- ``lost``: within the radius at first, off by the end;
- ``reached-elsewhere``: within the radius at both ends, yet the arm did not get there.
"""

from __future__ import annotations

import argparse
import os
from collections import Counter
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def failure_kind(off_first: bool, off_last: bool) -> str:
    """A failed episode's kind from whether its target estimate was off (beyond the success
    radius) at its first step and at its last."""
    if off_last:
        return "locked" if off_first else "lost"
    return "late" if off_first else "reached-elsewhere"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run of --transfer.network heatmaps")
    parser.add_argument("--domain", default="randomized-broad")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=300, help="reach eval --seed whose episodes are played")
    parser.add_argument(
        "--fusion", default="median", choices=("median", "maps"),
        help="how the target is taken from the episode's frames (reach.agents.modular.FUSIONS)",
    )  # fmt: skip
    parser.add_argument(
        "--least-squares", action="store_true",
        help="register the camera by reweighted least squares alone, without the consensus search",
    )  # fmt: skip
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args()

    import numpy as np
    import torch

    import reach  # noqa: F401  (GL backend, env registration)
    from reach.agents.modular import CameraRegistration
    from reach.agents.perception import arm_radius
    from reach.eval.harness import episode_seeds
    from reach.io import atomic_write_json
    from reach.runs.config import env_kwargs_from
    from reach.runs.policy import policy_for
    from reach.runs.rollout import rollout
    from reach.runs.rundir import RunDir
    from reach.sim import get_task, make_env

    torch.set_num_threads(1)
    config = RunDir(args.run).read_config()
    env = make_env(config["task"], **env_kwargs_from(config, args.domain))
    act = policy_for(str(args.run), str(RunDir(args.run).latest), config, env, "modular-readings")
    consensus = None if args.least_squares else arm_radius(config["task"])
    act.registration = CameraRegistration(act.net.image_size, act.depth_ratio, args.fusion, consensus)
    radius = get_task(config["task"]).config.success_radius
    records = []
    for seed in episode_seeds(args.seed, args.episodes):
        errors: list[float] = []

        def estimating(obs, info, errors=errors):
            action = act(obs, info)
            errors.append(
                float(np.linalg.norm(np.asarray(act.last_estimate[-2:]) - np.asarray(info["target"])[:2]))
            )
            return action

        episode = rollout(env, estimating, [seed])[0]
        success = bool(episode.info["success"])
        kind = "success" if success else failure_kind(errors[0] > radius, errors[-1] > radius)
        records.append(
            {"episode_seed": seed, "success": success, "kind": kind, "steps": episode.steps,
             "first_error_m": errors[0], "last_error_m": errors[-1], "min_error_m": min(errors)}
        )  # fmt: skip
    env.close()
    kinds = Counter(r["kind"] for r in records)
    print(f"{args.run} on {args.domain}, {len(records)} episodes of reach eval --seed {args.seed}:")
    print("  " + ", ".join(f"{k} {n}" for k, n in kinds.most_common()))
    for r in records:
        if not r["success"]:
            print(
                f"  episode {r['episode_seed']}: {r['kind']}, target estimate off by "
                f"{r['first_error_m']:.3f} m at the first step, {r['last_error_m']:.3f} m at the last "
                f"(least {r['min_error_m']:.3f})"
            )
    if args.json_out:
        atomic_write_json(
            args.json_out,
            {
                "run": str(args.run),
                "domain": args.domain,
                "seed": args.seed,
                "fusion": args.fusion,
                "consensus": not args.least_squares,
                "kinds": dict(kinds),
                "episodes": records,
            },
        )


if __name__ == "__main__":
    main()
