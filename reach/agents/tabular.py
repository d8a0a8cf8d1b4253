"""Tabular Q-learning, Sarsa and Sarsa(lambda) on a NumPy table, as in the seed report.

States are enumerated up front (the env's ``Discrete`` space): the report grows a
DataFrame as states are discovered, which gives the same values (an unseen state's row is
zero either way) at a far higher cost per step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np


@dataclass(frozen=True)
class TabularConfig:
    """Hyperparameters of the tabular learners (defaults: the report's)."""

    learning_rate: float = 0.01
    """Step size alpha."""
    gamma: float = 0.9
    """Discount."""
    epsilon: float = 0.9
    """Probability of the greedy action (the report's "0.9 greedy"); otherwise uniform."""
    trace_decay: float = 0.9
    """Sarsa(lambda): lambda."""
    trace: Literal["accumulating", "replacing"] = "replacing"
    """Sarsa(lambda): eligibility trace kind."""

    def validate(self) -> None:
        """Refuse out-of-range values, naming the field."""
        if not 0 < self.learning_rate <= 1:
            raise ValueError(f"learning_rate: in (0, 1], got {self.learning_rate}")
        for name in ("gamma", "epsilon", "trace_decay"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}: in [0, 1], got {getattr(self, name)}")
        if self.trace not in ("accumulating", "replacing"):
            raise ValueError(f"trace: accumulating or replacing, got {self.trace!r}")


class TabularAgent:
    """Shared parts: the table and epsilon-greedy action choice with random tie-breaking."""

    def __init__(self, n_states: int, n_actions: int, cfg: TabularConfig, rng: np.random.Generator):
        cfg.validate()
        self.cfg = cfg
        self.q = np.zeros((n_states, n_actions))
        self.rng = rng

    def greedy(self, state: int) -> int:
        """An action of highest value; ties broken uniformly at random."""
        row = self.q[state]
        best = np.flatnonzero(row == row.max())
        return int(best[0] if len(best) == 1 else self.rng.choice(best))

    def act(self, state: int, eval_mode: bool = False) -> int:
        """Greedy with probability ``epsilon`` (always when ``eval_mode``), else uniform."""
        if eval_mode or self.rng.random() < self.cfg.epsilon:
            return self.greedy(state)
        return int(self.rng.integers(self.q.shape[1]))

    def start_episode(self) -> None:
        """Reset per-episode state (traces)."""


class QLearning(TabularAgent):
    """Off-policy TD control: ``Q(s,a) += alpha * (r + gamma * max_a' Q(s',a') - Q(s,a))``."""

    def update(self, s: int, a: int, r: float, s2: int, a2: int | None, terminal: bool) -> dict[str, float]:
        """One transition; ``a2`` is unused (off-policy). Returns the TD error."""
        target = r if terminal else r + self.cfg.gamma * self.q[s2].max()
        delta = target - self.q[s, a]
        self.q[s, a] += self.cfg.learning_rate * delta
        return {"td_error": float(delta)}


class Sarsa(TabularAgent):
    """On-policy TD control: ``Q(s,a) += alpha * (r + gamma * Q(s',a') - Q(s,a))``."""

    def update(self, s: int, a: int, r: float, s2: int, a2: int | None, terminal: bool) -> dict[str, float]:
        """One transition with the next action actually taken."""
        target = r if terminal else r + self.cfg.gamma * self.q[s2, a2]
        delta = target - self.q[s, a]
        self.q[s, a] += self.cfg.learning_rate * delta
        return {"td_error": float(delta)}


class SarsaLambda(TabularAgent):
    """Sarsa with eligibility traces (accumulating or replacing), backward view."""

    def __init__(self, n_states: int, n_actions: int, cfg: TabularConfig, rng: np.random.Generator):
        super().__init__(n_states, n_actions, cfg, rng)
        self.trace = np.zeros_like(self.q)

    def start_episode(self) -> None:
        """Traces do not carry across episodes."""
        self.trace[:] = 0.0

    def update(self, s: int, a: int, r: float, s2: int, a2: int | None, terminal: bool) -> dict[str, float]:
        """Raise the trace of ``(s, a)``, move every pair by its trace, then decay traces."""
        target = r if terminal else r + self.cfg.gamma * self.q[s2, a2]
        delta = target - self.q[s, a]
        if self.cfg.trace == "accumulating":
            self.trace[s, a] += 1.0
        else:  # replacing: the state's other actions lose their trace (the report's choice)
            self.trace[s, :] = 0.0
            self.trace[s, a] = 1.0
        self.q += self.cfg.learning_rate * delta * self.trace
        self.trace *= self.cfg.gamma * self.cfg.trace_decay
        return {"td_error": float(delta)}


TABULAR = {"q": QLearning, "sarsa": Sarsa, "sarsa-lambda": SarsaLambda}
