"""``reach train``: the training loop of the deep agents, with evaluation, checkpoints,
resume, metrics.jsonl and a rerun recording.

Run directory (DESIGN.md)::

    RUN_DIR/config.json        resolved configuration, every field
    RUN_DIR/metrics.jsonl      one JSON object per line, always with "step"
    RUN_DIR/checkpoints/       latest.pt and step_N.pt, written atomically
    RUN_DIR/samples/           observation frames logged during training (PNG)
    RUN_DIR/train.rrd          rerun recording of the scalars and sample frames, rebuilt
                               from metrics.jsonl and samples/ at each checkpoint

Resume (``--resume``) restores the step count, networks, optimisers, exploration schedule
and RNG state from ``checkpoints/latest.pt`` and drops metrics lines past it, so no step is
logged twice. By default the replay memory is not checkpointed (a 100k-frame buffer of
64x64 images is 1.2 GB); after a resume it refills for ``learning_starts`` steps before
updates continue, and the envs start new episodes. With ``--exact-resume`` the replay
memory, every env's episode state (MuJoCo state, generators, step count, appearance) and
the loop's counters are checkpointed too (``checkpoints/exact_N.npz``, plain arrays loaded
without pickle), and a resumed run is step for step the run that was not interrupted.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from reach.agents.ddpg import DDPG, DDPGConfig
from reach.agents.dqn import AUX_NEEDS_IMAGES, DQN, DQNConfig, aux_dim, localization_errors
from reach.agents.encoders import pick_device, set_threads, usable_cores
from reach.agents.replay import ReplayBuffer
from reach.checkpoint import CheckpointError, check_compatible, load_checkpoint, save_checkpoint
from reach.io import atomic_write_json, atomic_write_npz, atomic_write_text
from reach.sim import get_task, make_env
from reach.sim.replay import play_episodes, render_in_workers
from reach.sim.task import ARM_REWARD_TERMS, ArmTaskConfig
from reach.sim.vector import get_env_states, make_vector_env, set_env_states
from reach.vision.domains import check_domain

AGENT_KEYS = (
    "task",
    "agent",
    "domain",
    "obs_mode",
    "image_size",
    "frame_stack",
    "action_repeat",
    "reward",
    *ARM_REWARD_TERMS,
    "seed",
    "steps",
)
AGENT_CONFIGS: dict[str, type[DQNConfig] | type[DDPGConfig]] = {"dqn": DQNConfig, "ddpg": DDPGConfig}
"""The agents by name, with their hyperparameter classes (``TrainConfig.dqn`` / ``.ddpg``)."""
LEGACY_RUN_VALUES: dict[str, Any] = {"frame_stack": 1, "action_repeat": None}
"""What a top-level field of config.json meant in runs saved before it existed (before
session 23 of 2026-12-17: one frame; before session 24: the task's preset action repeat)."""
EVAL_SEED_BASE = 1_000_000
"""Evaluation episodes use seeds from here on: held out from training resets."""


@dataclass(frozen=True)
class TrainConfig:
    """Train a DQN (discrete actions) or DDPG (continuous) agent on a task and domain."""

    out: Path
    """Run directory (created; an existing run needs --resume)."""
    task: str = "reach-3dof"
    """Registered task."""
    agent: Literal["dqn", "ddpg"] = "dqn"
    """dqn (discrete action set) or ddpg (continuous actions)."""
    domain: str = "sim"
    """Training domain (name, appearance file or readings:WORLD)."""
    steps: int = 100_000
    """Env steps in total (summed over parallel envs)."""
    time_limit: float = 0.0
    """Wall-clock seconds this invocation may train (0: no limit), counted from the start of
    ``reach train``: once they have passed, the run stops after the step under way with a
    final evaluation and checkpoint, as it does at --steps (those two come after the limit).
    The schedules still span --steps, so ``--resume`` can finish the run; a resumed run gets
    its own limit. How the 20-minute figures of BENCHMARKS.md are meant to be run."""
    seed: int = 0
    """Seed of networks, exploration and env resets."""
    obs_mode: Literal["pixels", "state"] = "pixels"
    """pixels or state observations."""
    image_size: int = 64
    """Observation size for pixels."""
    frame_stack: int = 1
    """Pixels: the agent sees its last N frames side by side on the channel axis (padded at
    an episode's start with its first frame), as DrQ does with 3 for the torque-driven
    dm_control reacher, whose velocities one image does not show. The replay memory still
    keeps one frame per step and stacks at sample time. 1: one frame (the arm tasks are
    position-controlled, so one frame shows their whole state)."""
    action_repeat: int | None = None
    """dm_control tasks: physics control steps per env step (default: the task's preset, 2,
    as DrQ-v2). An episode keeps the suite's 1,000 control steps, so its return compares with
    published scores at any repeat; DrQ's PlaNet-benchmark figures for the reacher use 4.
    ``--steps`` still counts env steps (agent decisions): 100,000 control steps are 25,000
    env steps at 4."""
    reward: Literal["dense", "progress", "sparse", "dmc"] | None = None
    """Reward kind (default: the task's preset; see reach.sim.task)."""
    step_cost: float | None = None
    """Arm tasks: reward subtracted on every step; default: the task's preset (0)."""
    idle_penalty: float | None = None
    """Arm tasks: reward subtracted on a step that moves no joint (a hold, or a push against a
    joint limit); default: the task's preset (0)."""
    num_envs: int = 1
    """Parallel envs; more than one runs them in worker processes so rendering overlaps learning."""
    pretrain_workers: int = 0
    """Processes rendering the rooms of the supervised start (``--dqn.pretrain-episodes``);
    0: one per usable core (one in a sweep trial of one CPU). The frames are the same for
    any number."""
    eval_every: int = 10_000
    """Env steps between greedy evaluations on held-out seeds."""
    eval_episodes: int = 20
    """Episodes per evaluation."""
    checkpoint_every: int = 10_000
    """Env steps between checkpoints (latest.pt and step_N.pt)."""
    keep_checkpoints: int = 3
    """Periodic checkpoints kept (latest.pt is always kept)."""
    sample_frames: int = 8
    """Observation frames saved to samples/ (and train.rrd) over the run."""
    resume: bool = False
    """Continue the run in --out from checkpoints/latest.pt."""
    exact_resume: bool = False
    """Also checkpoint the replay memory, each env's episode state and the loop's counters
    (checkpoints/exact_N.npz), so that a resumed run continues exactly as the uninterrupted
    run would have: same metrics, weights and evaluations. Costs disk about the size of the
    replay memory at each checkpoint (only the newest is kept)."""
    device: str = "auto"
    """auto (CUDA when present), cpu or cuda."""
    progress: bool = True
    """Show a progress bar."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """DQN hyperparameters."""
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    """DDPG hyperparameters."""

    def validate(self) -> None:
        """Refuse bad values before anything is created, naming the field."""
        get_task(self.task)
        check_domain(self.domain)
        if self.agent not in AGENT_CONFIGS:
            raise ValueError(f"unknown agent {self.agent!r}; valid: {', '.join(sorted(AGENT_CONFIGS))}")
        for name in ("steps", "num_envs", "eval_every", "eval_episodes", "checkpoint_every", "image_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be at least 1, got {getattr(self, name)}")
        if not self.time_limit >= 0:
            raise ValueError(f"time_limit: seconds, 0 or more, got {self.time_limit}")
        if self.frame_stack < 1:
            raise ValueError(f"frame_stack: must be at least 1, got {self.frame_stack}")
        if self.frame_stack > 1:
            if self.obs_mode != "pixels":
                raise ValueError("frame_stack: stacks image frames; state observations have none")
            if self.agent == "dqn" and self.dqn.pretrain_episodes:
                raise ValueError("frame_stack: the supervised start (--dqn.pretrain-episodes) fits one frame")
        if self.keep_checkpoints < 0 or self.sample_frames < 0 or self.pretrain_workers < 0:
            raise ValueError("keep_checkpoints, sample_frames and pretrain_workers must be >= 0")
        arm = isinstance(get_task(self.task).config, ArmTaskConfig)
        for name in ARM_REWARD_TERMS:
            if getattr(self, name) is not None and not arm:
                raise ValueError(f"{name}: only for the arm tasks, not {self.task!r}")
        if self.action_repeat is not None and arm:  # its range is the task config's to check
            raise ValueError(
                f"action_repeat: only for the dm_control tasks; {self.task!r} moves its joints "
                "by a fixed step per action (its preset's joint_step and max_joint_change)"
            )
        pick_device(self.device)
        (self.dqn if self.agent == "dqn" else self.ddpg).validate()
        if self.agent_config.aux_weight > 0:
            # refused here, before the run directory is created (the agents refuse these too)
            if self.obs_mode != "pixels":
                raise ValueError(AUX_NEEDS_IMAGES.replace("dqn.", f"{self.agent}."))
            if self.agent == "dqn":
                aux_dim(self.dqn, task_joints(self.task))
        make_env(self.task, **_env_kwargs(self)).close()  # env arguments (e.g. reward) checked here

    @property
    def agent_config(self) -> DQNConfig | DDPGConfig:
        """The chosen agent's hyperparameters."""
        return self.dqn if self.agent == "dqn" else self.ddpg

    def render_workers(self) -> int:
        """Processes for the supervised start's rendering (``pretrain_workers``, 0: auto)."""
        return self.pretrain_workers or usable_cores()

    @property
    def action_mode(self) -> str:
        """discrete for DQN, continuous for DDPG."""
        return "discrete" if self.agent == "dqn" else "continuous"

    def to_json(self) -> dict[str, Any]:
        """Every field, JSON-able."""
        return json.loads(json.dumps(dataclasses.asdict(self), default=str))


def saved_run_config(config: dict[str, Any]) -> dict[str, Any]:
    """A run's ``config.json`` with the fields it predates filled as they then meant."""
    return {**LEGACY_RUN_VALUES, **config}


def env_kwargs_from(config: dict[str, Any], domain: str) -> dict[str, Any]:
    """Env arguments of a run's configuration (``config.json``), in ``domain``."""
    config = saved_run_config(config)
    kwargs: dict[str, Any] = {
        "obs_mode": config["obs_mode"],
        "action_mode": "discrete" if config["agent"] == "dqn" else "continuous",
        "domain": domain,
        "image_size": config["image_size"],
    }
    for name in ("reward", "action_repeat", *ARM_REWARD_TERMS):
        if config.get(name) is not None:
            kwargs[name] = config[name]
    if config["frame_stack"] > 1:
        kwargs["frame_stack"] = config["frame_stack"]
    return kwargs


def _env_kwargs(cfg: TrainConfig) -> dict[str, Any]:
    return env_kwargs_from(dataclasses.asdict(cfg), cfg.domain)


def replay_action_dtype(space: gym.spaces.Space) -> np.dtype:
    """One byte per discrete action when it fits (frames dominate, but it all adds up)."""
    if isinstance(space, gym.spaces.Discrete) and space.n <= 256:
        return np.dtype(np.uint8)
    return np.dtype(space.dtype)


def build_agent(
    agent_cfg: DQNConfig | DDPGConfig,
    task: str,
    obs_space: gym.spaces.Space,
    action_space: gym.spaces.Space,
    steps: int,
    device: torch.device,
    seed: int,
) -> DQN | DDPG:
    """The agent of ``agent_cfg`` for ``task``'s spaces (training and evaluation alike)."""
    if isinstance(agent_cfg, DDPGConfig):
        return DDPG(obs_space, action_space, agent_cfg, steps, device, seed)
    return DQN(obs_space, action_space, agent_cfg, steps, device, seed, task_joints(task))


def task_joints(task: str) -> int:
    """The arm's number of joints (0 for a task that is not one of the arm tasks)."""
    config = get_task(task).config
    return config.n_joints if isinstance(config, ArmTaskConfig) else 0


def make_agent(cfg: TrainConfig, obs_space: gym.spaces.Space, action_space: gym.spaces.Space) -> DQN | DDPG:
    """The configured agent for these spaces."""
    device = pick_device(cfg.device)
    return build_agent(cfg.agent_config, cfg.task, obs_space, action_space, cfg.steps, device, cfg.seed)


def evaluate(
    agent: DQN | DDPG, task: str, env_kwargs: dict[str, Any], episodes: int, seed_base: int
) -> dict[str, float]:
    """Greedy episodes on seeds ``seed_base + i``: success rate, return, final distance, steps."""
    env = make_env(task, **env_kwargs)
    successes, returns, distances, lengths = [], [], [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed_base + i)
        total, steps, done = 0.0, 0, False
        while not done:
            action = agent.act(obs[None], eval_mode=True)[0]
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            steps += 1
            done = terminated or truncated
        successes.append(bool(info["success"]))
        returns.append(total)
        distances.append(float(info["distance"]))
        lengths.append(steps)
    env.close()
    return {
        "success_rate": float(np.mean(successes)),
        "return_mean": float(np.mean(returns)),
        "final_distance_mean": float(np.mean(distances)),
        "steps_mean": float(np.mean(lengths)),
    }


class RunDir:
    """The files of one run directory."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.config = root / "config.json"
        self.metrics = root / "metrics.jsonl"
        self.checkpoints = root / "checkpoints"
        self.samples = root / "samples"
        self.recording = root / "train.rrd"

    @property
    def latest(self) -> Path:
        """The newest checkpoint."""
        return self.checkpoints / "latest.pt"

    @property
    def resumable(self) -> bool:
        """Whether ``--resume`` has something to continue: a checkpoint, or the config.json
        of a run killed before its first one (:func:`resume_state`)."""
        return self.latest.exists() or self.config.exists()

    def periodic(self) -> list[Path]:
        """The periodic checkpoints ``step_N.pt``, oldest step first."""
        return sorted(self.checkpoints.glob("step_*.pt"), key=lambda p: int(p.stem.split("_")[1]))

    def exact(self, step: int) -> Path:
        """The ``--exact-resume`` state saved with the checkpoint of ``step``."""
        return self.checkpoints / f"exact_{step}.npz"

    def log(self, record: dict[str, Any]) -> None:
        """Append one metrics line (flushed: a kill loses at most the line being written)."""
        with self.metrics.open("a", encoding="utf-8") as handle:
            handle.write(json.dumps(record) + "\n")
            handle.flush()

    def truncate_metrics(self, step: int) -> None:
        """Keep only whole lines with ``step <= step`` (drops what followed the checkpoint)."""
        if not self.metrics.exists():
            return
        kept = []
        for line in self.metrics.read_text(encoding="utf-8").splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill
            if record.get("step", -1) <= step:
                kept.append(line)
        atomic_write_text(self.metrics, "".join(f"{line}\n" for line in kept))

    def progress_history(self) -> tuple[list[bool], float | None]:
        """The last 100 training episodes' success and the last greedy success rate logged
        (None before any evaluation): what a resumed run's progress bar goes on from."""
        successes: deque[bool] = deque(maxlen=100)
        evaluated = None
        for record in self.read_metrics():
            if "train/success" in record:
                successes.append(bool(record["train/success"]))
            if "eval/success_rate" in record:
                evaluated = float(record["eval/success_rate"])
        return list(successes), evaluated

    def read_metrics(self) -> list[dict[str, Any]]:
        """Every metrics record."""
        if not self.metrics.exists():
            return []
        out = []
        for line in self.metrics.read_text(encoding="utf-8").splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return out


def write_recording(run: RunDir) -> None:
    """Rebuild train.rrd from metrics.jsonl and samples/: scalars on a ``step`` timeline.

    Each metric goes in as one column (``send_columns``): this runs at every checkpoint over
    the whole file, and on the 6,985 lines of a 20-minute pixel run one ``log`` call per
    value took 0.50-0.59 s per rebuild against 0.04-0.05 s for the columns.
    """
    import rerun as rr

    from reach.recording import recording

    series: dict[str, tuple[list[int], list[float]]] = {}
    for record in run.read_metrics():
        for key, value in record.items():
            if key != "step" and isinstance(value, (int, float)) and not isinstance(value, bool):
                steps, values = series.setdefault(key, ([], []))
                steps.append(int(record["step"]))
                values.append(float(value))
    with recording(run.recording, "reach-train") as rec:
        for key, (steps, values) in series.items():
            index = rr.TimeColumn("step", sequence=steps)
            rec.send_columns(key, indexes=[index], columns=rr.Scalars.columns(scalars=values))
        for png in sorted(run.samples.glob("step_*.png")):
            rec.set_time("step", sequence=int(png.stem.split("_")[1]))
            rec.log("samples/observation", rr.EncodedImage(contents=png.read_bytes(), media_type="image/png"))


def _save(
    run: RunDir,
    cfg: TrainConfig,
    agent: DQN | DDPG,
    step: int,
    episodes: int,
    keep: int,
    exact: dict[str, np.ndarray] | None = None,
) -> None:
    payload = {"config": cfg.to_json(), "agent_state": agent.state_dict(), "step": step, "episodes": episodes}
    if exact is not None:  # before latest.pt: a kill in between leaves the previous pair whole
        atomic_write_npz(run.exact(step), exact)
    save_checkpoint(payload, run.checkpoints / f"step_{step}.pt", run.latest)
    for old in run.checkpoints.glob("exact_*.npz"):
        if old != run.exact(step):
            old.unlink(missing_ok=True)
    periodic = run.periodic()
    for old in periodic[: max(0, len(periodic) - keep)]:
        old.unlink(missing_ok=True)
    write_recording(run)


def aux_labels(info: dict[str, Any], links: bool = False) -> np.ndarray:
    """Labels of the auxiliary localization loss from a vector env's ``info``: fingertip xy
    and target xy per env, ``(num_envs, 4)`` float32; with ``links``, then the cosine and
    sine of each link's absolute angle (the cumulative joint angles), ``(num_envs, 4 + 2n)``."""
    try:
        parts = [np.asarray(info[key], dtype=np.float32)[:, :2] for key in ("fingertip", "target")]
        if links:
            absolute = np.cumsum(np.asarray(info["joint_angles"], dtype=np.float64), axis=1)
            pairs = np.stack([np.cos(absolute), np.sin(absolute)], axis=2)
            parts.append(pairs.reshape(len(absolute), -1).astype(np.float32))
    except KeyError as exc:
        raise ValueError(
            f"aux_weight: the env's info has no {exc.args[0]!r}; the auxiliary localization "
            "loss needs the arm tasks' fingertip and target positions (and joint angles)"
        ) from None
    return np.concatenate(parts, axis=1)


PRETRAIN_SEED_LOW = 2**31
"""Pretraining episodes draw their reset seeds from ``[2**31, 2**32)``: apart from the
evaluation seeds (:data:`EVAL_SEED_BASE` on) and the training resets (``seed * 1_000_003 +
step``)."""


def pretrain_data(
    task: str,
    env_kwargs: dict[str, Any],
    episodes: int,
    frames: int,
    seed: int,
    links: bool,
    progress: bool,
    workers: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames and auxiliary labels of ``episodes`` episodes of uniform random actions, each
    at most ``frames`` frames long, from seeds drawn with ``seed``: ``(images, labels,
    episode index per frame)``. The episodes are played without images first, then rendered
    in ``workers`` processes; the frames are the same for any number of them."""
    rng = np.random.default_rng([seed, 0x5052])
    seeds = rng.integers(PRETRAIN_SEED_LOW, 2**32, size=episodes)
    plan, infos = play_episodes(task, env_kwargs, seeds, frames, lambda n: int(rng.integers(n)))
    labels = [
        aux_labels({k: np.asarray(v)[None] for k, v in info.items()}, links)[0] for ep in infos for info in ep
    ]
    owner = np.repeat(np.arange(episodes), [len(a) for _, a in plan])
    size = int(env_kwargs["image_size"])
    images = np.empty((len(owner), size, size, 3), dtype=np.uint8)
    workers = workers if episodes >= PRETRAIN_PROCESSES_FROM else 1
    with tqdm(total=episodes, desc="pretrain: render", unit="ep", disable=not progress) as bar:
        render_in_workers(task, env_kwargs, plan, workers, images, bar.update)
    return images, np.array(labels, dtype=np.float32), owner


PRETRAIN_PROCESSES_FROM = 200
"""Fewer supervised-start episodes than this render in the training process: starting
worker processes (each imports MuJoCo and opens its own GL context) would cost more."""


def pretrain(cfg: TrainConfig, agent: DQN, env_kwargs: dict[str, Any], run: RunDir) -> dict[str, float]:
    """The supervised start of ``dqn.pretrain_episodes``: render, fit, score the held-out
    tenth of the episodes, log ``pretrain/*`` at step 0."""
    dcfg = cfg.dqn
    start = time.perf_counter()
    images, labels, owner = pretrain_data(
        cfg.task,
        env_kwargs,
        dcfg.pretrain_episodes,
        dcfg.pretrain_frames,
        cfg.seed,
        dcfg.aux_links,
        cfg.progress,
        cfg.render_workers(),
    )
    held = owner >= dcfg.pretrain_episodes - dcfg.pretrain_episodes // 10
    scored = bool(held.any() and (~held).any())  # under 10 episodes: all fitted, none scored
    fit = ~held if scored else np.ones(len(owner), dtype=bool)
    rendered = time.perf_counter() - start
    bar = tqdm(total=dcfg.pretrain_updates, desc="pretrain: fit", unit="batch", disable=not cfg.progress)

    def tick(i: int, mse: float) -> None:
        bar.update(1)
        if i % 100 == 0:
            bar.set_postfix(mse=f"{mse:.4f}")

    try:
        result = agent.pretrain(images[fit], labels[fit], dcfg.pretrain_updates, tick)
    finally:
        bar.close()
    record = {
        "pretrain/episodes": dcfg.pretrain_episodes,
        "pretrain/frames": int(fit.sum()),
        "pretrain/mse": result["mse"],
        "pretrain/render_s": rendered,
        "pretrain/seconds": time.perf_counter() - start,
    }
    if scored:
        predicted = agent.localize(images[held])
        err = localization_errors(predicted, labels[held]).mean(axis=0)
        record.update(
            {
                "pretrain/heldout_frames": int(held.sum()),
                "pretrain/heldout_fingertip_m": float(err[0]),
                "pretrain/heldout_target_m": float(err[1]),
            }
        )
    run.log({"step": 0, **record})
    shown = ", ".join(f"{k.split('/')[1]} {v:.4g}" for k, v in record.items())
    print(f"pretrain: {shown}", flush=True)
    return record


def _exact_state(
    replay: ReplayBuffer, envs: gym.vector.VectorEnv, obs: np.ndarray, loop: dict[str, Any]
) -> dict[str, np.ndarray]:
    """What ``--exact-resume`` adds to a checkpoint, as plain arrays (JSON for the rest)."""
    loop = {**loop, "envs": get_env_states(envs)}
    return {
        **replay.state_arrays(),
        "loop/obs": obs,
        "loop/torch_rng": torch.get_rng_state().numpy(),
        "loop/json": np.array(json.dumps(loop)),
    }


def _load_exact(run: RunDir, step: int) -> dict[str, Any] | None:
    path = run.exact(step)
    if not path.is_file():
        print(f"no exact state for step {step} ({path.name}): resuming with an empty replay memory")
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        arrays["loop"] = json.loads(str(arrays.pop("loop/json")))
    except (OSError, ValueError, KeyError) as exc:
        raise CheckpointError(f"exact state {path} is corrupt: {exc}") from exc
    return arrays


def trained_to(run: Path, steps: int) -> bool:
    """Whether the run in ``run`` has a checkpoint at ``steps`` or later."""
    latest = RunDir(run).latest
    return latest.is_file() and int(load_checkpoint(latest)["step"]) >= steps


LEGACY_AGENT_VALUES: dict[str, dict[str, Any]] = {
    "dqn": {
        "munchausen_alpha": 0.0,
        "encoder": "conv",
        "feature_dim": 0,
        "aux_weight": 0.0,
        "aux_links": False,
        "pretrain_episodes": 0,
        "freeze_encoder": False,
        "lr_end_factor": 1.0,
        "ema_tau": 0.0,
        "input_norm": False,
    },
    "ddpg": {"ema_tau": 0.0, "encoder": "conv", "aux_weight": 0.0},
}
"""What a field meant in runs saved before it existed (DQN runs before 2026-12-15: no
Munchausen; before session 7 of 2026-12-15: the flattened conv encoder, no trunk; before
session 9: no auxiliary loss; before session 10: a constant learning rate; before session
12: no averaged weights; before session 16 of 2026-12-16: no pretraining, a trained
encoder; before session 20 of 2026-12-17: images not standardized; DDPG runs before
session 13: no averaged weights; before session 26: the conv encoder, the only one then;
before session 29: no auxiliary loss)."""


def saved_agent_values(saved: dict[str, Any], agent: str) -> dict[str, Any]:
    """A run's agent hyperparameters as it trained with them: its ``config.json`` section,
    with the fields it predates filled in from :data:`LEGACY_AGENT_VALUES` (not from today's
    defaults, which would build another network than the one in its checkpoints)."""
    return {**LEGACY_AGENT_VALUES.get(agent, {}), **saved.get(agent, {})}


def check_agent_hyperparameters(saved: dict[str, Any], current: dict[str, Any], path: Path) -> None:
    """Refuse to resume with other agent hyperparameters than the checkpoint's.

    Flags left out on the command line take today's defaults, which may differ from those
    the run was started with; continuing silently with them would change the learner.
    """
    agent = current["agent"]
    before = saved_agent_values(saved, agent)
    diffs = [
        f"--{agent}.{k.replace('_', '-')} was {before[k]!r}, now {v!r}"
        for k, v in current[agent].items()
        if k in before and before[k] != v
    ]
    if diffs:
        raise CheckpointError(
            f"checkpoint {path} was trained with other {agent} hyperparameters ({'; '.join(diffs)}); "
            "pass the run's own values to resume it"
        )


def resume_state(cfg: TrainConfig) -> dict[str, Any] | None:
    """The checkpoint ``cfg.out`` resumes from (``None``: killed before its first one, so it
    starts again with the configuration it had), refused unless it was trained with
    ``cfg``'s settings. Reads only: nothing is written."""
    run = RunDir(cfg.out)
    if run.latest.exists():
        source, state = run.latest, load_checkpoint(run.latest)
        saved = state["config"]
    elif run.config.exists():
        # Killed before its first checkpoint (during the supervised start, say): nothing
        # to continue from, so the run starts again, with the configuration it had.
        source, state = run.config, None
        saved = json.loads(run.config.read_text(encoding="utf-8"))
    else:
        raise CheckpointError(f"nothing to resume: {run.latest} does not exist")
    current = cfg.to_json()
    saved = saved_run_config(saved)
    check_compatible(saved, current, AGENT_KEYS, source)
    check_agent_hyperparameters(saved, current, source)
    return state


def prepare_run(cfg: TrainConfig) -> tuple[RunDir, dict[str, Any] | None]:
    """Create or reopen the run directory; refuse to overwrite a run without --resume."""
    run = RunDir(cfg.out)
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    if cfg.resume:
        state = resume_state(cfg)
        if state is None:
            print(f"reach train: {cfg.out} has no checkpoint yet; starting it again from step 0")
            run.truncate_metrics(-1)
        return run, state
    if run.config.exists() or run.metrics.exists() or run.checkpoints.exists():
        raise FileExistsError(
            f"out: {cfg.out} already holds a run; pass --resume to continue it or choose another --out"
        )
    return run, None


def _resume_note(
    state: dict[str, Any] | None, exact: dict[str, Any] | None, step: int, cfg: TrainConfig
) -> str:
    """The start line's word on a resume: with its replay memory, or refilling it."""
    if state is None:
        return ""
    if exact is not None:
        return f"; resuming at step {step} with its replay memory"
    hint = "" if cfg.exact_resume else " (--exact-resume keeps it)"
    return (
        f"; resuming at step {step} without its replay memory{hint}: "
        f"it refills for {cfg.agent_config.learning_starts} steps before updates go on"
    )


def train(cfg: TrainConfig) -> dict[str, Any]:
    """Run the training loop; returns the last evaluation."""
    invoked = time.perf_counter()
    cfg.validate()
    run, state = prepare_run(cfg)
    run.checkpoints.mkdir(parents=True, exist_ok=True)
    run.samples.mkdir(exist_ok=True)
    atomic_write_json(run.config, cfg.to_json())
    threads = set_threads(cfg.num_envs if cfg.num_envs > 1 else 0)
    kwargs = _env_kwargs(cfg)
    mode = "async" if cfg.num_envs > 1 else "sync"
    envs = make_vector_env(cfg.task, cfg.num_envs, mode, **kwargs)
    agent = make_agent(cfg, envs.single_observation_space, envs.single_action_space)
    step, episodes = 0, 0
    exact = None
    if state is not None:
        agent.load_state_dict(state["agent_state"])
        step, episodes = int(state["step"]), int(state["episodes"])
        exact = _load_exact(run, step) if cfg.exact_resume else None
        run.truncate_metrics(step)
    acfg = cfg.agent_config
    space = envs.single_observation_space
    stack = cfg.frame_stack  # more than 1 only for images (validate)
    frame_shape = (*space.shape[:-1], space.shape[-1] // stack)
    replay = ReplayBuffer(
        acfg.buffer_size,
        frame_shape,
        space.dtype,
        envs.single_action_space.shape,
        envs.single_action_space.dtype,
        num_envs=cfg.num_envs,
        n_step=acfg.n_step,
        gamma=acfg.gamma,
        aux_dim=agent.aux_dim,
        frame_stack=stack,
    )
    # The replay keeps each step's newest frame and stacks again at sample time.
    newest = (..., slice(-frame_shape[-1], None)) if stack > 1 else (...,)
    labelled = replay.aux_dim > 0
    links = labelled and isinstance(agent, DQN) and agent.cfg.aux_links
    print(
        f"reach train: {cfg.agent} on {cfg.task}/{cfg.domain}, {cfg.steps} steps, {cfg.num_envs} env(s), "
        f"device {agent.device}, {threads} torch thread(s); replay {replay.capacity} frames = "
        f"{replay.nbytes / 2**20:.1f} MiB" + _resume_note(state, exact, step, cfg)
    )
    if state is None and isinstance(agent, DQN) and agent.cfg.pretrain_episodes:
        pretrain(cfg, agent, kwargs, run)
        _save(run, cfg, agent, 0, 0, cfg.keep_checkpoints)  # a kill during RL resumes after the fit
    # Resets are seeded from (seed, step): a resumed run starts its envs deterministically.
    obs, reset_info = envs.reset(seed=cfg.seed * 1_000_003 + step)
    obs_aux = aux_labels(reset_info, links) if labelled else None
    rng = np.random.default_rng(cfg.seed)
    autoreset = np.zeros(cfg.num_envs, dtype=np.bool_)
    ep_return = np.zeros(cfg.num_envs)
    recent_success: deque[bool] = deque(maxlen=100)
    shown_eval = None  # the bar's last greedy success rate; None until one is known
    if state is not None:  # the bar goes on from the episodes and evaluation logged so far
        history, shown_eval = run.progress_history()
        recent_success.extend(history)
    next_update = step + acfg.train_freq
    if exact is not None:  # continue mid-episode, with the replay memory as it was
        loop = exact["loop"]
        obs = exact["loop/obs"]
        set_env_states(envs, loop["envs"], obs)  # the frame stacks come back from obs
        if labelled:
            obs_aux = exact["loop/obs_aux"]
        replay.load_state_arrays(exact)
        rng.bit_generator.state = loop["rng"]
        torch.set_rng_state(torch.from_numpy(exact["loop/torch_rng"]))
        autoreset = np.array(loop["autoreset"], dtype=np.bool_)
        ep_return = np.array(loop["ep_return"], dtype=np.float64)
        recent_success.clear()
        recent_success.extend(loop["recent_success"])
        next_update = int(loop["next_update"])
    refill = state is not None and exact is None  # resumed without its replay memory
    resume_step = step
    sample_every = max(1, cfg.steps // max(1, cfg.sample_frames)) if cfg.sample_frames else 0
    last: dict[str, Any] = {}
    next_eval = (step // cfg.eval_every + 1) * cfg.eval_every
    next_ckpt = (step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
    grad_steps = getattr(acfg, "gradient_steps", 1)
    overlap = hasattr(envs, "step_async") and cfg.num_envs > 1
    bar = tqdm(
        total=cfg.steps, initial=step, desc="train", unit="step", disable=not cfg.progress, smoothing=0.05
    )
    start_time, start_step, paused, sps = time.perf_counter(), step, 0.0, 0.0
    limited, deadline = cfg.time_limit > 0, invoked + cfg.time_limit
    final = step >= cfg.steps
    try:
        while not final:
            agent.step = step
            actions = agent.act(obs)
            if overlap:  # workers render this step while the learner updates below
                envs.step_async(actions)
            warm = step - resume_step >= acfg.learning_starts if refill else step >= acfg.learning_starts
            if warm and step >= next_update and replay.can_sample(acfg.batch_size):
                while next_update <= step:
                    for _ in range(grad_steps):
                        metrics = agent.update(replay.sample(acfg.batch_size, rng))
                    next_update += acfg.train_freq
                if agent.updates == grad_steps or agent.updates % 100 == 0:
                    run.log({"step": step + cfg.num_envs, **{f"loss/{k}": v for k, v in metrics.items()}})
            elif step >= next_update:
                next_update = step + acfg.train_freq
            if overlap:
                next_obs, reward, terminated, truncated, info = envs.step_wait()
            else:
                next_obs, reward, terminated, truncated, info = envs.step(actions)
            valid = ~autoreset
            next_aux = aux_labels(info, links) if labelled else None
            ends = terminated, truncated, valid
            replay.add(obs[newest], actions, reward, next_obs[newest], *ends, obs_aux, next_aux)
            ep_return += np.where(valid, reward, 0.0)
            done = valid & (terminated | truncated)
            for e in np.flatnonzero(done):
                episodes += 1
                recent_success.append(bool(info["success"][e]))
                run.log(
                    {
                        "step": step + cfg.num_envs,  # env steps done when it ended
                        "train/episode_return": float(ep_return[e]),
                        "train/success": bool(info["success"][e]),
                        "train/final_distance": float(info["distance"][e]),
                    }
                )
                ep_return[e] = 0.0
            if (
                sample_every
                and (step // sample_every) != ((step + cfg.num_envs) // sample_every)
                and obs.ndim == 4
            ):
                ok, png = cv2.imencode(".png", cv2.cvtColor(obs[0][..., -3:], cv2.COLOR_RGB2BGR))
                if ok:
                    (run.samples / f"step_{step}.png").write_bytes(png.tobytes())
            autoreset = terminated | truncated
            obs, obs_aux = next_obs, next_aux
            step += cfg.num_envs
            bar.update(cfg.num_envs)
            final = step >= cfg.steps or (limited and time.perf_counter() >= deadline)
            if step >= next_eval or final:
                # Training speed so far, excluding evaluation and checkpoint time.
                sps = (step - start_step) / max(1e-9, time.perf_counter() - start_time - paused)
                pause_start = time.perf_counter()
                agent.step = step
                last = evaluate(agent, cfg.task, kwargs, cfg.eval_episodes, EVAL_SEED_BASE)
                run.log({"step": step, **{f"eval/{k}": v for k, v in last.items()}, "train/steps_per_s": sps})
                shown_eval = last.get("success_rate")
                next_eval += cfg.eval_every
                paused += time.perf_counter() - pause_start
            if step >= next_ckpt or final:
                pause_start = time.perf_counter()
                extra = None
                if cfg.exact_resume:
                    loop = {
                        "autoreset": autoreset.tolist(),
                        "ep_return": ep_return.tolist(),
                        "recent_success": list(recent_success),
                        "next_update": next_update,
                        "rng": rng.bit_generator.state,
                    }
                    extra = _exact_state(replay, envs, obs, loop)
                    if labelled:
                        extra["loop/obs_aux"] = obs_aux
                _save(run, cfg, agent, step, episodes, cfg.keep_checkpoints, extra)
                next_ckpt += cfg.checkpoint_every
                paused += time.perf_counter() - pause_start
            if cfg.progress and step % (50 * cfg.num_envs) == 0:
                recent = f"{np.mean(recent_success):.0%}" if recent_success else "-"
                shown = "-" if shown_eval is None else f"{shown_eval:.0%}"
                bar.set_postfix(episodes=episodes, success_100=recent, eval=shown)
    finally:
        bar.close()
        envs.close()
    limit = f" (stopped by --time-limit {cfg.time_limit:g} s)" if step < cfg.steps else ""
    print(f"done: {step} steps{limit}, {episodes} episodes; last eval {json.dumps(last)}")
    return {**last, "train_steps_per_s": sps, "replay_bytes": replay.nbytes}
