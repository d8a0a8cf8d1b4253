"""``reach train``'s configuration: every field a flag, validated before anything is created,
and what a run's configuration means for its envs and its agent."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import torch
from tyro.conf import Suppress

from reach.agents.aux import needs_images
from reach.agents.ddpg import DDPG, DDPGConfig
from reach.agents.dqn import DQN, DQNConfig
from reach.agents.runtime import pick_device
from reach.agents.sac import SAC, SACConfig
from reach.agents.transfer import TransferConfig
from reach.cores import usable_cores
from reach.runs.checkpoint import CheckpointError
from reach.runs.rundir import NETWORK_REMOVED, removed_flags
from reach.sim import get_task, make_env
from reach.sim.task import ArmTaskConfig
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
    "seed",
    "steps",
)
"""The fields a resumed run must share with the run it continues."""
AGENT_CONFIGS: dict[str, type[DQNConfig] | type[DDPGConfig] | type[SACConfig] | type[TransferConfig]] = {
    "dqn": DQNConfig,
    "ddpg": DDPGConfig,
    "sac": SACConfig,
    "transfer": TransferConfig,
}
"""The agents by name, with their hyperparameter classes (``TrainConfig.dqn`` / ``.ddpg`` /
``.sac`` / ``.transfer``)."""
RL_AGENTS = ("dqn", "ddpg", "sac")
MAX_IMAGE_SIZE = 512
"""The largest observation side accepted (the renderer's offscreen buffer and the replay
grow with its square)."""
MAX_ENVS = 256
"""The most parallel envs accepted."""
EVAL_SEED_BASE = 1_000_000
"""Evaluation episodes during training use seeds from here on: held out from training resets."""


def check_finite(values: dict[str, Any], prefix: str = "") -> None:
    """Refuse NaN or infinity in any number of a configuration, naming the field: a NaN
    compares false with every bound, so range checks alone let it through."""
    for key, value in values.items():
        where = f"{prefix}{key}"
        if isinstance(value, dict):
            check_finite(value, where + ".")
        elif isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{where}: must be a finite number, got {value}")


@dataclass(frozen=True)
class TrainConfig:
    """Train a policy on a task and domain: DQN (discrete actions), DDPG or SAC (continuous) by
    RL, or the sim-to-real pipeline (teacher, perception, distilled student) with --agent transfer."""

    out: Path
    """Run directory (created; an existing run needs --resume)."""
    task: str = "reach-3dof"
    """Registered task."""
    agent: Literal["dqn", "ddpg", "sac", "transfer"] = "dqn"
    """dqn (discrete action set), ddpg or sac (continuous actions), or transfer (--transfer.*)."""
    domain: str = "sim"
    """Training domain (name, appearance file or readings:WORLD)."""
    steps: int = 100_000
    """Env steps in total (summed over parallel envs)."""
    time_limit: float = 0.0
    """Wall-clock seconds to train, then stop as at --steps (0: no limit; --resume finishes)."""
    seed: int = 0
    """Seed of networks, exploration and env resets."""
    obs_mode: Literal["pixels", "state"] = "pixels"
    """pixels or state observations."""
    image_size: int = 64
    """Observation size for pixels."""
    frame_stack: int = 1
    """Pixels: the agent sees its last N frames stacked on the channel axis (1: one frame)."""
    action_repeat: int | None = None
    """dm_control tasks: control steps per env step (default: the task's preset, 2)."""
    reward: Literal["dense", "progress", "sparse", "dmc"] | None = None
    """Reward kind (default: the task's preset; see reach.sim.task)."""
    demo_fraction: float = 0.0
    """Arm tasks: share of training episodes the scripted planner acts in, on the true state."""
    num_envs: int = 1
    """Parallel envs; more than one runs them in worker processes so rendering overlaps learning."""
    pretrain_workers: int = 0
    """Processes rendering the supervised start's rooms (0: one per usable core)."""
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
    """Also checkpoint the replay and env states, so a resumed run continues exactly."""
    device: str = "auto"
    """auto (CUDA when present), cpu or cuda."""
    progress: bool = True
    """Show a progress bar."""
    connect: str | None = None
    """Also stream live to a running rerun viewer: its port, or rerun+http://HOST:PORT/proxy."""
    quiet: bool = False
    """Print nothing but errors: no progress, no summary (files are written as usual)."""
    recipe: Suppress[str | None] = None
    """The named recipe this configuration started from (kept in config.json, not a flag)."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """DQN hyperparameters."""
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    """DDPG hyperparameters."""
    sac: SACConfig = field(default_factory=SACConfig)
    """SAC hyperparameters."""
    transfer: TransferConfig = field(default_factory=TransferConfig)
    """The sim-to-real pipeline's hyperparameters (--agent transfer)."""

    def validate(self) -> None:
        """Refuse bad values before anything is created, naming the field."""
        check_finite(dataclasses.asdict(self))
        get_task(self.task)
        check_domain(self.domain)
        if self.agent not in AGENT_CONFIGS:
            raise ValueError(f"unknown agent {self.agent!r}; valid: {', '.join(sorted(AGENT_CONFIGS))}")
        for name in ("steps", "num_envs", "eval_every", "eval_episodes", "checkpoint_every", "image_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be at least 1, got {getattr(self, name)}")
        if not self.time_limit >= 0:
            raise ValueError(f"time_limit: seconds, 0 or more, got {self.time_limit}")
        if self.image_size > MAX_IMAGE_SIZE:
            raise ValueError(f"image_size: at most {MAX_IMAGE_SIZE}, got {self.image_size}")
        if self.num_envs > min(self.steps, MAX_ENVS):
            raise ValueError(f"num_envs: at most --steps and {MAX_ENVS}, got {self.num_envs}")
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
        if self.action_repeat is not None and arm:  # its range is the task config's to check
            raise ValueError(
                f"action_repeat: only for the dm_control tasks; {self.task!r} moves its joints "
                "by a fixed step per action (its preset's joint_step and max_joint_change)"
            )
        if not 0 <= self.demo_fraction <= 1:
            raise ValueError(f"demo_fraction: in [0, 1], got {self.demo_fraction}")
        if self.demo_fraction > 0 and (not arm or self.agent == "transfer"):
            raise ValueError(
                "demo_fraction: the planner's demonstrations are for the RL agents (dqn, ddpg, sac) on "
                f"the arm tasks, not {self.agent} on {self.task!r}"
            )
        pick_device(self.device)
        self.agent_config.validate()
        self._check_replay_fits()
        if self.agent == "transfer":
            self._validate_transfer()
        elif self.agent_config.aux_weight > 0:
            # refused here, before the run directory is created (the agents refuse these too)
            if self.obs_mode != "pixels":
                raise ValueError(needs_images(self.agent))
            if self.agent == "dqn":
                self.dqn.aux_dim(task_joints(self.task))
        make_env(self.task, **self.env_kwargs()).close()  # env arguments (e.g. reward) checked here

    def _check_replay_fits(self) -> None:
        """Refuse a replay memory of images larger than this machine's memory before it is
        allocated (its frames are ``image_size`` squared, 3 bytes a pixel, one per slot)."""
        if self.agent not in RL_AGENTS or self.obs_mode != "pixels":
            return
        import psutil

        need = self.agent_config.buffer_size * self.image_size**2 * 3
        have = psutil.virtual_memory().total
        if need > have:
            raise ValueError(
                f"{self.agent}.buffer_size: {self.agent_config.buffer_size} frames of "
                f"{self.image_size}x{self.image_size} take {need / 2**30:.1f} GiB, more than this "
                f"machine's {have / 2**30:.1f} GiB"
            )

    def _validate_transfer(self) -> None:
        if not isinstance(get_task(self.task).config, ArmTaskConfig):
            raise ValueError(
                f"agent transfer: its teachers see the arm's state; {self.task!r} is not an arm task"
            )
        if self.obs_mode != "pixels" or self.frame_stack != 1 or self.num_envs != 1:
            raise ValueError(
                "agent transfer: learns from single pixel frames (obs_mode pixels, frame_stack 1, num_envs 1)"
            )
        if self.time_limit:
            raise ValueError("time_limit: for the RL agents; a transfer run's stages are set by --transfer.*")
        from reach.runs.teachers import load_teacher

        load_teacher(self.transfer.teacher, self.task, self.action_mode)

    @property
    def agent_config(self) -> DQNConfig | DDPGConfig | SACConfig | TransferConfig:
        """The chosen agent's hyperparameters."""
        return {"dqn": self.dqn, "ddpg": self.ddpg, "sac": self.sac, "transfer": self.transfer}[self.agent]

    def render_workers(self) -> int:
        """Processes for the supervised start's rendering (``pretrain_workers``, 0: auto)."""
        return self.pretrain_workers or usable_cores()

    @property
    def action_mode(self) -> str:
        """discrete for DQN, continuous for DDPG, ``--transfer.actions`` for transfer."""
        return action_mode_of(dataclasses.asdict(self))

    def to_json(self) -> dict[str, Any]:
        """Every field, JSON-able (what config.json holds, less its schema version)."""
        return json.loads(json.dumps(dataclasses.asdict(self), default=str))

    def env_kwargs(self, domain: str | None = None) -> dict[str, Any]:
        """Env arguments of this run, in its training domain or in ``domain``."""
        return env_kwargs_from(dataclasses.asdict(self), domain or self.domain)

    def build_agent(self, obs_space: gym.spaces.Space, action_space: gym.spaces.Space) -> DQN | DDPG:
        """The configured agent for these spaces, on the configured device."""
        device = pick_device(self.device)
        return build_agent(
            self.agent_config, self.task, obs_space, action_space, self.steps, device, self.seed
        )


def env_kwargs_from(config: dict[str, Any], domain: str) -> dict[str, Any]:
    """Env arguments of a run's configuration (a migrated ``config.json``), in ``domain``."""
    kwargs: dict[str, Any] = {
        "obs_mode": config["obs_mode"],
        "action_mode": action_mode_of(config),
        "domain": domain,
        "image_size": config["image_size"],
    }
    for name in ("reward", "action_repeat"):
        if config.get(name) is not None:
            kwargs[name] = config[name]
    if config["frame_stack"] > 1:
        kwargs["frame_stack"] = config["frame_stack"]
    return kwargs


def action_mode_of(config: dict[str, Any]) -> str:
    """The action mode of a run's configuration: DQN's discrete, DDPG's continuous, or the
    transfer run's ``actions``."""
    if config["agent"] == "transfer":
        return config["transfer"]["actions"]
    return "discrete" if config["agent"] == "dqn" else "continuous"


def task_joints(task: str) -> int:
    """The arm's number of joints (0 for a task that is not one of the arm tasks)."""
    config = get_task(task).config
    return config.n_joints if isinstance(config, ArmTaskConfig) else 0


def build_agent(
    agent_cfg: DQNConfig | DDPGConfig | SACConfig,
    task: str,
    obs_space: gym.spaces.Space,
    action_space: gym.spaces.Space,
    steps: int,
    device: torch.device,
    seed: int,
) -> DQN | DDPG:
    """The agent of ``agent_cfg`` for ``task``'s spaces (training and evaluation alike)."""
    if isinstance(agent_cfg, SACConfig):
        return SAC(obs_space, action_space, agent_cfg, steps, device, seed)
    if isinstance(agent_cfg, DDPGConfig):
        return DDPG(obs_space, action_space, agent_cfg, steps, device, seed)
    return DQN(obs_space, action_space, agent_cfg, steps, device, seed, task_joints(task))


def agent_of_run(config: dict[str, Any], env: gym.Env) -> DQN | DDPG:
    """A fresh agent of a run's (migrated) configuration for ``env``'s spaces, on the CPU
    (to load a checkpoint into: evaluation, recording, export). A run that set a removed
    switch which shaped its network is refused by name: this code cannot rebuild it."""
    gone = {k: v for k, v in config.get("removed", {}).items() if k in NETWORK_REMOVED}
    if gone:
        raise CheckpointError(
            f"this run's network was built with {removed_flags(gone)}, which this reach no longer builds"
        )
    return build_agent(
        agent_config_from(config),
        config["task"],
        env.observation_space,
        env.action_space,
        config["steps"],
        torch.device("cpu"),
        0,
    )


def agent_config_from(config: dict[str, Any]) -> DQNConfig | DDPGConfig | SACConfig:
    """The agent hyperparameters of a run's (migrated) configuration."""
    name = config["agent"]
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in config[name].items()}
    return AGENT_CONFIGS[name](**values)


