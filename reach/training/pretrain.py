"""DQN's supervised start (``--dqn.pretrain-episodes``): before the first RL step, frames of
random-action episodes in the training domain are rendered in worker processes and the
encoder and auxiliary head are fitted to the simulator's labels."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from reach.agents.aux import aux_labels, localization_errors
from reach.agents.dqn import DQN
from reach.progress import progress_bar
from reach.runs.config import TrainConfig
from reach.runs.rundir import RunDir
from reach.sim.replay import play_episodes, render_in_workers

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
    plan, infos, _ = play_episodes(
        task, env_kwargs, seeds, frames, lambda _, env: int(rng.integers(int(env.action_space.n)))
    )
    labels = [
        aux_labels({k: np.asarray(v)[None] for k, v in info.items()}, links)[0] for ep in infos for info in ep
    ]
    owner = np.repeat(np.arange(episodes), [len(a) for _, a in plan])
    size = int(env_kwargs["image_size"])
    images = np.empty((len(owner), size, size, 3), dtype=np.uint8)
    workers = workers if episodes >= PRETRAIN_PROCESSES_FROM else 1
    with progress_bar(total=episodes, desc="pretrain: render", unit="ep", disable=not progress) as bar:
        render_in_workers(task, env_kwargs, plan, workers, images, bar.update)
    return images, np.array(labels, dtype=np.float32), owner


PRETRAIN_FRAMES = 15
"""Frames per supervised-start episode (at most): short random-action episodes, so the
rooms vary more than the arm's poses within one."""

PRETRAIN_PROCESSES_FROM = 200
"""Fewer supervised-start episodes than this render in the training process: starting
worker processes (each imports MuJoCo and opens its own GL context) would cost more."""


def pretrain(cfg: TrainConfig, agent: DQN, run: RunDir) -> dict[str, float]:
    """The supervised start of ``dqn.pretrain_episodes``: render, fit, score the held-out
    tenth of the episodes, log ``pretrain/*`` at step 0."""
    dcfg = cfg.dqn
    start = time.perf_counter()
    images, labels, owner = pretrain_data(
        cfg.task,
        cfg.env_kwargs(),
        dcfg.pretrain_episodes,
        PRETRAIN_FRAMES,
        cfg.seed,
        dcfg.aux_links,
        cfg.progress,
        cfg.render_workers(),
    )
    held = owner >= dcfg.pretrain_episodes - dcfg.pretrain_episodes // 10
    scored = bool(held.any() and (~held).any())  # under 10 episodes: all fitted, none scored
    fit = ~held if scored else np.ones(len(owner), dtype=bool)
    rendered = time.perf_counter() - start
    bar = progress_bar(
        total=dcfg.pretrain_updates, desc="pretrain: fit", unit="batch", disable=not cfg.progress
    )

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
