"""``reach classic``: the seed report's baselines, trained and evaluated in one command.

- ``maze`` with ``q``, ``sarsa`` or ``sarsa-lambda`` (tabular, :mod:`reach.agents.tabular`)
- ``cartpole`` (CartPole-v1) and ``mountaincar`` (MountainCar-v0) with ``reinforce``

Writes to ``--out``: ``summary.json`` (configuration, training curve statistics, greedy
evaluation), ``learning_curve.png`` and, with ``--record``, ``eval.rrd``.
"""

from __future__ import annotations

import dataclasses
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch
import tyro

from reach.agents.reinforce import Reinforce, ReinforceConfig
from reach.agents.tabular import TABULAR, TabularAgent, TabularConfig
from reach.io import atomic_write_bytes, atomic_write_json
from reach.progress import progress_bar
from reach.recording import recording
from reach.runs.rollout import rollout
from reach.sim.maze import LAYOUTS, MazeEnv

Problem = Literal["maze", "cartpole", "mountaincar"]
AGENTS: dict[str, tuple[str, ...]] = {
    "maze": ("q", "sarsa", "sarsa-lambda"),
    "cartpole": ("reinforce",),
    "mountaincar": ("reinforce",),
}
DEFAULT_EPISODES = {"maze": 3000, "cartpole": 1000, "mountaincar": 300}
DEFAULT_EVAL = {"maze": 20, "cartpole": 100, "mountaincar": 20}
# The report's discounts (CartPole 0.99, MountainCar 0.995); learning rates 0.005, not
# the report's 0.02: at 0.01 and above both policies collapsed after learning (measured);
# MountainCar's rate also decays to 5% over training, without which 2 of 3 seeds fell back.
REINFORCE_PRESETS = {
    "cartpole": ReinforceConfig(learning_rate=0.005, gamma=0.99),
    "mountaincar": ReinforceConfig(learning_rate=0.005, gamma=0.995, lr_final_fraction=0.05),
}
MOUNTAINCAR_STEP_CAP = 200_000
"""MountainCar runs without its 200-step limit (the report uses ``env.unwrapped``); a
training episode is still cut at this many steps so a stuck policy cannot hang a run."""


@dataclass(frozen=True)
class ClassicConfig:
    """Train a seed-report baseline, then evaluate it (maze: greedy; REINFORCE: see --eval-policy)."""

    problem: tyro.conf.Positional[Problem]
    """maze, cartpole or mountaincar."""
    agent: str | None = None
    """maze: q, sarsa, sarsa-lambda or all (the three on the same seed, compared); cartpole,
    mountaincar: reinforce. Default: q for the maze."""
    episodes: int | None = None
    """Training episodes (default: maze 3000, cartpole 1000, mountaincar 300)."""
    seed: int = 0
    """Seed of the agent, the env and the evaluation."""
    out: Path | None = None
    """Output folder (default: runs/classic/PROBLEM-AGENT-sSEED)."""
    layout: str = "report"
    """Maze layout: report (the report's 4x4) or cliff (4x10, hells along the bottom)."""
    eval_episodes: int | None = None
    """Greedy evaluation episodes (default: maze 20, cartpole 100, mountaincar 20)."""
    record: bool = False
    """Also write eval.rrd, a rerun recording of the evaluation episodes."""
    eval_policy: Literal["sample", "greedy"] = "sample"
    """REINFORCE evaluation: sample the learned stochastic policy (what REINFORCE optimises),
    or take its most likely action. The maze is always evaluated greedily."""
    learning_rate: float | None = None
    """Override the learning rate (maze 0.01; REINFORCE 0.005)."""
    gamma: float | None = None
    """Override the discount (maze 0.9; REINFORCE 0.99 cartpole, 0.995 mountaincar)."""
    epsilon: float | None = None
    """Maze: probability of the greedy action while training (default 0.9)."""
    trace: Literal["accumulating", "replacing"] = "replacing"
    """Sarsa(lambda) eligibility traces."""
    trace_decay: float = 0.9
    """Sarsa(lambda): lambda."""

    def resolved(self) -> ClassicConfig:
        """Fill defaults and refuse bad combinations with a clear message."""
        if self.problem not in AGENTS:
            raise ValueError(f"problem: one of {', '.join(AGENTS)}, got {self.problem!r}")
        agent = self.agent or AGENTS[self.problem][0]
        if agent not in AGENTS[self.problem] and not (self.problem == "maze" and agent == "all"):
            raise ValueError(f"agent: {self.problem} takes {', '.join(AGENTS[self.problem])}, got {agent!r}")
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout: one of {', '.join(LAYOUTS)}, got {self.layout!r}")
        episodes = self.episodes if self.episodes is not None else DEFAULT_EPISODES[self.problem]
        evals = self.eval_episodes if self.eval_episodes is not None else DEFAULT_EVAL[self.problem]
        if episodes < 1 or evals < 1:
            raise ValueError("episodes and eval_episodes must be at least 1")
        out = self.out or Path("runs/classic") / f"{self.problem}-{agent}-s{self.seed}"
        return dataclasses.replace(self, agent=agent, episodes=episodes, eval_episodes=evals, out=out)


