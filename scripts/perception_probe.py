"""Probe the keypoint network (:class:`reach.agents.heatmaps.HeatmapNet`) before any pipeline:
fit it on labelled frames of ``randomized-broad`` rooms (under the solvability rule, the
target's colour given) and measure its target and fingertip error on held-out broad rooms
and on the validation rooms (never an evaluation room), in pixels of a 64-pixel image, at
points along the fit (its learning curve).

    python scripts/perception_probe.py --size 128 --rooms 3000 --batches 3000 \\
        --json-out docs/results/perception/probe_128.json
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def errors(net, frames, keypoint: int) -> dict[str, float]:
    """Median, mean and share within 2 px (64-px units) of one keypoint's error."""
    import numpy as np

    pixels, _ = net.locate(frames.images, frames.colors)
    e = np.linalg.norm(pixels[:, keypoint] - frames.pixels[:, keypoint], axis=1) * (64 / net.image_size)
    return {"median": float(np.median(e)), "mean": float(e.mean()), "within_2px": float((e <= 2).mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=128, help="input image side (pixels)")
    parser.add_argument("--rooms", type=int, default=3000, help="training rooms (8 frames each)")
    parser.add_argument("--batches", type=int, default=3000, help="batches of the fit")
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--checks", type=int, default=4, help="evaluations along the fit")
    parser.add_argument("--workers", type=int, default=2, help="render workers")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--channels", default="16,32,64", help="widths of the encoder's last three stages (HeatmapConfig)"
    )
    parser.add_argument("--json-out", help="write the figures here")
    args = parser.parse_args()

    import numpy as np
    import torch

    from reach.agents.heatmaps import HeatmapConfig, HeatmapNet, heatmap_loss
    from reach.io import atomic_write_text
    from reach.training.supervised import collect_frames, episode_seeds_for
    from reach.vision.validation import VALIDATION

    torch.set_num_threads(2)
    env = {"action_mode": "discrete", "domain": "randomized-broad", "image_size": args.size}
    started = time.perf_counter()
    train = collect_frames(
        "reach-3dof", env, episode_seeds_for(args.seed, args.rooms, 1), 8, 0.2, args.seed, args.workers
    )
    held = collect_frames("reach-3dof", env, episode_seeds_for(args.seed, 200, 99), 3, 0.2, 1, args.workers)
    rooms = {}
    for i, name in enumerate(VALIDATION):
        room_env = {**env, "domain": name}
        rooms[name] = collect_frames(
            "reach-3dof", room_env, episode_seeds_for(7, 15, 200 + i), 4, 0.2, 2, args.workers
        )
    render_s = time.perf_counter() - started
    print(f"rendered {len(train)} training frames in {render_s:.0f} s", flush=True)

    n = 3
    torch.manual_seed(args.seed)
    channels = tuple(int(c) for c in args.channels.split(","))
    net = HeatmapNet(args.size, n, HeatmapConfig(channels))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, args.batches)
    rng = np.random.default_rng(args.seed)
    curve, fit_s = [], 0.0
    every = max(1, args.batches // args.checks)
    for b in range(1, args.batches + 1):
        t = time.perf_counter()
        idx = rng.integers(len(train), size=args.batch_size)
        logits = net(torch.from_numpy(train.images[idx]), torch.from_numpy(train.colors[idx]))
        loss = heatmap_loss(net, logits, torch.from_numpy(train.pixels[idx]))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        fit_s += time.perf_counter() - t
        if b % every == 0 or b == args.batches:
            point = {"batches": b, "fit_s": round(fit_s, 1), "loss": float(loss.detach())}
            for what, k in (("target", n + 1), ("fingertip", n)):
                point[f"broad_{what}"] = errors(net, held, k)
                per_room = {name: errors(net, f, k) for name, f in rooms.items()}
                point[f"validation_{what}"] = {
                    "median_of_rooms": float(np.median([r["median"] for r in per_room.values()])),
                    "mean": float(np.mean([r["mean"] for r in per_room.values()])),
                    "within_2px": float(np.mean([r["within_2px"] for r in per_room.values()])),
                    "rooms": per_room,
                }
            curve.append(point)
            brief = {
                k: {m: round(v[m], 2) for m in ("median", "mean", "within_2px")}
                for k, v in point.items()
                if k.startswith("broad")
            }
            val = {
                k: {m: round(v[m], 2) for m in ("median_of_rooms", "mean", "within_2px")}
                for k, v in point.items()
                if k.startswith("validation")
            }
            print(json.dumps({"batches": b, "fit_s": point["fit_s"], **brief, **val}), flush=True)
    out = {
        "size": args.size,
        "rooms": args.rooms,
        "frames": len(train),
        "batch_size": args.batch_size,
        "channels": list(channels),
        "weights": sum(p.numel() for p in net.parameters()),
        "render_s": round(render_s, 1),
        "seconds_per_batch": round(fit_s / args.batches, 4),
        "curve": curve,
    }
    if args.json_out:
        os.makedirs(os.path.dirname(args.json_out) or ".", exist_ok=True)
        atomic_write_text(args.json_out, json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
