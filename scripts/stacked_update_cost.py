"""What one DrQ-style DDPG update costs on stacked frames (BENCHMARKS.md).

    python scripts/stacked_update_cost.py [--image-size 84] [--frame-stack 3] [--batch 256]
        [--updates 15] [--rounds 2]

A replay memory of ``--image-size`` frames (random pixels, 250-step episodes) is filled
with 12,000 steps; then each round, in a fresh process, times ``--updates`` batches: the
replay's ``sample`` (n-step targets and frame stacks built from single frames) and
``DDPG.update`` on it, with the agent's defaults and ``gamma`` 0.99. A second row per
round runs the same with ``THP_MEM_ALLOC_ENABLE=0`` (no transparent huge pages for torch's
tensors). Run it with ``PYTHONPATH`` at another checkout to time that code instead.
Only times are compared; nothing is learnt.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys


def _child(size: int, stack: int, batch: int, updates: int) -> dict[str, float]:
    import time

    import reach  # noqa: F401  (before torch: reach sets the allocator's THP default)

    # isort: split

    import gymnasium as gym
    import numpy as np
    import torch

    from reach.agents.ddpg import DDPG, DDPGConfig
    from reach.agents.replay import ReplayBuffer

    rng = np.random.default_rng(0)
    rb = ReplayBuffer(
        30_000, (size, size, 3), np.uint8, (2,), np.float32, n_step=3, gamma=0.99, frame_stack=stack
    )
    frames = rng.integers(0, 255, (300, size, size, 3), dtype=np.uint8)
    for t in range(12_000):
        rb.add(
            frames[t % 300][None],
            rng.uniform(-1, 1, (1, 2)).astype(np.float32),
            np.zeros(1, np.float32),
            frames[(t + 1) % 300][None],
            np.array([False]),
            np.array([t % 250 == 249]),
        )
    obs_space = gym.spaces.Box(0, 255, (size, size, 3 * stack), np.uint8)
    act_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    agent = DDPG(
        obs_space, act_space, DDPGConfig(batch_size=batch, gamma=0.99), 25_000, torch.device("cpu"), 0
    )
    for _ in range(3):
        agent.update(rb.sample(batch, rng))
    sample = update = 0.0
    for _ in range(updates):
        t0 = time.perf_counter()
        b = rb.sample(batch, rng)
        t1 = time.perf_counter()
        agent.update(b)
        sample, update = sample + t1 - t0, update + time.perf_counter() - t1
    return {"sample_ms": 1000 * sample / updates, "update_ms": 1000 * update / updates}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--image-size", type=int, default=84)
    parser.add_argument("--frame-stack", type=int, default=3)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--updates", type=int, default=15)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = parser.parse_args()
    if a.child:
        print(json.dumps(_child(a.image_size, a.frame_stack, a.batch, a.updates)))
        return
    args = [f"--image-size={a.image_size}", f"--frame-stack={a.frame_stack}", f"--batch={a.batch}"]
    variants = {"THP_MEM_ALLOC_ENABLE unset": None, "THP_MEM_ALLOC_ENABLE=0": "0"}
    rows: dict[str, list[dict[str, float]]] = {name: [] for name in variants}
    for r in range(a.rounds):
        for name, thp in variants.items():
            env = dict(os.environ)
            env.pop("THP_MEM_ALLOC_ENABLE", None)
            if thp is not None:
                env["THP_MEM_ALLOC_ENABLE"] = thp
            cmd = [sys.executable, __file__, "--child", *args, f"--updates={a.updates}"]
            out = json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout)
            rows[name].append(out)
            print(
                f"round {r + 1}, {name}: sample {out['sample_ms']:.1f} ms, update {out['update_ms']:.1f} ms"
            )
    for name, outs in rows.items():
        s = statistics.median(o["sample_ms"] for o in outs)
        u = statistics.median(o["update_ms"] for o in outs)
        print(f"median, {name}: sample {s:.1f} ms, update {u:.1f} ms, together {s + u:.1f} ms")


if __name__ == "__main__":
    main()
