"""A trained run's greedy policy, built from its configuration and a checkpoint, once per
process (evaluation workers play many chunks of episodes with it).

RL runs (DQN, DDPG) have one policy. A transfer run has three (``student``, ``modular``,
``modular-readings``: :mod:`reach.agents.transfer`); each of them also reports its
perception error along the episodes (:class:`PerceptionProbe`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from reach.runs.checkpoint import load_checkpoint, load_into
from reach.runs.rollout import Act, greedy

_AGENTS: dict[str, Any] = {}


def load_agent(run: str, checkpoint: str, config: dict[str, Any], env: gym.Env) -> Any:
    """The RL agent of ``run``'s (migrated) ``config`` with ``checkpoint``'s weights, for
    ``env``'s spaces, on the CPU with one torch thread (evaluation results do not depend on
    the machine's thread count)."""
    key = f"{run}|{checkpoint}"
    if key not in _AGENTS:
        import torch

        from reach.runs.config import agent_of_run

        torch.set_num_threads(1)
        state = load_checkpoint(Path(checkpoint))
        agent = agent_of_run(config, env)
        load_into(agent, state["agent_state"], checkpoint)
        _AGENTS[key] = agent
    return _AGENTS[key]


def default_policy(config: dict[str, Any]) -> str:
    """The policy ``reach eval`` scores when none is named."""
    if config["agent"] != "transfer":
        return "greedy"
    from reach.agents.transfer import policies_of

    return policies_of(config["transfer"])[0]


def check_policy(config: dict[str, Any], policy: str | None) -> str:
    """``policy`` (or the run's default) if the run offers it, else a clear refusal."""
    from reach.agents.transfer import policies_of

    offered = policies_of(config["transfer"]) if config["agent"] == "transfer" else ("greedy",)
    chosen = policy or default_policy(config)
    if chosen not in offered:
        raise ValueError(f"policy: a {config['agent']} run offers {', '.join(offered)}; got {chosen!r}")
    return chosen


def policy_for(
    run: str, checkpoint: str, config: dict[str, Any], env: gym.Env, policy: str | None = None
) -> Act:
    """The greedy policy ``policy`` (default: the run's own) of ``run``'s ``checkpoint``."""
    chosen = check_policy(config, policy)
    if config["agent"] != "transfer":
        return greedy(load_agent(run, checkpoint, config, env))
    key = f"{run}|{checkpoint}|net"
    if key not in _AGENTS:
        import torch

        from reach.agents.student import build_network
        from reach.agents.transfer import network_arguments
        from reach.runs.config import agent_config_from, task_joints

        torch.set_num_threads(1)
        arguments = network_arguments(
            config["image_size"], task_joints(config["task"]), agent_config_from(config)
        )
        net = build_network(arguments)
        saved = load_checkpoint(Path(checkpoint))["agent_state"]
        check_perception(saved.get("perception"), arguments, checkpoint)
        load_into(net, saved.get("net"), checkpoint)
        _AGENTS[key] = net
    return transfer_policy(_AGENTS[key], config, chosen)


def check_perception(saved: dict[str, Any] | None, arguments: dict[str, Any], path: str) -> None:
    """Refuse, in one line, a perception checkpoint made for another image size, task (joint
    count) or conditioning: their weights may have the same shapes and still be wrong."""
    if arguments.get("network") != "heatmaps":
        return
    from reach.agents.transfer import PERCEPTION_KEYS
    from reach.runs.checkpoint import CheckpointError

    saved = saved or {}
    diffs = [
        f"{k} {saved.get(k)!r}, not {arguments[k]!r}" for k in PERCEPTION_KEYS if saved.get(k) != arguments[k]
    ]
    if diffs:
        raise CheckpointError(
            f"checkpoint {path} is a perception network for another set-up: {'; '.join(diffs)}"
        )


def transfer_policy(net: Any, config: dict[str, Any], policy: str) -> Act:
    """The ``policy`` of a transfer run's network (see the module)."""
    from reach.agents.modular import ModularPolicy
    from reach.agents.perception import arm_radius, target_depth_ratio
    from reach.agents.student import StudentPolicy
    from reach.runs.config import action_mode_of
    from reach.runs.teachers import load_teacher
    from reach.sim import get_task

    if policy == "student":
        return StudentPolicy(net, config["transfer"]["actions"] == "discrete")
    teacher = load_teacher(config["transfer"]["teacher"], config["task"], action_mode_of(config))
    task = get_task(config["task"]).config
    ratio = target_depth_ratio(config["task"])
    readings = policy.startswith("modular-readings")
    fusion = "maps" if policy == "modular-readings-maps" else "median"
    return ModularPolicy(
        net,
        teacher,
        task.link_lengths,
        ratio,
        readings=readings,
        fusion=fusion,
        consensus=arm_radius(config["task"]) if readings else None,
    )


class PerceptionProbe:
    """The error of a policy's perception along its episodes, per episode: the fingertip's
    and the target's keypoints against where the episode's camera shows them (pixels of the
    observation), and the same in metres at their depth."""

    def __init__(self, env: gym.Env, act: Act) -> None:
        self.env, self.act = env, act
        self.episodes: list[dict[str, list[float]]] = []

    def on_step(
        self, episode: int, step: int, obs: Any, info: dict[str, Any], action: Any, reward: Any
    ) -> None:
        """Start a new episode's record at its reset."""
        if step == 0:
            self.episodes.append({k: [] for k in ("fingertip_m", "target_m", "fingertip_px", "target_px")})

    def __call__(self, obs: Any, info: dict[str, Any]) -> Any:
        action = self.act(obs, info)
        keypoints = getattr(self.act, "last_keypoints", None)
        if keypoints is not None and self.episodes:
            self._score(np.asarray(keypoints))
        return action

    def _score(self, keypoints: np.ndarray) -> None:
        from reach.sim.model import CAMERA
        from reach.vision.synthetic import PinholeCamera, keypoint_pixels

        physics = self.env.unwrapped.physics
        size = self.env.unwrapped.image_size
        camera = PinholeCamera(physics.model, physics.data, CAMERA, size, size)
        n = physics.n_joints
        true = keypoint_pixels(self.env)
        depth_points = (
            physics.data.site_xpos[physics._fingertip],
            physics.data.geom_xpos[physics._target_geom],
        )
        record = self.episodes[-1]
        for name, i, point in (("fingertip", n, depth_points[0]), ("target", n + 1, depth_points[1])):
            px = float(np.linalg.norm(keypoints[i] - true[i]))
            record[f"{name}_px"].append(px)
            record[f"{name}_m"].append(px / camera.pixel_radius(1.0, point))

    def episode_means(self) -> list[dict[str, float]]:
        """Each episode's mean errors (empty for an episode without estimates)."""
        return [{k: float(np.mean(v)) for k, v in e.items() if v} for e in self.episodes]
