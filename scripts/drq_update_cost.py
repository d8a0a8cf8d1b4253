"""What one update of DrQ's SAC costs on this CPU, before any SAC is built (BENCHMARKS.md).

    python scripts/drq_update_cost.py [--batches 512,256,128] [--updates 3]
        [--encoders drq,conv,keypoints] [--json-out F]

DrQ's network for the PlaNet benchmark (Kostrikov et al. 2020): 84x84 frames stacked three
deep, an encoder of four 3x3 convolutions of 32 channels (the first of stride 2, so its maps
are 35x35), a trunk to 50 features with LayerNorm and tanh, twin critics and an actor of
two 1,024-unit layers. One update as DrQ makes it: the critic's target averaged over K = 2
augmentations of the next observation (no gradient), its loss over M = 2 augmentations of
the observation (the encoder trained by the critic), and every second update the actor and
the temperature (the encoder detached). Random pixels, Adam, ``torch.set_num_threads`` at
the machine's cores; only times are measured, nothing is learnt. ``--encoders`` also times
the same update with reach's encoders (``conv``, ``keypoints``: an 8x8 stride-4 stem) in
place of DrQ's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def drq_networks(action_dim: int = 2, stack: int = 3, size: int = 84):
    """DrQ's encoder, twin critics and actor (torch modules) for ``stack`` RGB frames."""
    import torch
    from torch import nn

    encoder = nn.Sequential(
        nn.Conv2d(3 * stack, 32, 3, stride=2), nn.ReLU(),
        nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
        nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
        nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
        nn.Flatten(),
    )  # fmt: skip
    features = int(encoder(torch.zeros(1, 3 * stack, size, size)).shape[1])
    trunk = nn.Sequential(nn.Linear(features, 50), nn.LayerNorm(50), nn.Tanh())

    def mlp(inputs: int, outputs: int) -> nn.Module:
        return nn.Sequential(
            nn.Linear(inputs, 1024), nn.ReLU(), nn.Linear(1024, 1024), nn.ReLU(), nn.Linear(1024, outputs)
        )

    critics = nn.ModuleList([mlp(50 + action_dim, 1), mlp(50 + action_dim, 1)])
    actor = mlp(50, 2 * action_dim)
    return encoder, trunk, critics, actor, features


def time_updates(batch: int, updates: int, encoder_kind: str = "drq", k: int = 2, m: int = 2) -> float:
    """Median seconds of one DrQ update at ``batch`` (see the module), with DrQ's encoder or
    one of reach's (``conv``, ``keypoints``: their default widths, on uint8 frames)."""
    import copy

    import torch

    encoder, trunk, critics, actor, _ = drq_networks()
    obs = torch.rand(batch, 9, 84, 84)
    if encoder_kind != "drq":
        import gymnasium as gym
        import numpy as np

        from reach.agents.encoders import make_encoder

        encoder = make_encoder(gym.spaces.Box(0, 255, (84, 84, 9), np.uint8), image_encoder=encoder_kind)
        trunk = torch.nn.Sequential(
            torch.nn.Linear(encoder.out_dim, 50), torch.nn.LayerNorm(50), torch.nn.Tanh()
        )
        obs = torch.randint(0, 256, (batch, 84, 84, 9), dtype=torch.uint8)
    target = copy.deepcopy(torch.nn.ModuleList([encoder, trunk, critics]))
    critic_opt = torch.optim.Adam(
        [*encoder.parameters(), *trunk.parameters(), *critics.parameters()], lr=1e-3
    )
    actor_opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    action = torch.rand(batch, 2) * 2 - 1
    seconds = []
    for step in range(updates + 1):
        start = time.perf_counter()
        with torch.no_grad():  # the target, averaged over k augmentations of the next frames
            q = 0
            for _ in range(k):
                z = target[1](target[0](obs))
                a = torch.tanh(actor(z)[:, :2])
                q = q + torch.min(*(c(torch.cat([z, a], 1)) for c in target[2])) / k
        loss = 0
        for _ in range(m):  # the critic's loss over m augmentations
            z = trunk(encoder(obs))
            for c in critics:
                loss = loss + ((c(torch.cat([z, action], 1)) - q) ** 2).mean() / m
        critic_opt.zero_grad()
        loss.backward()
        critic_opt.step()
        if step % 2 == 0:  # the actor and temperature every second update, encoder detached
            z = trunk(encoder(obs)).detach()
            a = torch.tanh(actor(z)[:, :2])
            actor_loss = -torch.min(*(c(torch.cat([z, a], 1)) for c in critics)).mean()
            actor_opt.zero_grad()
            actor_loss.backward()
            actor_opt.step()
        if step:  # the first update warms the allocator and kernels
            seconds.append(time.perf_counter() - start)
    seconds.sort()
    return seconds[len(seconds) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", default="512,256,128")
    parser.add_argument("--updates", type=int, default=3)
    parser.add_argument("--encoders", default="drq", help="comma-separated: drq, conv, keypoints")
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args()

    import reach  # noqa: F401  (before torch: reach sets the allocator's THP default)

    # isort: split
    import torch

    from reach.bench.common import machine
    from reach.io import atomic_write_json

    torch.set_num_threads(max(1, torch.get_num_threads()))
    _, _, _, _, features = drq_networks()
    rows: dict[str, dict[int, float]] = {}
    for kind in args.encoders.split(","):
        for batch in (int(b) for b in args.batches.split(",")):
            seconds = rows.setdefault(kind, {})[batch] = time_updates(batch, args.updates, kind)
            hours = 25_000 * seconds / 3600  # 100k env steps at action repeat 4: one update a step
            print(f"{kind} encoder, batch {batch}: {seconds:.2f} s an update; 25,000 updates {hours:.1f} h")
    if args.json_out:
        atomic_write_json(
            args.json_out,
            {"encoder_features": features, "threads": torch.get_num_threads(), "machine": machine(),
             "seconds_per_update": rows},
        )  # fmt: skip


if __name__ == "__main__":
    main()
