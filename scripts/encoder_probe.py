"""How fast an image encoder learns where the fingertip and the target are (BENCHMARKS.md).

    python scripts/encoder_probe.py [--encoders conv,keypoints] [--updates 6000] [--domain sim]
        [--episodes 300] [--steps-per-episode 100] [--channels 16,32,32] [--jitter 0]
        [--channel-gain 0] [--image-size 64]
    python scripts/encoder_probe.py --run RUN_DIR [--checkpoint CK] [--domain sim] [--episodes 300]

A supervised diagnostic, not RL: 300 ``reach-3dof`` episodes of uniform random actions
(seeds 0-299, up to 100 steps each; ``--episodes`` for more, which under ``randomized``
also means more appearances; ``--steps-per-episode`` for fewer frames per appearance)
give 64x64 frames labelled with the fingertip and target xy. Each encoder, with the DQN
head's shape (a 256-unit hidden layer) and 4 outputs, regresses those 4 numbers (MSE,
Adam 5e-4, batch 32, 2 torch threads); the mean Euclidean error in metres on the last
15% of the frames (held-out episodes) is printed every 1,000 updates. A Q-network has to
learn the same positions from a far noisier signal.
``--jitter S`` applies per-image random brightness, contrast and saturation factors in
``[1 - S, 1 + S]`` to each training batch, and ``--channel-gain G`` a random gain in
``[1 - G, 1 + G]`` per image and colour channel (augmentation; held-out frames are left
as rendered).

With ``--run``, nothing is trained: the auxiliary localization head of a DQN run trained
with ``--dqn.aux-weight`` (its newest checkpoint, or ``--checkpoint``) is scored the same
way on every frame of ``--episodes`` episodes from seeds 1,000,000 on (the evaluation
seeds, held out from training resets).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import reach  # noqa: F401  (registers the envs)
from reach.agents.aux import AUX_DIM, localization_errors
from reach.agents.encoders import make_encoder
from reach.agents.runtime import adam
from reach.sim import get_task
from reach.vision.augment import color_jitter


def frames(
    domain: str, episodes: int = 300, seed_base: int = 0, image_size: int = 64, steps: int = 100
) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames of random-action episodes and their (fingertip xy, target xy) labels."""
    env = gym.make(get_task("reach-3dof").gym_id, obs_mode="pixels", domain=domain, image_size=image_size)
    rng = np.random.default_rng(0)
    xs, ys = [], []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed_base + ep)
        for _ in range(steps):
            xs.append(obs)
            ys.append(np.concatenate([info["fingertip"][:2], info["target"][:2]]))
            obs, _, terminated, truncated, info = env.step(int(rng.integers(9)))
            if terminated or truncated:
                break
    env.close()
    return torch.as_tensor(np.array(xs)), torch.as_tensor(np.array(ys, dtype=np.float32))


def augment(images: torch.Tensor, jitter: float, gain: float) -> torch.Tensor:
    """Colour jitter and per-channel gains on uint8 ``(B, H, W, C)`` frames (0, 0: unchanged)."""
    if not jitter and not gain:
        return images
    x = images.permute(0, 3, 1, 2)
    if jitter:
        x = color_jitter(x, jitter, jitter, jitter)
    if gain:
        g = 1 + gain * (2 * torch.rand(len(x), x.shape[1], 1, 1) - 1)
        x = (x.float() * g).round_().clamp_(0, 255).to(torch.uint8)
    return x.permute(0, 2, 3, 1).contiguous()


def errors(predicted: torch.Tensor, labels: torch.Tensor) -> np.ndarray:
    """Mean Euclidean error (m) of the fingertip and of the target."""
    return localization_errors(predicted.numpy(), labels.numpy()).mean(0)


