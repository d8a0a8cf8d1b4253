"""How fast an image encoder learns where the fingertip and the target are (BENCHMARKS.md).

    python scripts/encoder_probe.py [--encoders conv,keypoints] [--updates 6000] [--domain sim]
        [--episodes 300]
    python scripts/encoder_probe.py --run RUN_DIR [--checkpoint CK] [--domain sim] [--episodes 300]

A supervised diagnostic, not RL: 300 ``reach-3dof`` episodes of uniform random actions
(seeds 0-299, up to 100 steps each; ``--episodes`` for more, which under ``randomized``
also means more appearances) give 64x64 frames labelled with the fingertip and
target xy. Each encoder, with the DQN head's shape (a 256-unit hidden layer) and 4
outputs, regresses those 4 numbers (MSE, Adam 5e-4, batch 32, 2 torch threads); the mean
Euclidean error in metres on the last 15% of the frames (held-out episodes) is printed
every 1,000 updates. A Q-network has to learn the same positions from a far noisier signal.

With ``--run``, nothing is trained: the auxiliary localization head of a DQN run trained
with ``--dqn.aux-weight`` (its newest checkpoint, or ``--checkpoint``) is scored the same
way on every frame of ``--episodes`` episodes from seeds 1,000,000 on (the evaluation
seeds, held out from training resets).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import reach  # noqa: F401  (registers the envs)
from reach.agents.encoders import adam, make_encoder
from reach.sim import get_task


def frames(domain: str, episodes: int = 300, seed_base: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames of random-action episodes and their (fingertip xy, target xy) labels."""
    env = gym.make(get_task("reach-3dof").gym_id, obs_mode="pixels", domain=domain)
    rng = np.random.default_rng(0)
    xs, ys = [], []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed_base + ep)
        for _ in range(100):
            xs.append(obs)
            ys.append(np.concatenate([info["fingertip"][:2], info["target"][:2]]))
            obs, _, terminated, truncated, info = env.step(int(rng.integers(9)))
            if terminated or truncated:
                break
    env.close()
    return torch.as_tensor(np.array(xs)), torch.as_tensor(np.array(ys, dtype=np.float32))


def errors(predicted: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Mean Euclidean error (m) of the fingertip and of the target."""
    return (predicted - labels).view(-1, 2, 2).norm(dim=2).mean(0)


def score_run(run: Path, checkpoint: Path | None, domain: str, episodes: int) -> None:
    """Print the held-out error of a run's auxiliary localization head."""
    from reach.checkpoint import load_checkpoint
    from reach.eval.harness import agent_for
    from reach.sim import make_env
    from reach.train import EVAL_SEED_BASE, RunDir, env_kwargs_from

    config = json.loads(RunDir(run).config.read_text())
    ck = checkpoint or RunDir(run).latest
    env = make_env(config["task"], **env_kwargs_from(config, domain))
    agent = agent_for(str(run), str(ck), config, env)
    env.close()
    if agent.q.aux is None:
        raise SystemExit(f"{run} was trained without the auxiliary loss (dqn.aux_weight 0): no head to score")
    x, y = frames(domain, episodes, EVAL_SEED_BASE)
    torch.set_num_threads(2)
    with torch.no_grad():
        pred = torch.cat([agent.q.aux(agent.q.encoder(chunk)) for chunk in x.split(512)])
    err = errors(pred, y)
    per_frame = (pred - y).view(-1, 2, 2).norm(dim=2)
    med = per_frame.median(dim=0).values
    step = load_checkpoint(ck)["step"]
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
    parser.add_argument("--run", type=Path, help="score this DQN run's auxiliary head instead of training")
    parser.add_argument("--checkpoint", type=Path, help="with --run: this checkpoint (default: latest)")
    args = parser.parse_args()
    if args.episodes < 2 or args.updates < 1:
        parser.error("--episodes must be at least 2 (the last 15% are held out) and --updates at least 1")
    if args.run is not None:
        if not (args.run / "config.json").is_file():
            parser.error(f"--run: {args.run} is not a run directory (no config.json)")
        if args.checkpoint is not None and not args.checkpoint.is_file():
            parser.error(f"--checkpoint: {args.checkpoint} does not exist")
        score_run(args.run, args.checkpoint, args.domain, args.episodes)
        return
    torch.set_num_threads(2)
    x, y = frames(args.domain, args.episodes)
    n_train = int(len(x) * 0.85)
    print(f"{len(x)} frames, {n_train} for training")
    for name in args.encoders.split(","):
        torch.manual_seed(0)
        enc = make_encoder(gym.spaces.Box(0, 255, (64, 64, 3), np.uint8), (16, 32, 32), name)
        model = nn.Sequential(enc, nn.Linear(enc.out_dim, 256), nn.ReLU(), nn.Linear(256, 4))
        opt = adam(model.parameters(), 5e-4)
        start = time.perf_counter()
        for it in range(1, args.updates + 1):
            idx = torch.randint(n_train, (32,))
            loss = nn.functional.mse_loss(model(x[idx]), y[idx])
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
