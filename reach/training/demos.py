"""Planner demonstrations in the replay memory (``reach train --demo-fraction``).

In a share of the training episodes the scripted planner of :mod:`reach.agents.teachers`
acts on the arm's true state instead of the agent, and its transitions go into the replay
memory as the agent's do: DQfD's demonstrations (Hester et al. 2018), gathered online
alongside the agent's own episodes rather than before them. The agent still learns from and
acts on images only; only which actions fill the replay changes. The planner's episodes
show the long way round a joint limit and the last fine steps onto the target, the
episodes epsilon-greedy exploration finds slowest.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reach.agents.teachers import make_teacher, state_of_info
from reach.sim.task import ArmTaskConfig

DEMO_STREAM = 0x64656D6F
"""Seeds the demonstrations' own random stream, so the loop's other draws are unchanged."""


class Demonstrations:
    """Which envs' episodes the planner acts in, and its actions for them."""

    def __init__(
        self, task: ArmTaskConfig, action_mode: str, fraction: float, num_envs: int, seed: int, step: int
    ) -> None:
        self.teacher = make_teacher(task, action_mode)
        self.fraction = fraction
        self.rng = np.random.default_rng([DEMO_STREAM, seed, step])
        self.active = self.rng.random(num_envs) < fraction
        self.states: np.ndarray | None = None

    def observe(self, info: dict[str, Any]) -> None:
        """Keep the true states the envs are in now (their last reset's or step's info)."""
        self.states = state_of_info(info)

    def actions(self, actions: np.ndarray) -> np.ndarray:
        """``actions`` with the planner's in the envs whose episode is a demonstration."""
        demo = np.flatnonzero(self.active)
        if not len(demo):
            return actions
        assert self.states is not None, "observe() the envs before acting"
        actions = np.array(actions, copy=True)
        for e in demo:
            actions[e] = self.teacher.act_one(self.states[e])
        return actions

    def episode_ended(self, e: int) -> None:
        """Draw whether env ``e``'s next episode is a demonstration."""
        self.active[e] = self.rng.random() < self.fraction

    def state(self) -> dict[str, Any]:
        """What the exact resume keeps (the states go with the arrays)."""
        return {"active": self.active.tolist(), "rng": self.rng.bit_generator.state}

    def load(self, state: dict[str, Any], states: np.ndarray) -> None:
        """Continue from :meth:`state` and the saved true states."""
        self.active = np.array(state["active"], dtype=np.bool_)
        self.rng.bit_generator.state = state["rng"]
        self.states = np.asarray(states, dtype=np.float32)