def score_run(run: Path, checkpoint: Path | None, domain: str, episodes: int) -> None:
    """Print the held-out error of a run's auxiliary localization head."""
    from reach.eval.harness import load_run
    from reach.runs.config import EVAL_SEED_BASE, env_kwargs_from
    from reach.runs.policy import load_agent
    from reach.runs.rundir import RunDir
    from reach.sim import make_env

    ck = checkpoint or RunDir(run).latest
    config, state = load_run(run, ck)  # refuses a folder that is not a run, or a bad config
    env = make_env(config["task"], **env_kwargs_from(config, domain))
    agent = load_agent(str(run), str(ck), config, env)
    env.close()
    if agent.q.aux is None:  # localize would refuse too; this names the run
        raise SystemExit(f"{run} was trained without the auxiliary loss (dqn.aux_weight 0): no head to score")
    x, y = frames(domain, episodes, EVAL_SEED_BASE, config["image_size"])
    torch.set_num_threads(2)
    # Fingertip and target xy first; with aux_links, the link directions follow.
    per_frame = localization_errors(agent.localize(x.numpy(), chunk=512), y.numpy())
    err, med = per_frame.mean(axis=0), np.median(per_frame, axis=0)
    step = state["step"]
    print(
        f"{run} at step {step}, {domain}, {len(x)} frames of {episodes} held-out episodes: "
        f"fingertip {err[0]:.3f} m, target {err[1]:.3f} m (medians {med[0]:.3f}, {med[1]:.3f} m)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encoders", default="conv,keypoints")
    parser.add_argument("--updates", type=int, default=6000)
    parser.add_argument("--domain", default="sim")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--channels", default="16,32,32", help="encoder widths")
    parser.add_argument("--image-size", type=int, default=64, help="frame size (training only)")
    parser.add_argument("--steps-per-episode", type=int, default=100, help="frames per episode at most")
    parser.add_argument("--jitter", type=float, default=0.0, help="colour jitter strength, 0 to 1")
    parser.add_argument("--channel-gain", type=float, default=0.0, help="per-channel gain range, 0 to 1")
    parser.add_argument("--run", type=Path, help="score this DQN run's auxiliary head instead of training")
    parser.add_argument("--checkpoint", type=Path, help="with --run: this checkpoint (default: latest)")
    args = parser.parse_args()
    if args.episodes < 2 or args.updates < 1:
        parser.error("--episodes must be at least 2 (the last 15% are held out) and --updates at least 1")
    if args.image_size < 20:
        parser.error(f"--image-size: at least 20, got {args.image_size}")
    if not (0 <= args.jitter <= 1 and 0 <= args.channel_gain <= 1):
        parser.error("--jitter and --channel-gain must be in [0, 1]")
    try:
        channels = tuple(int(c) for c in args.channels.split(","))
    except ValueError:
        parser.error(f"--channels: three comma-separated widths, got {args.channels!r}")
    if args.run is not None:
        if not (args.run / "config.json").is_file():
            parser.error(f"--run: {args.run} is not a run directory (no config.json)")
        if args.checkpoint is not None and not args.checkpoint.is_file():
            parser.error(f"--checkpoint: {args.checkpoint} does not exist")
        score_run(args.run, args.checkpoint, args.domain, args.episodes)
        return
    torch.set_num_threads(2)
    x, y = frames(args.domain, args.episodes, image_size=args.image_size, steps=args.steps_per_episode)
    n_train = int(len(x) * 0.85)
    print(f"{len(x)} frames, {n_train} for training")
    for name in args.encoders.split(","):
        torch.manual_seed(0)
        enc = make_encoder(gym.spaces.Box(0, 255, tuple(x.shape[1:]), np.uint8), channels, name)
        model = nn.Sequential(enc, nn.Linear(enc.out_dim, 256), nn.ReLU(), nn.Linear(256, AUX_DIM))
        opt = adam(model.parameters(), 5e-4)
        start = time.perf_counter()
        for it in range(1, args.updates + 1):
            idx = torch.randint(n_train, (32,))
            loss = nn.functional.mse_loss(model(augment(x[idx], args.jitter, args.channel_gain)), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if it % 1000 == 0:
                with torch.no_grad():
                    err = errors(model(x[n_train:]), y[n_train:])
                print(
                    f"{name:<10} {it:>6} updates {time.perf_counter() - start:6.1f} s   "
                    f"held-out error: fingertip {err[0]:.3f} m, target {err[1]:.3f} m",
                    flush=True,
                )


if __name__ == "__main__":
    main()