def changed_fields(cfg: Any, default: Any) -> dict[str, Any]:
    """The fields of the dataclass ``cfg`` that differ from ``default``, in field order; a
    nested configuration as a dict of what differs in it (left out when nothing does)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value, base = getattr(cfg, f.name), getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            inner = changed_fields(value, base)
            if inner:
                out[f.name] = inner
        elif value != base:
            out[f.name] = value
    return out


def option_args(table: dict[str, Any], prefix: str = "") -> list[str]:
    """``reach train`` options that set ``table``'s fields: ``key = value`` as ``--key
    value``, a nested dict under ``dqn`` as ``--dqn.key``, true and false as ``--key`` and
    ``--no-key``, a list or tuple as its values in a row (what tyro reads back)."""
    args: list[str] = []
    for key, value in table.items():
        name = f"{prefix}{key}".replace("_", "-")
        if isinstance(value, dict):
            args += option_args(value, f"{prefix}{key}.")
        elif isinstance(value, bool):
            head, _, tail = name.rpartition(".")
            args.append(f"--{name}" if value else f"--{head + '.' if head else ''}no-{tail}")
        elif isinstance(value, (list, tuple)):
            args += [f"--{name}", *(str(v) for v in value)]
        else:
            args += [f"--{name}", str(value)]
    return args