def _tabular_config(cfg: ClassicConfig) -> TabularConfig:
    base = TabularConfig(trace=cfg.trace, trace_decay=cfg.trace_decay)
    changes = {
        k: v
        for k, v in (
            ("learning_rate", cfg.learning_rate),
            ("gamma", cfg.gamma),
            ("epsilon", cfg.epsilon),
        )
        if v is not None
    }
    out = dataclasses.replace(base, **changes)
    out.validate()
    return out


def _reinforce_config(cfg: ClassicConfig) -> ReinforceConfig:
    changes = {k: v for k, v in (("learning_rate", cfg.learning_rate), ("gamma", cfg.gamma)) if v is not None}
    out = dataclasses.replace(REINFORCE_PRESETS[cfg.problem], **changes)
    out.validate()
    return out


def train_tabular(env: MazeEnv, agent: TabularAgent, episodes: int, progress: bool = True) -> list[float]:
    """Run ``episodes`` training episodes; returns each episode's return."""
    returns = []
    bar = progress_bar(range(episodes), desc="train maze", unit="ep", disable=not progress)
    for _ in bar:
        agent.start_episode()
        s, _ = env.reset()
        a = agent.act(s)
        total, done = 0.0, False
        while not done:
            s2, r, terminated, truncated, _ = env.step(a)
            a2 = agent.act(s2)
            agent.update(s, a, r, s2, a2, terminated)
            total += r
            s, a = s2, a2
            done = terminated or truncated
        returns.append(total)
        if len(returns) % 100 == 0:
            bar.set_postfix(mean_return_100=f"{np.mean(returns[-100:]):.2f}")
    return returns


def greedy_maze_runs(env: MazeEnv, agent: TabularAgent, runs: int, rec: Any | None = None) -> dict[str, Any]:
    """Greedy episodes (random tie-breaking differs run to run) and the paths they take."""
    layout = env.layout
    shortest = _shortest_safe_path(layout)
    paths: list[list[tuple[int, int]]] = [[] for _ in range(runs)]
    totals = [0.0] * runs

    def visit(run: int, step: int, s: Any, info: dict[str, Any], action: Any, reward: float | None) -> None:
        paths[run].append(env.cell_of(s))
        totals[run] += reward or 0.0
        if rec is not None:
            _log_frame(rec, run, step, env.render(), totals[run])

    episodes = rollout(env, lambda s, info: agent.act(s, eval_mode=True), [None] * runs, on_step=visit)
    results = [
        {"return": e.total, "steps": e.steps, "path": path, "heaven": path[-1] == layout.heaven}
        for e, path in zip(episodes, paths, strict=True)
    ]
    inner = [cell for r in results for cell in r["path"][1:-1]]
    distances = [env.hell_distance(c) for c in inner] or [0]
    return {
        "runs": runs,
        "heaven_rate": float(np.mean([r["heaven"] for r in results])),
        "shortest_path_rate": float(np.mean([r["heaven"] and r["steps"] == shortest for r in results])),
        "shortest_safe_path_length": shortest,
        "path_length_mean": float(np.mean([r["steps"] for r in results])),
        "mean_hell_distance": float(np.mean(distances)),
        "min_hell_distance": int(np.min(distances)),
        "example_path": [list(c) for c in results[0]["path"]],
    }


def _shortest_safe_path(layout: Any) -> int:
    """Breadth-first search from start to heaven avoiding hells (moves into walls wasted)."""
    from collections import deque

    seen = {layout.start: 0}
    queue = deque([layout.start])
    while queue:
        cell = queue.popleft()
        if cell == layout.heaven:
            return seen[cell]
        for dx, dy in ((0, -1), (0, 1), (-1, 0), (1, 0)):
            nxt = (cell[0] + dx, cell[1] + dy)
            if (
                0 <= nxt[0] < layout.width
                and 0 <= nxt[1] < layout.height
                and nxt not in layout.hells
                and nxt not in seen
            ):
                seen[nxt] = seen[cell] + 1
                queue.append(nxt)
    return -1


