"""Tier 1: tabular update rules and REINFORCE's returns against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from reach.agents.reinforce import ReinforceConfig, normalized_returns
from reach.agents.tabular import QLearning, Sarsa, SarsaLambda, TabularConfig

CFG = TabularConfig(learning_rate=0.1, gamma=0.9, epsilon=0.9, trace_decay=0.8)


def _agent(cls: type, cfg: TabularConfig = CFG) -> QLearning:
    agent = cls(3, 2, cfg, np.random.default_rng(0))
    agent.q[1] = [0.5, 1.0]
    return agent


def test_q_learning_uses_the_max() -> None:
    agent = _agent(QLearning)
    out = agent.update(0, 1, 0.5, 1, 0, terminal=False)
    assert agent.q[0, 1] == pytest.approx(0.1 * (0.5 + 0.9 * 1.0))
    assert out["td_error"] == pytest.approx(1.4)


def test_sarsa_uses_the_next_action_taken() -> None:
    agent = _agent(Sarsa)
    agent.update(0, 1, 0.5, 1, 0, terminal=False)
    assert agent.q[0, 1] == pytest.approx(0.1 * (0.5 + 0.9 * 0.5))


def test_terminal_target_is_the_reward() -> None:
    for cls in (QLearning, Sarsa, SarsaLambda):
        agent = _agent(cls)
        agent.update(0, 0, -1.0, 1, 1, terminal=True)
        assert agent.q[0, 0] == pytest.approx(-0.1)


def test_sarsa_lambda_replacing_traces_two_steps() -> None:
    agent = _agent(
        SarsaLambda, TabularConfig(learning_rate=0.1, gamma=0.9, trace_decay=0.8, trace="replacing")
    )
    agent.start_episode()
    # step 1: (0, 0) -> r 0 -> (1, 1): delta = 0 + 0.9 * 1.0 - 0 = 0.9
    agent.update(0, 0, 0.0, 1, 1, terminal=False)
    assert agent.q[0, 0] == pytest.approx(0.09)
    assert agent.trace[0, 0] == pytest.approx(0.72)  # 1 * gamma * lambda
    # step 2: (1, 1) -> r 1 -> terminal: delta = 1 - 1.0 = 0; no change anywhere
    agent.update(1, 1, 1.0, 2, 0, terminal=True)
    assert agent.q[1, 1] == pytest.approx(1.0) and agent.q[0, 0] == pytest.approx(0.09)
    # step 3 (same episode): revisit state 0 with action 1: replacing clears (0, 0)
    agent.update(0, 1, 1.0, 2, 0, terminal=True)
    assert agent.trace[0, 0] == 0.0
    assert agent.q[0, 1] == pytest.approx(0.1)


def test_sarsa_lambda_accumulating_traces_add_up() -> None:
    agent = _agent(
        SarsaLambda,
        TabularConfig(learning_rate=0.1, gamma=0.9, trace_decay=0.8, trace="accumulating"),
    )
    agent.start_episode()
    agent.update(0, 0, 0.0, 0, 0, terminal=False)  # delta = 0 (all of row 0 is 0)
    agent.update(0, 0, 0.0, 0, 0, terminal=False)
    assert agent.trace[0, 0] == pytest.approx((0.72 + 1.0) * 0.72)
    agent.start_episode()
    assert not agent.trace.any()


def test_greedy_breaks_ties_at_random_and_epsilon_explores() -> None:
    agent = QLearning(1, 4, TabularConfig(epsilon=1.0), np.random.default_rng(0))
    assert {agent.act(0, eval_mode=True) for _ in range(200)} == {0, 1, 2, 3}
    agent.q[0] = [0, 0, 1, 0]
    assert {agent.act(0) for _ in range(100)} == {2}
    explorer = QLearning(1, 4, TabularConfig(epsilon=0.0), np.random.default_rng(0))
    explorer.q[0] = [0, 0, 1, 0]
    counts = np.bincount([explorer.act(0) for _ in range(4000)], minlength=4)
    assert counts.min() > 850  # uniform when never greedy


@pytest.mark.parametrize(("field", "value"), [("learning_rate", 0.0), ("gamma", 1.5), ("epsilon", -0.1)])
def test_bad_tabular_config_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        QLearning(2, 2, TabularConfig(**{field: value}), np.random.default_rng(0))


def test_normalized_returns_hand_computed() -> None:
    out = normalized_returns([1.0, 1.0, 1.0], gamma=0.5)
    g = np.array([1.75, 1.5, 1.0])
    np.testing.assert_allclose(out, (g - g.mean()) / g.std())
    assert out.mean() == pytest.approx(0.0, abs=1e-12) and out.std() == pytest.approx(1.0)
    np.testing.assert_allclose(normalized_returns([0.0, 0.0], gamma=0.9), [0.0, 0.0])


def test_bad_reinforce_config() -> None:
    with pytest.raises(ValueError, match="learning_rate"):
        ReinforceConfig(learning_rate=-1.0).validate()
