"""Resume: which checkpoint a run continues from, refused unless it was trained with the same
settings, and the ``--exact-resume`` state (replay memory, env episodes, loop counters).

``--resume`` restores the step count, networks, optimisers, exploration schedule and RNG
state from ``checkpoints/latest.pt`` and drops metrics lines past it, so no step is logged
twice. Without ``--exact-resume`` the replay memory is not checkpointed (a 100k-frame
buffer of 64x64 images is 1.2 GB): it refills for ``learning_starts`` steps and the envs
start new episodes. With it, the replay memory, every env's episode state and the loop's
counters are saved too (``checkpoints/exact_N.npz``, plain arrays loaded without pickle),
and a resumed run is step for step the run that was not interrupted. A larger ``--steps``
on resume continues the run to the new total (DQN's exploration keeps the schedule it
started with); any other change of setting is refused by name.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
import torch

from reach.agents.replay import ReplayBuffer
from reach.recording import viewer_url
from reach.runs.checkpoint import CheckpointError, check_compatible
from reach.runs.config import AGENT_KEYS, RL_AGENTS, TrainConfig
from reach.runs.rundir import RunDir, removed_flags
from reach.sim.vector import get_env_states

T = TypeVar("T")


def check_agent_hyperparameters(saved: dict[str, Any], current: dict[str, Any], path: Path) -> None:
    """Refuse to resume with other agent hyperparameters than the (migrated) checkpoint's.

    Flags left out on the command line take today's defaults, which may differ from those
    the run was started with; continuing silently with them would change the learner.
    """
    agent = current["agent"]
    before = saved.get(agent, {})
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
    run.require_resumable()
    run.read_config()  # a damaged config.json is named, as every reader of the run names it
    if run.latest.exists():
        source, state = run.newest_good()
        saved = state["config"]
    else:
        # Killed before its first checkpoint (during the supervised start, say): nothing
        # to continue from, so the run starts again, with the configuration it had.
        source, state = run.config, None
        saved = run.read_config()
    if saved.get("removed"):
        raise CheckpointError(
            f"{source} was trained with {removed_flags(saved['removed'])}, which this reach no longer has; "
            "it can be evaluated and recorded, not resumed"
        )
    current = cfg.to_json()
    if saved.get("recipe") and saved["recipe"] != current.get("recipe"):
        raise CheckpointError(
            f"{source} was started from recipe {saved['recipe']}: resume it with "
            f"reach train {saved['recipe']} --out {cfg.out} --resume (and the options it was given)"
        )
    if longer_run(saved, current):
        print(f"reach train: continuing {cfg.out} from its {saved['steps']:,} steps to {cfg.steps:,}")
        current = {**current, "steps": saved["steps"]}
    check_compatible(saved, current, AGENT_KEYS, source)
    check_agent_hyperparameters(saved, current, source)
    return state


def longer_run(saved: dict[str, Any], current: dict[str, Any]) -> bool:
    """Whether ``current`` continues the RL run ``saved`` to a larger total of steps (as
    SB3's ``learn(..., reset_num_timesteps=False)``): the one change of a run's settings that
    a resume accepts; a transfer run's length is its updates and rounds, not steps."""
    return (
        current["agent"] in RL_AGENTS
        and isinstance(saved.get("steps"), int)
        and current["steps"] > saved["steps"]
    )


@contextlib.contextmanager
def writing(
    cfg: TrainConfig, build: Callable[[TrainConfig, RunDir, dict[str, Any] | None], T]
) -> Iterator[T]:
    """The run of ``cfg`` opened to write (:func:`prepare_run`), ``build(cfg, run, state)``
    made under it (a start that fails leaves nothing: :meth:`RunDir.discard_on_failed_start`),
    streaming to ``--connect``'s viewer when asked; the lock and stream end with the block."""
    url = viewer_url(cfg.connect)
    run, state = prepare_run(cfg)
    try:
        with run.discard_on_failed_start(cfg.resume):
            built = build(cfg, run, state)
        run.stream(url)
        yield built
    finally:
        run.release()


def prepare_run(cfg: TrainConfig) -> tuple[RunDir, dict[str, Any] | None]:
    """Open the run directory to write, holding its lock (released by the caller with
    :meth:`RunDir.release`, or by the kernel when the process ends): the checkpoint to
    resume from, or refuse to overwrite a run without --resume."""
    run = RunDir(cfg.out)
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    if cfg.resume:
        run.require_resumable()
    if not cfg.resume and run.started:
        raise FileExistsError(
            f"out: {cfg.out} already holds a run; pass --resume to continue it or choose another --out"
        )
    run.acquire()
    try:
        return run, _open(cfg, run)
    except BaseException:
        run.release()
        raise


def _open(cfg: TrainConfig, run: RunDir) -> dict[str, Any] | None:
    """The state to resume from, read under the lock (``None``: start at step 0)."""
    if cfg.resume:
        state = resume_state(cfg)
        if state is None:
            print(f"reach train: {cfg.out} has no checkpoint yet; starting it again from step 0")
            run.truncate_metrics(-1)
        return state
    if run.started:  # another process started it while this one took the lock
        raise FileExistsError(
            f"out: {cfg.out} already holds a run; pass --resume to continue it or choose another --out"
        )
    return None


def is_finished(cfg: TrainConfig, state: dict[str, Any] | None = None) -> bool:
    """Whether ``cfg.out`` holds a run trained to the end of ``cfg``: to ``steps`` for the RL
    agents, through its last DAgger round for a transfer run. ``state``: the checkpoint it
    resumes from when the caller has it (else the newest whole one is read)."""
    run = RunDir(cfg.out)
    if state is None:
        if not run.latest.is_file():
            return False
        _, state = run.newest_good()
    if cfg.agent == "transfer":
        return int(state["agent_state"]["stage"]) >= 1 + cfg.transfer.dagger_rounds
    return int(state["step"]) >= cfg.steps


def exact_state(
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


def load_exact(run: RunDir, step: int) -> dict[str, Any] | None:
    """The ``--exact-resume`` state of ``step`` (``None``, said in one line, when there is none)."""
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
