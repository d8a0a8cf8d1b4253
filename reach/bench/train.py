"""``reach bench train``: our DQN against Stable-Baselines3's DQN (``CnnPolicy``) on the
same pixel env, image size, batch size, train frequency, buffer size and step budget, in
one run, interleaved over ``--rounds`` (medians and every round's ratio: the machines are
noisy); plus each one's replay memory."""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from reach.agents.dqn import DQNConfig
from reach.agents.replay import ReplayBuffer
from reach.bench.common import machine, median_of_rounds
from reach.io import atomic_write_json
from reach.runs.config import TrainConfig
from reach.sim import get_task
from reach.training.loop import train


@dataclass(frozen=True)
class BenchTrainConfig:
    """DQN training speed and replay memory: reach against Stable-Baselines3."""

    task: str = "reach-3dof"
    """Task (pixels, discrete actions)."""
    image_size: int = 64
    """Observation size."""
    steps: int = 6000
    """Env steps each (including learning_starts)."""
    learning_starts: int = 1000
    """Random-action steps before updates start."""
    batch_size: int = 32
    """Batch size of both."""
    train_freq: int = 4
    """Env steps per update, both."""
    buffer_size: int = 100_000
    """Replay capacity of both (memory is reported for this capacity)."""
    seed: int = 0
    """Seed of both."""
    num_envs: int = 1
    """Our envs (more than one: worker processes render while the learner updates; the
    update ratio, train_freq env steps per update, stays the same)."""
    rounds: int = 1
    """Interleaved rounds (ours, then SB3, in each); medians are reported."""
    json_out: Path | None = None
    """Also write the figures to this JSON file."""


def bench_dqn_config(cfg: BenchTrainConfig) -> DQNConfig:
    """Our DQN as this benchmark measures it (also timed by ``scripts/learner_overlap.py``)."""
    return DQNConfig(
        batch_size=cfg.batch_size,
        train_freq=cfg.train_freq,
        buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts,
        n_step=1,
        munchausen_alpha=0.0,  # double DQN targets (SB3 has no Munchausen)
        encoder="conv",  # the flattened conv encoder (like SB3's NatureCNN)
        ema_tau=0.0,  # no averaged greedy weights (SB3 keeps none)
    )


def _ours(cfg: BenchTrainConfig) -> dict[str, float]:
    dqn = bench_dqn_config(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        out = train(
            TrainConfig(
                out=Path(tmp) / "run",
                task=cfg.task,
                steps=cfg.steps,
                seed=cfg.seed,
                image_size=cfg.image_size,
                num_envs=cfg.num_envs,
                eval_every=10 * cfg.steps,
                eval_episodes=1,
                checkpoint_every=10 * cfg.steps,
                sample_frames=0,
                progress=False,
                dqn=dqn,
            )
        )
    return {"steps_per_s": out["train_steps_per_s"], "replay_bytes": float(out["replay_bytes"])}


def _sb3(cfg: BenchTrainConfig) -> dict[str, float]:
    import gymnasium as gym
    from stable_baselines3 import DQN as SB3DQN

    env = gym.make(get_task(cfg.task).gym_id, obs_mode="pixels", image_size=cfg.image_size)
    model = SB3DQN(
        "CnnPolicy",
        env,
        buffer_size=cfg.buffer_size,
        batch_size=cfg.batch_size,
        train_freq=cfg.train_freq,
        learning_starts=cfg.learning_starts,
        gradient_steps=1,
        seed=cfg.seed,
        verbose=0,
        device="cpu",
    )
    start = time.perf_counter()
    model.learn(total_timesteps=cfg.steps)
    elapsed = time.perf_counter() - start
    rb = model.replay_buffer
    arrays = [rb.observations, rb.next_observations, rb.actions, rb.rewards, rb.dones, rb.timeouts]
    replay_bytes = sum(a.nbytes for a in arrays if a is not None)
    env.close()
    return {"steps_per_s": cfg.steps / elapsed, "replay_bytes": float(replay_bytes)}


def run(cfg: BenchTrainConfig) -> dict[str, object]:
    """Measure both and print the ratios."""
    if cfg.steps <= cfg.learning_starts or cfg.batch_size > cfg.buffer_size:
        raise ValueError("steps must exceed learning_starts, and batch_size must not exceed buffer_size")
    if cfg.rounds < 1:
        raise ValueError(f"rounds: must be at least 1, got {cfg.rounds}")
    try:
        import stable_baselines3  # noqa: F401
    except ImportError as exc:
        raise ValueError(f"Stable-Baselines3 is not installed ({exc}); pip install 'reach[dev]'") from exc
    rounds: dict[str, list[float]] = {"reach": [], "sb3": []}
    for r in range(cfg.rounds):
        ours, sb3 = _ours(cfg), _sb3(cfg)
        rounds["reach"].append(ours["steps_per_s"])
        rounds["sb3"].append(sb3["steps_per_s"])
        if cfg.rounds > 1:
            speeds = f"reach {ours['steps_per_s']:.1f}, sb3 {sb3['steps_per_s']:.1f}"
            print(f"  round {r + 1}: {speeds} env steps/s", flush=True)
    med = median_of_rounds(rounds)
    ratios = [a / b for a, b in zip(rounds["reach"], rounds["sb3"], strict=True)]
    # Our replay preallocates all of it; report both at the configured capacity.
    probe = ReplayBuffer(cfg.buffer_size, (cfg.image_size, cfg.image_size, 3), "uint8", (), "uint8")
    ours = {"steps_per_s": med["reach"], "replay_bytes": float(probe.nbytes)}
    sb3 = {"steps_per_s": med["sb3"], "replay_bytes": sb3["replay_bytes"]}
    result = {
        "benchmark": "train",
        "config": asdict(cfg),
        "machine": machine(),
        "reach": ours,
        "sb3": sb3,
        "rounds_steps_per_s": rounds,
        "speed_ratio": statistics.median(ratios),
        "speed_ratio_rounds": ratios,
        "memory_ratio": ours["replay_bytes"] / sb3["replay_bytes"],
    }
    m = result["machine"]
    print(f"\nreach bench train | {m['cores']} cores, {m['cpu']}, {m['date']}")
    print(
        f"  DQN on {cfg.task} {cfg.image_size}x{cfg.image_size}, batch {cfg.batch_size}, "
        f"train_freq {cfg.train_freq}, buffer {cfg.buffer_size}, {cfg.steps} steps; "
        f"ours with {cfg.num_envs} env(s)"
    )
    for name in ("reach", "sb3"):
        r = result[name]
        print(
            f"  {name:<6} {r['steps_per_s']:8.1f} env steps/s   replay {r['replay_bytes'] / 2**20:8.1f} MiB"
        )
    print(
        f"  speed reach / SB3: {result['speed_ratio']:.2f}x (median of rounds: "
        + ", ".join(f"{x:.2f}" for x in ratios)
        + f")   replay memory reach / SB3: {result['memory_ratio']:.2f}x"
    )
    if cfg.json_out is not None:
        atomic_write_json(cfg.json_out, json.loads(json.dumps(result, default=str)))
    return result
