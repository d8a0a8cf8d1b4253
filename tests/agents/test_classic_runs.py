"""Tier 3: short classic runs improve; the command writes its outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reach.agents.reinforce import Reinforce, ReinforceConfig
from reach.agents.tabular import QLearning, TabularConfig
from reach.classic import ClassicConfig, greedy_maze_runs, run, train_reinforce
from reach.cli import main
from reach.sim.maze import MazeEnv


def test_short_maze_training_improves_greedy_success() -> None:
    env = MazeEnv("report")
    env.reset(seed=0)
    agent = QLearning(16, 4, TabularConfig(learning_rate=0.5), np.random.default_rng(0))
    before = greedy_maze_runs(MazeEnv("report", max_steps=50), agent, 10)
    from reach.classic import train_tabular

    train_tabular(env, agent, 300, progress=False)
    after = greedy_maze_runs(env, agent, 10)
    assert after["heaven_rate"] == 1.0 and after["shortest_path_rate"] == 1.0
    assert before["heaven_rate"] < 1.0


def test_short_reinforce_run_improves() -> None:
    agent = Reinforce(4, 2, ReinforceConfig(learning_rate=0.01), seed=0)
    returns = train_reinforce("cartpole", agent, 120, seed=0, progress=False)
    assert np.mean(returns[-20:]) > 1.5 * np.mean(returns[:20])


def test_classic_cli_compares_agents_and_records(tmp_path: Path) -> None:
    out = tmp_path / "maze"
    args = [
        "classic",
        "maze",
        "--agent",
        "all",
        "--episodes",
        "300",
        "--learning-rate",
        "0.5",
        "--eval-episodes",
        "3",
        "--record",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    comparison = json.loads((out / "comparison.json").read_text())
    assert set(comparison["mean_hell_distance"]) == {"q", "sarsa", "sarsa-lambda"}
    for agent in ("q", "sarsa", "sarsa-lambda"):
        summary = json.loads((out / agent / "summary.json").read_text())
        assert summary["eval"]["heaven_rate"] == 1.0
        assert (out / agent / "learning_curve.png").stat().st_size > 1000
        assert (out / agent / "eval.rrd").stat().st_size > 1000


def test_classic_refuses_bad_combinations(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["classic", "maze", "--agent", "reinforce", "--out", str(tmp_path / "x")]) == 2
    assert "maze takes q, sarsa, sarsa-lambda" in capsys.readouterr().err
    assert main(["classic", "cartpole", "--agent", "q", "--out", str(tmp_path / "y")]) == 2
    assert main(["classic", "maze", "--layout", "spiral", "--out", str(tmp_path / "z")]) == 2
    assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="episodes"):
        run(ClassicConfig(problem="maze", episodes=0, out=tmp_path / "w"))
