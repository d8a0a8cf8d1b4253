"""The teacher of a transfer run, resolved from ``--transfer.teacher``: the scripted planner
(``oracle``) or a run of this project's own trained on state observations."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from reach.agents.teachers import make_teacher

TeacherAct = Callable[[np.ndarray], np.ndarray]
"""A teacher as the pipeline calls it: state vectors ``(B, 2n + 4)`` to actions."""

_LOADED: dict[tuple[str, str, str], TeacherAct] = {}


def load_teacher(spec: str, task: str, action_mode: str) -> TeacherAct:
    """The teacher ``spec`` names for ``task`` and ``action_mode``, refused clearly when it
    does not fit (another task, observations that are not states, another action set)."""
    key = (spec, task, action_mode)
    if key in _LOADED:
        return _LOADED[key]
    from reach.sim import get_task
    from reach.sim.task import ArmTaskConfig

    config = get_task(task).config
    if not isinstance(config, ArmTaskConfig):
        raise ValueError(f"transfer: teachers see the arm's state; {task!r} is not an arm task")
    if spec == "oracle":
        act = make_teacher(config, action_mode).act
    else:
        act = _state_agent(Path(spec), task, action_mode)
    _LOADED[key] = act
    return act


def _state_agent(run: Path, task: str, action_mode: str) -> TeacherAct:
    import gymnasium as gym
    import torch

    from reach.runs.config import RL_AGENTS, env_kwargs_from
    from reach.runs.policy import load_agent
    from reach.runs.rundir import RunDir
    from reach.sim import make_env

    config = RunDir(run).read_config()
    if config.get("agent") not in RL_AGENTS:
        raise ValueError(
            f"transfer.teacher: {run} is a {config.get('agent')!r} run, "
            f"not an RL one ({', '.join(RL_AGENTS)})"
        )
    if config.get("obs_mode") != "state":
        raise ValueError(
            f"transfer.teacher: {run} was trained on {config.get('obs_mode')}; a teacher sees states"
        )
    if config.get("task") != task:
        raise ValueError(f"transfer.teacher: {run} was trained on {config.get('task')!r}, not {task!r}")
    mode = env_kwargs_from(config, "sim")["action_mode"]
    if mode != action_mode:
        raise ValueError(
            f"transfer.teacher: {run} acts with {mode} actions; this run needs {action_mode} ones"
        )
    env = make_env(task, **env_kwargs_from(config, "sim"))
    try:
        agent = load_agent(str(run), str(RunDir(run).latest), config, env)
    finally:
        env.close()
    assert isinstance(env.observation_space, gym.spaces.Box)

    @torch.no_grad()
    def act(states: np.ndarray) -> np.ndarray:
        return agent.act(np.atleast_2d(np.asarray(states, dtype=np.float32)), eval_mode=True)

    return act