def _make_gym(problem: str, render: bool) -> gym.Env:
    mode = "rgb_array" if render else None
    if problem == "cartpole":
        return gym.make("CartPole-v1", render_mode=mode)
    # The report removes the time limit with env.unwrapped; the step cap is ours.
    return gym.make("MountainCar-v0", render_mode=mode).unwrapped


def _episode_cap(problem: str) -> int:
    return 500 if problem == "cartpole" else MOUNTAINCAR_STEP_CAP


def train_reinforce(
    problem: str, agent: Reinforce, episodes: int, seed: int, progress: bool = True
) -> list[float]:
    """Train on whole episodes; returns each training episode's return."""
    env = _make_gym(problem, render=False)
    env.reset(seed=seed)
    cap = _episode_cap(problem)
    returns: list[float] = []
    bar = progress_bar(range(episodes), desc=f"train {problem}", unit="ep", disable=not progress)
    for episode in bar:
        agent.set_progress(episode / episodes)
        obs, _ = env.reset()
        observations, actions, rewards = [], [], []
        for _ in range(cap):
            a = agent.act(obs)
            observations.append(obs)
            actions.append(a)
            obs, r, terminated, truncated, _ = env.step(a)
            rewards.append(r)
            if terminated or truncated:
                break
        agent.update(np.array(observations), np.array(actions), np.array(rewards))
        returns.append(float(np.sum(rewards)))
        bar.set_postfix(ret=f"{returns[-1]:.0f}", mean_10=f"{np.mean(returns[-10:]):.0f}")
    env.close()
    return returns


EVAL_STEP_CAP = 10_000
"""Evaluation episodes stop here (MountainCar has no time limit in this setting)."""


def eval_reinforce(
    problem: str, agent: Reinforce, episodes: int, seed: int, rec: Any | None = None, greedy: bool = False
) -> dict[str, Any]:
    """Evaluation episodes on fresh seeds, sampling the policy (or argmax when ``greedy``)."""
    env = _make_gym(problem, render=rec is not None)
    cap = min(_episode_cap(problem), EVAL_STEP_CAP)
    totals = [0.0] * episodes

    def visit(i: int, t: int, obs: Any, info: dict[str, Any], action: Any, reward: float | None) -> None:
        totals[i] += reward or 0.0
        if rec is not None and t % 2 == 0:
            _log_frame(rec, i, t, env.render(), totals[i])

    act = lambda obs, info: agent.act(obs, eval_mode=greedy)  # noqa: E731
    runs = rollout(env, act, [seed + 10_000 + i for i in range(episodes)], max_steps=cap, on_step=visit)
    returns = [e.total for e in runs]
    reached = [e.terminated for e in runs]
    env.close()
    return {
        "episodes": episodes,
        "policy": "greedy" if greedy else "sample",
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "return_min": float(np.min(returns)),
        # MountainCar terminates at the goal; CartPole terminates when the pole falls.
        "goal_rate" if problem == "mountaincar" else "failure_rate": float(np.mean(reached)),
        "returns": returns,
    }


def _log_frame(rec: Any, episode: int, step: int, frame: np.ndarray | None, total: float) -> None:
    import rerun as rr

    rec.set_time("episode", sequence=episode)
    rec.set_time("step", sequence=step)
    if frame is not None:
        rec.log("env/frame", rr.Image(frame).compress(jpeg_quality=80))
    rec.log("env/return_so_far", rr.Scalars(total))


