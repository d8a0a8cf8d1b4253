"""``reach train`` for the deep RL agents (DQN, DDPG): the loop, read top to bottom in
:meth:`Workspace.train`, with collecting, updating, evaluating and saving as their own
methods (DrQ-v2's ``Workspace``; SB3's ``collect_rollouts`` / ``train`` split).

The run directory's layout is :mod:`reach.runs.rundir`'s; resume and the exact state
are :mod:`reach.training.resume`'s; the supervised start is :mod:`reach.training.pretrain`'s.
"""

from __future__ import annotations

import json
import signal
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import torch

from reach.agents.aux import aux_labels
from reach.agents.replay import ReplayBuffer
from reach.agents.runtime import set_threads
from reach.lifetime import RunStoppedError, StopRequests
from reach.progress import progress_bar
from reach.runs.checkpoint import load_into
from reach.runs.config import EVAL_SEED_BASE, TrainConfig
from reach.runs.rollout import greedy, rollout, success_summary
from reach.runs.rundir import SCHEMA_VERSION, RunDir
from reach.sim import get_task, make_env
from reach.sim.vector import make_vector_env, set_env_states
from reach.training.demos import Demonstrations
from reach.training.pretrain import pretrain
from reach.training.resume import exact_state, load_exact, writing


@dataclass
class Every:
    """A schedule that is due once each time ``step`` has passed another ``every`` steps."""

    every: int
    next: int

    @classmethod
    def after(cls, every: int, step: int) -> Every:
        """Due first at the next multiple of ``every`` after ``step``."""
        return cls(every, (step // every + 1) * every)

    def due(self, step: int) -> bool:
        """Whether it is due at ``step`` (and, if so, when it is due next)."""
        if step < self.next:
            return False
        self.next += self.every
        return True


class Until:
    """Training goes on until ``steps`` env steps, or until a wall-clock ``limit`` (seconds,
    0: none) counted from ``started`` has passed."""

    def __init__(self, steps: int, limit: float, started: float) -> None:
        self.steps, self.limit, self.deadline = steps, limit, started + limit

    def over(self, step: int) -> bool:
        """Whether the run stops after ``step``."""
        return step >= self.steps or (self.limit > 0 and time.perf_counter() >= self.deadline)


def evaluate(
    agent: Any, task: str, env_kwargs: dict[str, Any], episodes: int, seed_base: int
) -> dict[str, float]:
    """Greedy episodes on seeds ``seed_base + i``: success rate, return, final distance, steps."""
    env = make_env(task, **env_kwargs)
    try:
        return success_summary(rollout(env, greedy(agent), range(seed_base, seed_base + episodes)))
    finally:
        env.close()


@dataclass
class LoopState:
    """The loop's own state between steps, what ``--exact-resume`` restores besides the
    replay memory, the envs and the agent: which envs reset at the next step, each env's
    running return, the last 100 episodes' successes, the step of the next update, and the
    generator of the replay's minibatches."""

    rng: np.random.Generator
    autoreset: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))
    ep_return: np.ndarray = field(default_factory=lambda: np.zeros(0))
    recent_success: deque[bool] = field(default_factory=lambda: deque(maxlen=100))
    next_update: int = 0

    def state_dict(self) -> dict[str, Any]:
        """JSON-able form (the keys exact-resume checkpoints have always held)."""
        return {
            "autoreset": self.autoreset.tolist(),
            "ep_return": self.ep_return.tolist(),
            "recent_success": list(self.recent_success),
            "next_update": self.next_update,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        self.rng.bit_generator.state = state["rng"]
        self.autoreset = np.array(state["autoreset"], dtype=np.bool_)
        self.ep_return = np.array(state["ep_return"], dtype=np.float64)
        self.recent_success.clear()
        self.recent_success.extend(state["recent_success"])
        self.next_update = int(state["next_update"])


class Workspace:
    """One run of ``reach train`` for an RL agent: envs, agent, replay memory and counters."""

    def __init__(self, cfg: TrainConfig, run: RunDir, state: dict[str, Any] | None) -> None:
        self.cfg, self.run, self.state = cfg, run, state
        self.threads = set_threads(cfg.num_envs if cfg.num_envs > 1 else 0)
        self.envs = make_vector_env(
            cfg.task, cfg.num_envs, "async" if cfg.num_envs > 1 else "sync", **cfg.env_kwargs()
        )
        self.agent = cfg.build_agent(self.envs.single_observation_space, self.envs.single_action_space)
        self.step, self.episodes, self.exact = 0, 0, None
        if state is not None:
            load_into(self.agent, state["agent_state"], state.get("path", run.latest))
            self.step, self.episodes = int(state["step"]), int(state["episodes"])
            self.exact = load_exact(run, self.step) if cfg.exact_resume else None
        self.acfg = acfg = cfg.agent_config
        space = self.envs.single_observation_space
        # The replay keeps each step's newest frame and stacks again at sample time.
        frame_shape = (*space.shape[:-1], space.shape[-1] // cfg.frame_stack)
        self.newest = (..., slice(-frame_shape[-1], None)) if cfg.frame_stack > 1 else (...,)
        action_space = self.envs.single_action_space
        self.replay = ReplayBuffer(
            acfg.buffer_size,
            frame_shape,
            space.dtype,
            action_space.shape,
            action_space.dtype,
            num_envs=cfg.num_envs,
            n_step=acfg.n_step,
            gamma=acfg.gamma,
            aux_dim=self.agent.aux_dim,
            frame_stack=cfg.frame_stack,
        )
        self.labelled = self.replay.aux_dim > 0
        self.links = self.labelled and self.agent.aux_links
        self.loop = LoopState(rng=np.random.default_rng(cfg.seed))
        self.shown_eval: float | None = None  # the bar's last greedy success rate
        self.last: dict[str, Any] = {}
        self.sps, self.paused = 0.0, 0.0
        # Written only once everything above has been built, so a start that fails leaves
        # the folder as it found it (see train()).
        run.checkpoints.mkdir(parents=True, exist_ok=True)
        run.samples.mkdir(exist_ok=True)
        run.write_config(cfg.to_json())
        if state is not None:
            run.truncate_metrics(self.step)

    # -- the loop -----------------------------------------------------------------------------
    def train(self, until: Until) -> dict[str, Any]:
        """Run to the end of ``until``; returns the last evaluation."""
        cfg, run = self.cfg, self.run
        print(self.announcement())
        if self.state is None and self.agent.pretrains:
            pretrain(cfg, self.agent, run)
            self.save()  # a kill during RL resumes after the fit
        self.start_episodes()
        evaluations = Every.after(cfg.eval_every, self.step)
        checkpoints = Every.after(cfg.checkpoint_every, self.step)
        sample_every = max(1, cfg.steps // max(1, cfg.sample_frames)) if cfg.sample_frames else 0
        bar = progress_bar(
            total=cfg.steps,
            initial=self.step,
            desc="train",
            unit="step",
            disable=not cfg.progress,
            smoothing=0.05,
        )
        self.started, self.start_step = time.perf_counter(), self.step
        final = self.step >= cfg.steps  # at least one step, even when the time limit has passed
        try:
            with StopRequests() as stop:
                while not final:
                    self.collect_step(sample_every)
                    bar.update(cfg.num_envs)
                    final = until.over(self.step)
                    if evaluations.due(self.step) or final:
                        self.timed(self.evaluate)
                    if checkpoints.due(self.step) or final or stop.requested:
                        self.timed(self.save)
                    if stop.requested and not final:
                        raise RunStoppedError(stop.signum, self.stopped_line(stop.signum))
                    if cfg.progress and self.step % (50 * cfg.num_envs) == 0:
                        bar.set_postfix(**self.progress())
        finally:
            bar.close()
            self.envs.close()
        stopped = f" (stopped by --time-limit {cfg.time_limit:g} s)" if self.step < cfg.steps else ""
        print(
            f"done: {self.step} steps{stopped}, {self.episodes} episodes; last eval {json.dumps(self.last)}"
        )
        return {**self.last, "train_steps_per_s": self.sps, "replay_bytes": self.replay.nbytes}

    def stopped_line(self, signum: int) -> str:
        """What a stop by ``signum`` says: where the run stopped and how it goes on."""
        name = signal.Signals(signum).name
        return (
            f"stopped by {name} at step {self.step}: checkpoint {self.run.latest} written; "
            f"--resume continues from it"
        )

    def announcement(self) -> str:
        """The start line: what trains where, the replay's size, and the word on a resume."""
        cfg, replay = self.cfg, self.replay
        line = (
            f"reach train: {cfg.agent} on {cfg.task}/{cfg.domain}, {cfg.steps} steps, {cfg.num_envs} env(s), "
            f"device {self.agent.device}, {self.threads} torch thread(s); replay {replay.capacity} frames = "
            f"{replay.nbytes / 2**20:.1f} MiB"
        )
        if self.state is None:
            return line
        if self.exact is not None:
            return f"{line}; resuming at step {self.step} with its replay memory"
        hint = "" if cfg.exact_resume else " (--exact-resume keeps it)"
        return (
            f"{line}; resuming at step {self.step} without its replay memory{hint}: "
            f"it refills for {self.acfg.learning_starts} steps before updates go on"
        )

    def start_episodes(self) -> None:
        """Reset the envs (seeded from the seed and step, so a resumed run starts them
        deterministically), or, with the exact state, continue mid-episode as it was."""
        cfg = self.cfg
        self.obs, reset_info = self.envs.reset(seed=cfg.seed * 1_000_003 + self.step)
        self.obs_aux = aux_labels(reset_info, self.links) if self.labelled else None
        self.demos = None
        if cfg.demo_fraction > 0:
            task = get_task(cfg.task).config
            self.demos = Demonstrations(
                task, cfg.action_mode, cfg.demo_fraction, cfg.num_envs, cfg.seed, self.step
            )
            self.demos.observe(reset_info)
        self.loop.autoreset = np.zeros(cfg.num_envs, dtype=np.bool_)
        self.loop.ep_return = np.zeros(cfg.num_envs)
        if self.state is not None:  # the bar goes on from the episodes and evaluation logged so far
            history, self.shown_eval = self.run.progress_history()
            self.loop.recent_success.extend(history)
        self.loop.next_update = self.step + self.acfg.train_freq
        self.resume_step = self.step
        self.refill = self.state is not None and self.exact is None  # resumed without its replay
        if self.exact is None:
            return
        exact, loop = self.exact, self.exact["loop"]
        self.obs = exact["loop/obs"]
        set_env_states(self.envs, loop["envs"], self.obs)  # the frame stacks come back from obs
        if self.labelled:
            self.obs_aux = exact["loop/obs_aux"]
        self.replay.load_state_arrays(exact)
        self.loop.load_state_dict(loop)
        torch.set_rng_state(torch.from_numpy(exact["loop/torch_rng"]))
        if self.demos is not None and "demos" in loop:
            self.demos.load(loop["demos"], exact["loop/demo_states"])

    def collect_step(self, sample_every: int) -> None:
        """One step of every env: act, update while the workers render, store the transition,
        log finished episodes and, now and then, a sample frame."""
        cfg, envs = self.cfg, self.envs
        self.agent.step = self.step
        actions = self.agent.act(self.obs)
        if self.demos is not None:
            actions = self.demos.actions(actions)
        overlap = hasattr(envs, "step_async") and cfg.num_envs > 1
        if overlap:  # workers render this step while the learner updates below
            envs.step_async(actions)
        self.update()
        if overlap:
            next_obs, reward, terminated, truncated, info = envs.step_wait()
        else:
            next_obs, reward, terminated, truncated, info = envs.step(actions)
        valid = ~self.loop.autoreset
        next_aux = aux_labels(info, self.links) if self.labelled else None
        ends = terminated, truncated, valid
        self.replay.add(
            self.obs[self.newest], actions, reward, next_obs[self.newest], *ends, self.obs_aux, next_aux
        )
        self.loop.ep_return += np.where(valid, reward, 0.0)
        for e in np.flatnonzero(valid & (terminated | truncated)):
            self.log_episode(info, int(e))
        if self.demos is not None:
            self.demos.observe(info)
            for e in np.flatnonzero(terminated | truncated):
                self.demos.episode_ended(int(e))
        if (
            sample_every
            and self.step // sample_every != (self.step + cfg.num_envs) // sample_every
            and self.obs.ndim == 4
        ):
            ok, png = cv2.imencode(".png", cv2.cvtColor(self.obs[0][..., -3:], cv2.COLOR_RGB2BGR))
            if ok:
                self.run.write_sample(self.step, png.tobytes())
        self.loop.autoreset = terminated | truncated
        self.obs, self.obs_aux = next_obs, next_aux
        self.step += cfg.num_envs

    def update(self) -> None:
        """The gradient steps due at this step (none while the replay warms up or refills)."""
        acfg, step = self.acfg, self.step
        start = self.resume_step if self.refill else 0
        warm = step - start >= acfg.learning_starts
        if warm and step >= self.loop.next_update and self.replay.can_sample(acfg.batch_size):
            grad_steps = self.agent.gradient_steps
            while self.loop.next_update <= step:
                for _ in range(grad_steps):
                    metrics = self.agent.update(self.replay.sample(acfg.batch_size, self.loop.rng))
                self.loop.next_update += acfg.train_freq
            if self.agent.updates == grad_steps or self.agent.updates % 100 == 0:
                self.run.log(
                    {"step": step + self.cfg.num_envs, **{f"loss/{k}": v for k, v in metrics.items()}}
                )
        elif step >= self.loop.next_update:
            self.loop.next_update = step + acfg.train_freq

    def log_episode(self, info: dict[str, Any], e: int) -> None:
        """Count and log env ``e``'s finished episode."""
        self.episodes += 1
        record = {
            "step": self.step + self.cfg.num_envs,  # env steps done when it ended
            "train/episode_return": float(self.loop.ep_return[e]),
            "train/success": bool(info["success"][e]),
            "train/final_distance": float(info["distance"][e]),
        }
        if self.demos is not None and self.demos.active[e]:
            record["train/demo"] = True  # the planner's episode: left out of the agent's success
        else:
            self.loop.recent_success.append(bool(info["success"][e]))
        self.run.log(record)
        self.loop.ep_return[e] = 0.0

    def timed(self, work: Any) -> None:
        """Run ``work`` with its time left out of the training speed."""
        begun = time.perf_counter()
        work()
        self.paused += time.perf_counter() - begun

    def evaluate(self) -> None:
        """Greedy episodes on the held-out seeds, logged with the training speed so far."""
        cfg = self.cfg
        self.sps = (self.step - self.start_step) / max(1e-9, time.perf_counter() - self.started - self.paused)
        self.agent.step = self.step
        self.last = evaluate(self.agent, cfg.task, cfg.env_kwargs(), cfg.eval_episodes, EVAL_SEED_BASE)
        self.run.log(
            {
                "step": self.step,
                **{f"eval/{k}": v for k, v in self.last.items()},
                "train/steps_per_s": self.sps,
            }
        )
        self.shown_eval = self.last.get("success_rate")

    def save(self) -> None:
        """A checkpoint of the agent at this step (with the exact state when asked for)."""
        cfg = self.cfg
        payload = {
            "config": {"schema_version": SCHEMA_VERSION, **cfg.to_json()},
            "agent_state": self.agent.state_dict(),
            "step": self.step,
            "episodes": self.episodes,
        }
        extra = None
        if cfg.exact_resume and hasattr(self, "obs"):
            loop = self.loop.state_dict()
            if self.demos is not None:
                loop["demos"] = self.demos.state()
            extra = exact_state(self.replay, self.envs, self.obs, loop)
            if self.labelled:
                extra["loop/obs_aux"] = self.obs_aux
            if self.demos is not None:
                extra["loop/demo_states"] = self.demos.states
        self.run.save(payload, self.step, cfg.keep_checkpoints, extra)

    def progress(self) -> dict[str, Any]:
        """The progress bar's figures: episodes, success of the last 100, last evaluation."""
        recent = f"{np.mean(self.loop.recent_success):.0%}" if self.loop.recent_success else "-"
        shown = "-" if self.shown_eval is None else f"{self.shown_eval:.0%}"
        return {"episodes": self.episodes, "success_100": recent, "eval": shown}


def train(cfg: TrainConfig) -> dict[str, Any]:
    """``reach train``: validate, open the run directory, run the loop (the RL agents') or
    the stages (a transfer run's, :mod:`reach.training.distill`)."""
    if cfg.agent == "transfer":
        from reach.training.distill import train_transfer

        return train_transfer(cfg)
    until = Until(cfg.steps, cfg.time_limit, time.perf_counter())
    cfg.validate()
    with writing(cfg, Workspace) as workspace:
        return workspace.train(until)
