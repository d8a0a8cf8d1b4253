"""How much a learner in its own process could gain on this machine (BENCHMARKS.md).

    python scripts/learner_overlap.py [--rounds 2] [--steps 5000] [--train-freq 4]

The DQN of ``reach bench train`` (conv encoder, double DQN, batch 32, 64x64 ``reach-3dof``
pixels) does ``--steps`` env steps with acting and one update every ``--train-freq`` of
them, timed three ways in each round, each in a fresh process:

- ``together, 2 threads``: acting, env steps and updates interleaved in one process with
  2 torch threads (what ``reach train`` does);
- ``together, 1 thread``: the same with 1 torch thread;
- ``apart``: the env-and-act loop and the updates in two 1-thread processes started side
  by side (the two halves a learner process would split; no synchronisation, no weight
  copies, so this is the best such a design could do).

The replay memory is filled by 300 warm-up steps; batches are sampled from it. Only the
wall-clock times are compared; no learning is measured.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time


def _child(part: str, steps: int, train_freq: int) -> float:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import numpy as np
    import torch

    from reach.agents.dqn import DQN
    from reach.agents.replay import ReplayBuffer
    from reach.agents.runtime import set_threads
    from reach.bench.train import BenchTrainConfig, bench_dqn_config
    from reach.sim import make_env

    set_threads()  # the cores, capped by OMP_NUM_THREADS (set by the parent), as reach train does
    bench = BenchTrainConfig(train_freq=train_freq)
    cfg = bench_dqn_config(bench)
    env = make_env(bench.task, obs_mode="pixels", image_size=bench.image_size)
    agent = DQN(env.observation_space, env.action_space, cfg, steps, torch.device("cpu"), seed=0)
    agent.step = steps  # past the exploration schedule: nearly every action is a network pass
    obs_shape = env.observation_space.shape
    replay = ReplayBuffer(10_000, obs_shape, "uint8", (), np.uint8)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)

    def act_and_step(n: int) -> None:
        nonlocal obs
        for _ in range(n):
            action = agent.act(obs[None])[0]
            next_obs, reward, terminated, truncated, _ = env.step(action)
            replay.add(
                obs[None], np.array([action]), np.array([reward]), next_obs[None],
                np.array([terminated]), np.array([truncated]), np.array([True]),
            )  # fmt: skip
            obs = env.reset()[0] if terminated or truncated else next_obs

    def updates(n: int) -> None:
        for _ in range(n):
            agent.update(replay.sample(cfg.batch_size, rng))

    act_and_step(300)
    updates(20)
    start = time.perf_counter()
    if part == "together":
        for _ in range(steps // train_freq):
            act_and_step(train_freq)
            updates(1)
    elif part == "env":
        act_and_step(steps)
    else:
        updates(steps // train_freq)
    return time.perf_counter() - start


def _spawn(part: str, threads: int, args: argparse.Namespace) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    cmd = [
        sys.executable,
        __file__,
        "--child",
        part,
        "--steps",
        str(args.steps),
        "--train-freq",
        str(args.train_freq),
    ]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)


def _seconds(proc: subprocess.Popen) -> float:
    out, _ = proc.communicate()
    if proc.returncode:
        raise SystemExit(f"child failed with exit code {proc.returncode}")
    return float(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--train-freq", type=int, default=4)
    parser.add_argument("--child", choices=["together", "env", "updates"], help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(f"{_child(args.child, args.steps, args.train_freq):.3f}")
        return
    if min(args.rounds, args.steps, args.train_freq) < 1:
        parser.error("--rounds, --steps and --train-freq must be at least 1")
    times: dict[str, list[float]] = {"together, 2 threads": [], "together, 1 thread": [], "apart": []}
    for r in range(args.rounds):
        times["together, 2 threads"].append(_seconds(_spawn("together", 2, args)))
        times["together, 1 thread"].append(_seconds(_spawn("together", 1, args)))
        env_proc, upd_proc = _spawn("env", 1, args), _spawn("updates", 1, args)
        env_s, upd_s = _seconds(env_proc), _seconds(upd_proc)
        times["apart"].append(max(env_s, upd_s))
        print(
            f"round {r + 1}: together 2 threads {times['together, 2 threads'][-1]:.2f} s, "
            f"1 thread {times['together, 1 thread'][-1]:.2f} s; apart: env and acting {env_s:.2f} s, "
            f"updates {upd_s:.2f} s",
            flush=True,
        )
    med = {k: statistics.median(v) for k, v in times.items()}
    print(
        f"medians: together (2 threads) {med['together, 2 threads']:.2f} s, apart {med['apart']:.2f} s: "
        f"a learner process could be at most {med['together, 2 threads'] / med['apart']:.2f}x faster here"
    )


if __name__ == "__main__":
    main()