def _plot_curve(returns: list[float], title: str) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    r = np.asarray(returns)
    ax.plot(r, color="0.75", lw=0.8, label="episode return")
    window = max(1, min(100, len(r) // 10))
    if len(r) >= window:
        smooth = np.convolve(r, np.ones(window) / window, mode="valid")
        ax.plot(np.arange(window - 1, len(r)), smooth, color="C0", lw=1.6, label=f"mean of {window}")
    ax.set_xlabel("episode")
    ax.set_ylabel("return")
    ax.set_title(title)
    ax.legend(loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def compare_maze(cfg: ClassicConfig, progress: bool = True) -> dict[str, Any]:
    """Run q, sarsa and sarsa-lambda on the same layout and seed; compare their paths."""
    assert cfg.out is not None
    results = {
        agent: run(dataclasses.replace(cfg, agent=agent, out=cfg.out / agent), progress)
        for agent in AGENTS["maze"]
    }
    distance = {a: r["eval"]["mean_hell_distance"] for a, r in results.items()}
    comparison = {
        "layout": cfg.layout,
        "seed": cfg.seed,
        "mean_hell_distance": distance,
        "path_length_mean": {a: r["eval"]["path_length_mean"] for a, r in results.items()},
        "heaven_rate": {a: r["eval"]["heaven_rate"] for a, r in results.items()},
        "sarsa_further_from_hells_than_q": distance["sarsa"] > distance["q"],
        "sarsa_lambda_further_from_hells_than_q": distance["sarsa-lambda"] > distance["q"],
    }
    atomic_write_json(cfg.out / "comparison.json", comparison)
    print(
        f"\ncomparison on {cfg.layout}, seed {cfg.seed}: mean distance to a hell "
        + ", ".join(f"{a} {d:.2f}" for a, d in distance.items())
    )
    return comparison


def run(cfg: ClassicConfig, progress: bool = True) -> dict[str, Any]:
    """Train, evaluate, write summary.json, learning_curve.png (and eval.rrd)."""
    cfg = cfg.resolved()
    if cfg.agent == "all":
        return compare_maze(cfg, progress)
    assert cfg.out is not None and cfg.episodes is not None and cfg.eval_episodes is not None
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    start = time.perf_counter()
    rec_path = cfg.out / "eval.rrd"
    if cfg.problem == "maze":
        agent_cfg = _tabular_config(cfg)
        env = MazeEnv(cfg.layout, render_mode="rgb_array" if cfg.record else None)
        env.reset(seed=cfg.seed)
        agent = TABULAR[cfg.agent](
            env.observation_space.n, env.action_space.n, agent_cfg, np.random.default_rng(cfg.seed)
        )
        returns = train_tabular(env, agent, cfg.episodes, progress)
        evaluate = lambda rec: greedy_maze_runs(env, agent, cfg.eval_episodes, rec)  # noqa: E731
        extra: dict[str, Any] = {"layout": cfg.layout, "q_table": agent.q.round(4).tolist()}
    else:
        agent_cfg = _reinforce_config(cfg)
        torch.set_num_threads(1)  # a 32-unit MLP: more threads only add hand-off cost
        probe = _make_gym(cfg.problem, render=False)
        space = probe.observation_space
        agent = Reinforce(space.shape[0], probe.action_space.n, agent_cfg, cfg.seed, space.low, space.high)
        probe.close()
        returns = train_reinforce(cfg.problem, agent, cfg.episodes, cfg.seed, progress)
        greedy = cfg.eval_policy == "greedy"
        evaluate = lambda rec: eval_reinforce(cfg.problem, agent, cfg.eval_episodes, cfg.seed, rec, greedy)  # noqa: E731
        extra = {"step_cap": _episode_cap(cfg.problem)}
    train_s = time.perf_counter() - start
    if cfg.record:
        with recording(rec_path, f"reach-classic-{cfg.problem}") as rec:
            evaluation = evaluate(rec)
    else:
        evaluation = evaluate(None)
    summary = {
        "problem": cfg.problem,
        "agent": cfg.agent,
        "seed": cfg.seed,
        "config": json.loads(json.dumps(dataclasses.asdict(cfg), default=str)),
        "agent_config": dataclasses.asdict(agent_cfg),
        "train": {
            "episodes": cfg.episodes,
            "return_mean_last_100": float(np.mean(returns[-100:])),
            "return_mean_first_100": float(np.mean(returns[:100])),
            "wall_s": round(train_s, 2),
        },
        "eval": evaluation,
        **extra,
    }
    atomic_write_bytes(
        cfg.out / "learning_curve.png",
        _plot_curve(returns, f"{cfg.problem} / {cfg.agent} (seed {cfg.seed})"),
    )
    atomic_write_json(cfg.out / "summary.json", summary)
    _print_summary(summary, cfg)
    return summary


def _print_summary(summary: dict[str, Any], cfg: ClassicConfig) -> None:
    ev = summary["eval"]
    wall = summary["train"]["wall_s"]
    print(f"\n{cfg.problem} / {cfg.agent}, seed {cfg.seed}: {cfg.episodes} training episodes in {wall} s")
    if cfg.problem == "maze":
        print(
            f"  greedy runs: {ev['runs']}, heaven {ev['heaven_rate']:.0%}, "
            f"shortest path {ev['shortest_path_rate']:.0%} (length {ev['shortest_safe_path_length']}), "
            f"mean path {ev['path_length_mean']:.1f}, "
            f"mean distance to a hell {ev['mean_hell_distance']:.2f} (min {ev['min_hell_distance']})"
        )
        print(f"  example path: {ev['example_path']}")
    else:
        key = "goal_rate" if cfg.problem == "mountaincar" else "failure_rate"
        print(
            f"  eval ({ev['policy']} policy): {ev['episodes']} episodes, "
            f"return {ev['return_mean']:.1f} +- {ev['return_std']:.1f}, {key} {ev[key]:.0%}"
        )
    print(f"  wrote {cfg.out}/summary.json, learning_curve.png" + (", eval.rrd" if cfg.record else ""))
