"""Where the true target ranks among the modes of the summed target map in the episodes a
``modular-readings-maps`` policy lost to a confuser (figures in BENCHMARKS.md).

    python scripts/target_estimates.py RUN --fusion maps --seed 301 --episodes 200 --json-out est.json
    python scripts/target_modes.py RUN est.json --json-out modes.json

It plays again each ``locked`` episode of a ``scripts/target_estimates.py`` file (choose a
stream that reports nothing) and, at its last step, ranks the local maxima of the episode's
summed target log-probability map (each the maximum of its 7x7 cells, about a target disc's
width) and records the rank of the one within 3 cells of the true target (none when no mode
lies there) and the evidence gap per frame between the top mode and the target's cell: how
far the network's ranking is from the target, which no choice among the modes can cross.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run of --transfer.network heatmaps")
    parser.add_argument("estimates", type=Path, help="a scripts/target_estimates.py --fusion maps JSON")
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args()

    import numpy as np
    import torch
    from scipy.ndimage import maximum_filter

    import reach  # noqa: F401  (GL backend, env registration)
    from reach.io import atomic_write_json
    from reach.runs.config import env_kwargs_from
    from reach.runs.policy import policy_for
    from reach.runs.rollout import rollout
    from reach.runs.rundir import RunDir
    from reach.sim import make_env

    torch.set_num_threads(1)
    estimates = json.loads(args.estimates.read_text())
    if estimates.get("fusion") != "maps":
        raise SystemExit(f"{args.estimates}: not a --fusion maps file")
    config = RunDir(args.run).read_config()
    env = make_env(config["task"], **env_kwargs_from(config, estimates["domain"]))
    act = policy_for(str(args.run), str(RunDir(args.run).latest), config, env, "modular-readings-maps")
    reg, size = act.registration, act.net.image_size
    records = []
    for seed in [e["episode_seed"] for e in estimates["episodes"] if e["kind"] == "locked"]:
        last: dict = {}

        def playing(obs, info, last=last):
            last["target"] = np.asarray(info["target"])[:2]
            return act(obs, info)

        rollout(env, playing, [seed])
        evidence = reg.evidence.numpy()
        cells = evidence.shape[0]
        peaks = evidence == maximum_filter(evidence, size=7)
        order = np.argsort(-evidence[peaks])
        modes, values = np.argwhere(peaks)[order], evidence[peaks][order]
        scale, rotation, shift = reg.camera  # the fit the episode's last step was carried through
        plane = (last["target"] - shift) @ rotation / scale / reg.depth_ratio  # the image plane
        pixel = np.array([plane[0] + size / 2, size / 2 - plane[1]])
        cell = np.clip(np.round(pixel / (size / cells) - 0.5).astype(int)[::-1], 0, cells - 1)  # row, col
        near = np.flatnonzero(np.linalg.norm(modes - cell[None], axis=1) <= 3)
        records.append(
            {"episode_seed": seed, "frames": len(reg.targets),
             "target_mode_rank": int(near[0]) + 1 if len(near) else None,
             "gap_per_frame": float((values[0] - evidence[tuple(cell)]) / len(reg.targets))}
        )  # fmt: skip
        print(records[-1], flush=True)
    env.close()
    if args.json_out:
        atomic_write_json(
            args.json_out, {"run": str(args.run), "estimates": str(args.estimates), "episodes": records}
        )


if __name__ == "__main__":
    main()
