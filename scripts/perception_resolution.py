"""Perception at two input resolutions on ``randomized-broad``, for the same wall-clock fit
budget: keypoint errors on held-out training rooms (never an evaluation room), in pixels of
a 64x64 image, so the resolutions compare on one scale.

    python scripts/perception_resolution.py --sizes 64 128 --rooms 3000 --seconds 480
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 128], help="image sizes")
    parser.add_argument("--rooms", type=int, default=3000, help="training rooms (10 frames each)")
    parser.add_argument("--held-out", type=int, default=200, help="held-out rooms (3 frames each)")
    parser.add_argument("--seconds", type=float, default=480.0, help="fit budget per size")
    parser.add_argument("--workers", type=int, default=2, help="render workers")
    args = parser.parse_args()

    import numpy as np
    import torch

    from reach.agents.perception import PerceptionConfig, PerceptionNet
    from reach.training.fit import FitConfig, fit
    from reach.training.supervised import collect_frames, episode_seeds_for

    torch.set_num_threads(2)
    out = {}
    for size in args.sizes:
        env = {"action_mode": "discrete", "domain": "randomized-broad", "image_size": size}
        started = time.perf_counter()
        train = collect_frames(
            "reach-3dof", env, episode_seeds_for(0, args.rooms, 1), 10, 0.2, 0, args.workers
        )
        held = collect_frames(
            "reach-3dof", env, episode_seeds_for(0, args.held_out, 99), 3, 0.2, 1, args.workers
        )
        rendered = time.perf_counter() - started
        torch.manual_seed(0)
        net = PerceptionNet(size, 3, PerceptionConfig(), 9)
        probe = time.perf_counter()
        fit(net, train, FitConfig(updates=20, batch_size=64), 0)
        per_update = (time.perf_counter() - probe) / 20
        updates = max(20, int(args.seconds / per_update))
        torch.manual_seed(0)
        net = PerceptionNet(size, 3, PerceptionConfig(), 9)
        began = time.perf_counter()
        fit(net, train, FitConfig(updates=updates, batch_size=64), 0)
        fitted = time.perf_counter() - began
        predicted = net.named_pixels(held.images)
        error = np.linalg.norm(predicted - held.pixels, axis=2) * (64 / size)
        out[size] = {
            "frames": len(train),
            "render_s": rendered,
            "updates": updates,
            "fit_s": fitted,
            "median_px64": np.median(error, axis=0).round(2).tolist(),
            "mean_px64": error.mean(axis=0).round(2).tolist(),
            "within_1px64": (error <= 1.0).mean(axis=0).round(3).tolist(),
        }
        print(json.dumps({size: out[size]}), flush=True)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
