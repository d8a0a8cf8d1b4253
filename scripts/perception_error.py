"""Per-frame perception error of a heatmaps run, domain by domain: the teacher plays held-out
episodes in each domain (a fifth of its actions random, as in training), and the run's
network places the keypoints of every frame. Target and fingertip error in pixels of a
64-pixel image: median, mean and the share within 2 px; a group (``unseen``,
``validation``) also as the mean over its rooms.

    python scripts/perception_error.py runs/heatmaps-s0 --domains validation \\
        --json-out docs/results/perception/error_validation.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

ERROR_SEED = 100
"""Seed of the episodes (a stream of the supervised seeds no training run draws)."""
CLEAR_PX = 4.0
"""A target this far (64-px units) from every link's axis is clear of the arm: the link's
half-width (about 1.6 px) plus the target's radius (about 2.2 px)."""


def arm_distance(pixels):
    """Distance of each frame's target keypoint from the nearest link axis (segments between
    successive arm keypoints), in the frames' pixels."""
    import numpy as np

    a, b, t = pixels[:, :-2], pixels[:, 1:-1], pixels[:, -1:]
    ab = b - a
    u = np.clip(((t - a) * ab).sum(-1) / np.maximum((ab**2).sum(-1), 1e-9), 0, 1)
    return np.linalg.norm(a + u[..., None] * ab - t, axis=-1).min(axis=1)


def summary(errors) -> dict[str, float]:
    import numpy as np

    return {
        "median": float(np.median(errors)),
        "mean": float(errors.mean()),
        "within_2px": float((errors <= 2).mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run of --transfer.network heatmaps")
    parser.add_argument("--domains", default="validation", help="comma-separated domains or groups")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per domain (4 frames each)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args()

    import numpy as np
    import torch

    from reach.agents.student import build_network
    from reach.agents.transfer import network_arguments
    from reach.io import atomic_write_text
    from reach.runs.checkpoint import load_checkpoint, load_into
    from reach.runs.config import agent_config_from, env_kwargs_from, task_joints
    from reach.runs.policy import check_perception
    from reach.runs.rundir import RunDir
    from reach.training.supervised import collect_frames, episode_seeds_for
    from reach.vision.domains import ROOM_GROUPS, domain_list

    torch.set_num_threads(2)
    config = RunDir(args.run).read_config()
    n = task_joints(config["task"])
    arguments = network_arguments(config["image_size"], n, agent_config_from(config))
    if arguments.get("network") != "heatmaps":
        raise SystemExit(f"{args.run}: not a run of the heatmaps network")
    net = build_network(arguments)
    checkpoint = args.run / "checkpoints" / "latest.pt"
    saved = load_checkpoint(checkpoint)["agent_state"]
    check_perception(saved.get("perception"), arguments, str(checkpoint))
    load_into(net, saved["net"], checkpoint)
    out: dict[str, dict] = {}
    for i, name in enumerate(domain_list(args.domains)):
        kwargs = env_kwargs_from(config, name)
        seeds = episode_seeds_for(ERROR_SEED, args.episodes, 1000 + i)
        frames = collect_frames(config["task"], kwargs, seeds, 4, 0.2, ERROR_SEED, args.workers)
        found, _ = net.locate(frames.images, frames.colors)
        scale = 64 / config["image_size"]
        out[name] = {
            what: summary(np.linalg.norm(found[:, k] - frames.pixels[:, k], axis=1) * scale)
            for what, k in (("target", n + 1), ("fingertip", n))
        }
        clear = arm_distance(frames.pixels) * scale >= CLEAR_PX
        target = np.linalg.norm(found[:, n + 1] - frames.pixels[:, n + 1], axis=1) * scale
        out[name]["target_clear_of_arm"] = {**summary(target[clear]), "share": float(clear.mean())}
        if (~clear).any():
            out[name]["target_at_arm"] = summary(target[~clear])
        print(json.dumps({name: out[name]}), flush=True)
    for group, rooms in ROOM_GROUPS.items():
        scored = [out[r] for r in rooms if r in out]
        if scored:
            out[f"{group} (mean of {len(scored)} rooms)"] = {
                what: {
                    m: float(np.mean([s[what][m] for s in scored])) for m in ("median", "mean", "within_2px")
                }
                for what in ("target", "fingertip", "target_clear_of_arm")
            }
            print(json.dumps({group: out[f"{group} (mean of {len(scored)} rooms)"]}), flush=True)
    if args.json_out:
        atomic_write_text(args.json_out, json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
