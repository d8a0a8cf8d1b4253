"""``reach bench env``: pixel env steps per second against gymnasium and dm_control.

Each subject runs a fixed, seeded random action sequence, resetting at episode ends; a
step counts the physics step and the render of the observation. Subjects are interleaved
over several rounds and the median is reported, so machine noise hits all of them alike.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from reach.bench.common import machine, median_of_rounds, rate
from reach.io import atomic_write_json
from reach.progress import progress_bar
from reach.sim import get_task, make_env
from reach.sim.model import build_model
from reach.sim.physics import ArmPhysics
from reach.sim.render import MujocoRenderer, Renderer, RenderSettings
from reach.sim.vector import make_vector_env
from reach.vision.synthetic import SyntheticRenderer


@dataclass(frozen=True)
class BenchEnvConfig:
    """Pixel env speed of a reach task against gymnasium Reacher-v5 and dm_control reacher."""

    task: str = "reach-3dof"
    """Task whose pixel env is measured."""
    sizes: tuple[int, ...] = (64, 84)
    """Square image sizes to measure."""
    steps: int = 2000
    """Env steps per measurement of the reach env and the vector env."""
    peer_steps: int = 300
    """Env steps per measurement of the (slower) peers."""
    rounds: int = 3
    """Interleaved rounds; the median of each subject is reported."""
    workers: int = 2
    """Async vector env worker processes compared with one env."""
    envs_per_worker: tuple[int, ...] = (1, 4, 16)
    """Envs per worker for the async vector env (each measured)."""
    render_steps: int = 3000
    """Renders per measurement of the synthetic renderer against the MuJoCo render."""
    seed: int = 0
    """Seed of the action sequences and env resets."""
    json_out: Path | None = None
    """Also write the figures to this JSON file."""

    def validate(self) -> None:
        """Refuse sizes, counts and rounds below 1."""
        if not self.sizes or min(self.sizes) < 1:
            raise ValueError(f"sizes: positive image sizes needed, got {self.sizes}")
        for name in ("steps", "peer_steps", "rounds", "workers", "render_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be at least 1, got {getattr(self, name)}")
        if not self.envs_per_worker or min(self.envs_per_worker) < 1:
            raise ValueError(f"envs_per_worker: positive counts needed, got {self.envs_per_worker}")


def _ours(cfg: BenchEnvConfig, size: int) -> float:
    env = make_env(cfg.task, obs_mode="pixels", image_size=size)
    rng = np.random.default_rng(cfg.seed)
    env.reset(seed=cfg.seed)
    env.action_space.seed(cfg.seed)
    actions = [env.action_space.sample() for _ in range(cfg.steps)]
    for a in actions[:20]:  # warm-up: GL context creation, first draws
        env.step(a)

    def run() -> int:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset(seed=int(rng.integers(2**31)))
        return len(actions)

    try:
        return rate(run)
    finally:
        env.close()


def _vector_rate(envs: gym.vector.VectorEnv, cfg: BenchEnvConfig) -> float:
    envs.reset(seed=cfg.seed)
    envs.action_space.seed(cfg.seed)
    # At least 200 lockstep steps: with 16 envs a worker, steps // num_envs would be a few
    # dozen, too few to leave the first-render shader compilation of each GL context behind.
    batches = [envs.action_space.sample() for _ in range(max(200, cfg.steps // envs.num_envs))]
    for a in batches[:20]:
        envs.step(a)

    def run() -> int:
        for a in batches:  # autoreset: the vector env resets finished episodes itself
            envs.step(a)
        return len(batches) * envs.num_envs

    try:
        return rate(run)
    finally:
        envs.close()


def _ours_vector(per_worker: int) -> Callable[[BenchEnvConfig, int], float]:
    def measure(cfg: BenchEnvConfig, size: int) -> float:
        envs = make_vector_env(
            cfg.task,
            cfg.workers * per_worker,
            "async",
            num_workers=cfg.workers,
            obs_mode="pixels",
            image_size=size,
        )
        return _vector_rate(envs, cfg)

    return measure


def _gym_vector(cfg: BenchEnvConfig, size: int) -> float:
    gym_id = get_task(cfg.task).gym_id
    envs = gym.make_vec(
        gym_id, num_envs=cfg.workers, vectorization_mode="async", obs_mode="pixels", image_size=size
    )
    return _vector_rate(envs, cfg)


def _gym_reacher(cfg: BenchEnvConfig, size: int) -> float:
    import gymnasium as gym

    env = gym.make("Reacher-v5", render_mode="rgb_array", width=size, height=size)
    env.reset(seed=cfg.seed)
    env.action_space.seed(cfg.seed)
    actions = [env.action_space.sample() for _ in range(cfg.peer_steps)]
    for a in actions[:10]:
        env.step(a)
        env.render()

    def run() -> int:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            env.render()
            if terminated or truncated:
                env.reset()
        return len(actions)

    try:
        return rate(run)
    finally:
        env.close()


def _dmc_reacher(cfg: BenchEnvConfig, size: int) -> float:
    from dm_control import suite

    env = suite.load("reacher", "easy", task_kwargs={"random": cfg.seed})
    env.reset()
    spec = env.action_spec()
    rng = np.random.default_rng(cfg.seed)
    actions = rng.uniform(spec.minimum, spec.maximum, size=(cfg.peer_steps, *spec.shape))
    for a in actions[:10]:
        env.step(a)
        env.physics.render(size, size, camera_id=0)

    def run() -> int:
        for a in actions:
            if env.step(a).last():
                env.reset()
            env.physics.render(size, size, camera_id=0)
        return len(actions)

    return rate(run)


def _render_rate(cfg: BenchEnvConfig, size: int, synthetic: bool) -> float:
    """Renders per second of one renderer on random poses (pose updates not timed)."""
    spec = get_task(cfg.task)
    physics = ArmPhysics(build_model(spec.config, size, size))
    if synthetic:
        renderer: Renderer = SyntheticRenderer(physics, size, size)
    else:
        renderer = MujocoRenderer(physics.model, physics.data, RenderSettings(size, size))
    rng = np.random.default_rng(cfg.seed)
    lows, highs = np.array(spec.config.joint_limits).T
    poses = rng.uniform(lows, highs, size=(cfg.render_steps, len(lows)))
    renderer.render()
    elapsed = 0.0
    for q in poses:
        physics.set_joint_angles(q)
        start = time.perf_counter()
        renderer.render()
        elapsed += time.perf_counter() - start
    renderer.close()
    return len(poses) / elapsed


def _mujoco_render(cfg: BenchEnvConfig, size: int) -> float:
    return _render_rate(cfg, size, synthetic=False)


def _synthetic_render(cfg: BenchEnvConfig, size: int) -> float:
    return _render_rate(cfg, size, synthetic=True)


def _peer_available(name: str) -> str | None:
    """``None`` when the peer can run, else why not."""
    try:
        if name == "gymnasium Reacher-v5":
            import gymnasium.envs.mujoco.reacher_v5  # noqa: F401  (needs imageio)
        else:
            import dm_control.suite  # noqa: F401
    except ImportError as exc:
        return f"not installed ({exc}); pip install 'reach[dev]'"
    return None


def run(cfg: BenchEnvConfig) -> dict[str, object]:
    """Measure every subject at every size and print the figures with their ratios."""
    cfg.validate()
    subjects: dict[str, Callable[[BenchEnvConfig, int], float]] = {
        "reach": _ours,
        "gymnasium Reacher-v5": _gym_reacher,
        "dm_control reacher": _dmc_reacher,
        f"reach in gymnasium AsyncVectorEnv, {cfg.workers} workers": _gym_vector,
    }
    for k in cfg.envs_per_worker:
        subjects[f"reach async, {cfg.workers} workers x {k} envs"] = _ours_vector(k)
    subjects["render only: MuJoCo, sim scene"] = _mujoco_render
    subjects["render only: synthetic, same scene"] = _synthetic_render
    peers = ("gymnasium Reacher-v5", "dm_control reacher")
    skipped = {name: why for name in peers if (why := _peer_available(name))}
    plan = [
        (size, name)
        for _ in range(cfg.rounds)
        for size in cfg.sizes
        for name in subjects
        if name not in skipped
    ]
    samples: dict[tuple[int, str], list[float]] = {}
    for size, name in progress_bar(plan, desc="bench env", unit="run"):
        samples.setdefault((size, name), []).append(subjects[name](cfg, size))
    per_size = {
        str(size): _size_block({n: v for (s, n), v in samples.items() if s == size}) for size in cfg.sizes
    }
    result = {
        "benchmark": "env",
        "config": asdict(cfg),
        "machine": machine(),
        "sizes": per_size,
        "skipped": skipped,
    }
    _print(result)
    if cfg.json_out is not None:
        atomic_write_json(cfg.json_out, json.loads(json.dumps(result, default=str)))
    return result


def _size_block(rounds: dict[str, list[float]]) -> dict[str, object]:
    """One image size's figures: each subject's median over rounds, the ratios (vector envs
    over one env, ours over each peer, synthetic over MuJoCo rendering) and the rounds."""
    med = median_of_rounds(rounds)
    ratios = {
        "synthetic / MuJoCo render": med["render only: synthetic, same scene"]
        / med["render only: MuJoCo, sim scene"]
    }
    ratio_rounds: dict[str, list[float]] = {}
    for name, value in med.items():
        if name == "reach" or name.startswith("render only"):
            continue
        if name.startswith("reach "):  # vector envs of our env: speed-up over one env
            ratios[f"{name} / one env"] = value / med["reach"]
            # Each round against the one env of the same round: the spread the medians
            # hide on a noisy machine.
            ratio_rounds[f"{name} / one env"] = [
                v / one for v, one in zip(rounds[name], rounds["reach"], strict=True)
            ]
        else:  # peers: how many times faster ours is
            ratios[f"reach / {name}"] = med["reach"] / value
    return {"steps_per_s": med, "ratios": ratios, "rounds_steps_per_s": rounds, "ratio_rounds": ratio_rounds}


def _print(result: dict[str, object]) -> None:
    m = result["machine"]
    where = f"{m['cores']} cores, {m['cpu']}, MUJOCO_GL={m['mujoco_gl']}, {m['date']}"
    print(f"\nreach bench env | {where}")
    for size, block in result["sizes"].items():
        print(f"\n{size}x{size} pixels (median of rounds; env steps/s incl. render, or renders/s)")
        for name, value in block["steps_per_s"].items():
            print(f"  {name:<52} {value:9.1f}")
        for name, value in block["ratios"].items():
            rounds = block["ratio_rounds"].get(name, [])
            spread = f"   (rounds: {', '.join(f'{x:.2f}' for x in rounds)})" if len(rounds) > 1 else ""
            print(f"  {name:<62} {value:6.2f}x{spread}")
    for name, why in result["skipped"].items():
        print(f"  skipped {name}: {why}")
