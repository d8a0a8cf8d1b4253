"""``reach train --agent transfer``: the sim-to-real pipeline for one seed.

1. The teacher (the scripted planner, or a state agent) plays ``rooms`` episodes in the
   training domain, each in a room of its own; ``frames_per_room`` frames of each are
   rendered in worker processes with their labels: the true state, the named keypoints'
   pixels and the teacher's action (:mod:`reach.training.supervised`).
2. One network is fitted to them (:mod:`reach.training.fit`): its state head and keypoints
   are the perception module, its action head the student's start (behaviour cloning).
3. DAgger: in each of ``dagger_rounds`` rounds the student drives ``dagger_rooms`` episodes
   (the teacher's action taken instead at a step with probability ``dagger_beta``, halved
   each round), every visited frame labelled by the teacher on the true state; the frames
   join the data set and the network is fitted again on all of it.

After the first fit and after each round the run is checkpointed and evaluated on the
held-out training seeds (``eval/student_*`` and ``eval/modular_*``). An interrupted run
resumes after its last finished stage: the frames of earlier stages are collected again
from their seeds and, for the DAgger rounds, the student weights that drove them (kept in
the checkpoint), so they are the same frames.
"""

from __future__ import annotations

import signal
import time
from typing import Any

import numpy as np
import torch

from reach.agents.runtime import set_threads
from reach.agents.student import build_network
from reach.agents.transfer import PERCEPTION_KEYS, network_arguments, policies_of
from reach.lifetime import RunStoppedError, StopRequests
from reach.progress import abandon, progress_bar
from reach.runs.checkpoint import load_into
from reach.runs.config import EVAL_SEED_BASE, TrainConfig, task_joints
from reach.runs.rollout import rollout, success_summary
from reach.runs.rundir import SCHEMA_VERSION, RunDir
from reach.sim import make_env
from reach.training.fit import FitConfig, FitStoppedError, fit
from reach.training.resume import writing
from reach.training.supervised import Frames, collect_frames, episode_seeds_for

TEACHER_STREAM = 1
"""Seed stream of the teacher's episodes; DAgger round ``r`` uses stream ``2 + r``."""


