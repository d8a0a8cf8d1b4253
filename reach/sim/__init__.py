"""Physics, task, gymnasium envs, task registry and offscreen rendering.

Nothing here imports ``mujoco`` at package import: ``reach/__init__.py`` chooses the GL
backend first (see :mod:`reach.sim.gl`).
"""

from __future__ import annotations

import gymnasium

from reach.sim.registry import TASKS, get_task, task_names

__all__ = ["TASKS", "get_task", "make_env", "register_envs", "task_names"]


def register_envs() -> None:
    """Register every task under the ``reach/`` gymnasium namespace (idempotent)."""
    for spec in TASKS.values():
        if spec.gym_id in gymnasium.registry:
            continue
        entry = "reach.sim.dmc:DMCReacherEnv" if spec.name.startswith("dmc-") else "reach.sim.env:ReachEnv"
        gymnasium.register(id=spec.gym_id, entry_point=entry, kwargs={"task": spec.name})
    if "reach/Maze-v0" not in gymnasium.registry:
        gymnasium.register(id="reach/Maze-v0", entry_point="reach.sim.maze:MazeEnv")


def make_env(task: str, **kwargs: object) -> gymnasium.Env:
    """Create the env of a registered task, e.g. ``make_env("reach-3dof", obs_mode="state")``.

    ``frame_stack=k`` (pixels only) stacks the last ``k`` frames on the channel axis
    (:func:`reach.sim.stack.stack_frames`); every other argument goes to the env.
    """
    from reach.sim.stack import make_stacked

    return make_stacked(get_task(task).gym_id, kwargs)