class Distillation:
    """One transfer run: its network, data set and stage counter."""

    def __init__(self, cfg: TrainConfig, run: RunDir, state: dict[str, Any] | None) -> None:
        self.cfg, self.tcfg, self.run = cfg, cfg.transfer, run
        self.threads = set_threads(0)
        self.arguments = network_arguments(cfg.image_size, task_joints(cfg.task), cfg.transfer)
        torch.manual_seed(cfg.seed)
        self.net = build_network(self.arguments)
        self.stage, self.updates, self.round_nets = 0, 0, []
        self.resume_fit: dict[str, Any] | None = None
        self.stop = StopRequests()
        if state is not None:
            saved = state["agent_state"]
            load_into(self.net, saved.get("net"), state.get("path", run.latest))
            self.stage, self.updates = int(saved["stage"]), int(state["step"])
            self.round_nets = list(saved["round_nets"])
            self.resume_fit = saved.get("fit")  # stopped inside a stage's fit
            if self.resume_fit is not None:
                self.updates -= int(self.resume_fit["done"])
        self.data: Frames | None = None
        self.last: dict[str, Any] = {}
        run.checkpoints.mkdir(parents=True, exist_ok=True)  # once the above is built
        run.write_config(cfg.to_json())
        if state is not None:
            run.truncate_metrics(int(state["step"]))

    def train(self) -> dict[str, Any]:
        """Run the stages not yet done; returns the last evaluation."""
        cfg, tcfg = self.cfg, self.tcfg
        print(
            f"reach train: transfer ({tcfg.network}) on {cfg.task}/{cfg.domain} at {cfg.image_size} px "
            f"({tcfg.actions} actions, "
            f"teacher {tcfg.teacher}), "
            f"{tcfg.rooms} rooms, {tcfg.dagger_rounds} DAgger rounds, {self.threads} torch thread(s)"
            + (f"; resuming after stage {self.stage}" if self.stage else "")
        )
        with self.stop:
            return self.stages()

    def stages(self) -> dict[str, Any]:
        """The stages not yet done, in order (SIGTERM and SIGINT stop them between batches
        of a fit, with a checkpoint there, or during rendering, which starts again)."""
        cfg, tcfg = self.cfg, self.tcfg
        started = time.perf_counter()
        self.data = self.collect(
            "teacher", episode_seeds_for(cfg.seed, tcfg.rooms, TEACHER_STREAM), None, 0.0
        )
        if self.stage == 0:
            self.fit(tcfg.updates, "fit")
            self.finish_stage(started)
        for r in range(tcfg.dagger_rounds):
            beta = tcfg.dagger_beta * 0.5**r
            seeds = episode_seeds_for(cfg.seed, tcfg.dagger_rooms, TEACHER_STREAM + 1 + r)
            driver = self.round_nets[r] if r < len(self.round_nets) else self.student_state()
            frames = self.collect(f"dagger {r + 1}", seeds, driver, beta)
            self.data = self.data.extend(frames)
            if self.stage > r + 1:
                continue  # this round was fitted before the interruption: its frames are back
            if r == len(self.round_nets):
                self.round_nets.append(driver)
            if self.resume_fit is None:  # else logged before the stop
                self.run.log(
                    {
                        "step": self.updates,
                        "dagger/round": r + 1,
                        "dagger/student_success": float(frames.success.mean()),
                    }
                )
            self.fit(tcfg.dagger_updates, f"dagger {r + 1}")
            self.finish_stage(started)
        print(f"done: {self.stage} stages, {self.updates} updates; last eval {self.last}")
        return self.last

    def student_state(self) -> dict[str, Any]:
        """The network's weights as the driving student (a copy)."""
        return {k: v.clone() for k, v in self.net.state_dict().items()}

    def collect(self, what: str, seeds: np.ndarray, driver: dict[str, Any] | None, beta: float) -> Frames:
        """Labelled frames of episodes on ``seeds``: the teacher drives, or the student with
        ``driver``'s weights."""
        cfg, tcfg = self.cfg, self.tcfg
        started = time.perf_counter()
        student = None if driver is None else (self.arguments, driver)
        frames = tcfg.frames_per_room if driver is None else tcfg.dagger_frames
        bar = progress_bar(total=len(seeds), desc=f"{what}: render", unit="ep", disable=not cfg.progress)

        def rendered(episodes: int) -> None:
            bar.update(episodes)
            if self.stop.requested:
                abandon(bar)
                raise self.stopped(f"while rendering {what}: the frames are rendered again on --resume")

        with bar:
            data = collect_frames(
                cfg.task,
                cfg.env_kwargs(),
                seeds,
                frames,
                tcfg.explore if driver is None else 0.0,
                int(seeds[0]),
                cfg.render_workers(),
                tcfg.teacher,
                student,
                beta,
                rendered,
            )
        key = what.replace(" ", "")
        self.run.log(
            {
                "step": self.updates,
                f"collect/{key}_frames": len(data),
                f"collect/{key}_seconds": time.perf_counter() - started,
            }
        )
        return data

    def fit(self, updates: int, what: str) -> None:
        """Fit the network on every frame gathered so far."""
        cfg, tcfg = self.cfg, self.tcfg
        fit_cfg = FitConfig(
            updates=updates,
            batch_size=tcfg.batch_size,
            learning_rate=tcfg.learning_rate,
            shift_pad=tcfg.shift_pad,
            jitter=tcfg.jitter,
            action_weight=tcfg.action_weight,
        )
        bar = progress_bar(total=updates, desc=f"{what}: fit", unit="batch", disable=not cfg.progress)
        logged = self.updates

        def tick(i: int, losses: dict[str, float]) -> None:
            bar.update(1)
            if (i + 1) % 500 == 0:
                bar.set_postfix({k: f"{v:.4f}" for k, v in losses.items()})
                self.run.log({"step": logged + i + 1, **{f"loss/{k}": v for k, v in losses.items()}})

        started = time.perf_counter()
        resume, self.resume_fit = self.resume_fit, None
        try:
            fit(
                self.net,
                self.data,
                fit_cfg,
                cfg.seed * 7919 + self.stage,
                tcfg.discrete,
                tick,
                stop=lambda: self.stop.requested,
                resume=resume,
            )
        except FitStoppedError as stopped:
            abandon(bar)
            done = int(stopped.state["done"])
            self.save(self.updates + done, fit_state=stopped.state)
            raise self.stopped(f"in {what} after batch {done} of {updates}") from None
        bar.close()
        self.updates += updates
        self.run.log(
            {"step": self.updates, f"fit/{what.replace(' ', '')}_seconds": time.perf_counter() - started}
        )

    def finish_stage(self, started: float) -> None:
        """Evaluate on the held-out training seeds, then checkpoint."""
        self.stage += 1
        self.last = self.evaluate()
        self.run.log(
            {
                "step": self.updates,
                **{f"eval/{k}": v for k, v in self.last.items()},
                "train/seconds": time.perf_counter() - started,
            }
        )
        self.save(self.updates)

    def save(self, step: int, fit_state: dict[str, Any] | None = None) -> None:
        """A checkpoint after the finished stages (and within the stage whose fit stopped)."""
        agent_state = {"net": self.net.state_dict(), "stage": self.stage, "round_nets": self.round_nets}
        if self.arguments.get("network") == "heatmaps":  # what the weights were made for
            agent_state["perception"] = {k: self.arguments[k] for k in PERCEPTION_KEYS}
        if fit_state is not None:
            agent_state["fit"] = fit_state
        payload = {
            "config": {"schema_version": SCHEMA_VERSION, **self.cfg.to_json()},
            "agent_state": agent_state,
            "step": step,
            "episodes": 0,
        }
        self.run.save(payload, step, self.cfg.keep_checkpoints)

    def stopped(self, where: str) -> RunStoppedError:
        """The error a stop by signal ends the run with: where it stopped, how it goes on."""
        signum = self.stop.signum or signal.SIGTERM
        latest = self.run.latest if self.run.latest.exists() else None
        kept = f"checkpoint {latest} kept" if latest else "no checkpoint yet"
        return RunStoppedError(
            signum,
            f"stopped by {signal.Signals(signum).name} {where}; {kept}; continue with --resume",
        )

    def evaluated(self) -> tuple[str, ...]:
        """The policies evaluated after a stage: the keypoints network's student and
        modular policy, or every policy of a heatmaps network."""
        offered = policies_of(self.cfg.to_json()["transfer"])
        return offered if self.tcfg.network == "heatmaps" else offered[:2]

    @torch.no_grad()
    def evaluate(self) -> dict[str, float]:
        """Success of the student and of the modular policy on the held-out training seeds."""
        from reach.runs.policy import transfer_policy

        cfg = self.cfg
        env = make_env(cfg.task, **cfg.env_kwargs())
        out = {}
        try:
            seeds = range(EVAL_SEED_BASE, EVAL_SEED_BASE + cfg.eval_episodes)
            for kind in self.evaluated():
                act = transfer_policy(self.net, cfg.to_json(), kind)
                summary = success_summary(rollout(env, act, seeds))
                out.update({f"{kind}_{k}": v for k, v in summary.items()})
        finally:
            env.close()
        self.net.eval()
        return out


def train_transfer(cfg: TrainConfig) -> dict[str, Any]:
    """``reach train --agent transfer``: validate, open the run directory, run the stages."""
    cfg.validate()
    with writing(cfg, Distillation) as distillation:
        return distillation.train()
