"""Ship a trained run (DQN, DDPG or transfer) as a pretrained policy: ``reach/pretrained/NAME/``.

The folder is a run directory reach's readers accept (config.json, checkpoints/latest.pt,
the run's evaluation lines of metrics.jsonl) with ``pretrained.json`` beside it. The
checkpoint keeps the policy's weights and drops what only training needs: optimiser
moments become a fresh optimiser's empty state, and each target network is stored as the
online one (the same tensors, saved once); a transfer run keeps its perception network and
drops the DAgger rounds' networks. What acts greedily is unchanged, which the script checks
by acting on frames of the run's own domain before it writes anything. The recorded figure
is the eval JSON's success on the run's own domain, or on ``--domain``.

    python scripts/export_pretrained.py RUN NAME --recipe dqn-sim --eval EVAL.json
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from reach.io import atomic_write_json, atomic_write_text
from reach.pretrained import ROOT
from reach.runs.checkpoint import load_checkpoint, load_into, save_checkpoint
from reach.runs.config import agent_of_run, env_kwargs_from
from reach.runs.rollout import greedy, rollout
from reach.runs.rundir import RunDir, migrate
from reach.sim import make_env
from reach.training.recipes import BOOKKEEPING, RECIPES, parse_recipe

TARGETS = {"q_target": "q", "critic_target": "critic"}


def slim_state(state: dict, fresh: dict) -> dict:
    """``state`` with optimiser states from ``fresh`` and targets sharing the online nets."""
    out = dict(state)
    for key in state:
        if key == "optimizer" or key.endswith("_opt"):
            out[key] = fresh[key]
    for target, online in TARGETS.items():
        if target in out:
            out[target] = out[online]
    return out


def greedy_actions(agent, env, episodes: int = 3) -> np.ndarray:
    """Every greedy action of a few seeded episodes."""
    return greedy_actions_of(greedy(agent), env, episodes)


def slim_rl(config: dict, checkpoint: dict, run: RunDir) -> dict:
    """A DQN or DDPG run's agent state without optimiser moments or separate targets,
    checked to act as the run does on frames of its own domain."""
    env = make_env(config["task"], **env_kwargs_from(config, config["domain"]))
    agent = agent_of_run(config, env)
    load_into(agent, checkpoint["agent_state"], run.latest)
    slim = slim_state(agent.state_dict(), agent_of_run(config, env).state_dict())
    check = agent_of_run(config, env)
    load_into(check, slim, "slim")
    if not np.array_equal(greedy_actions(agent, env), greedy_actions(check, env)):
        sys.exit("export_pretrained: the slim checkpoint acts differently; nothing written")
    return slim


def slim_transfer(config: dict, checkpoint: dict, run: RunDir) -> dict:
    """A transfer run's agent state: its perception network and what it was made for (the
    DAgger rounds' networks dropped), checked to act as the run does in its own domain."""
    from reach.runs import policy as policies

    state = checkpoint["agent_state"]
    slim = {k: v for k, v in state.items() if k != "round_nets"} | {"round_nets": []}
    env = make_env(config["task"], **env_kwargs_from(config, config["domain"]))
    actions = []
    for agent_state in (state, slim):
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "latest.pt"
            save_checkpoint({**checkpoint, "agent_state": agent_state}, path)
            policies._AGENTS.clear()  # one network per checkpoint path: load each afresh
            act = policies.policy_for(str(run.root), str(path), config, env)
            actions.append(greedy_actions_of(act, env))
    if not np.array_equal(*actions):
        sys.exit("export_pretrained: the slim checkpoint acts differently; nothing written")
    return slim


def greedy_actions_of(act, env, episodes: int = 3) -> np.ndarray:
    """Every action of ``act`` in a few seeded episodes."""
    acts: list[np.ndarray] = []

    def logged(obs, info):
        action = act(obs, info)
        acts.append(np.asarray(action, dtype=np.float64).ravel())
        return action

    rollout(env, logged, range(123, 123 + episodes))
    return np.concatenate(acts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("name")
    parser.add_argument("--recipe", required=True, choices=sorted(RECIPES))
    parser.add_argument(
        "--eval", type=Path, required=True, help="reach eval JSON of the run's latest checkpoint"
    )
    parser.add_argument(
        "--domain", help="the eval JSON's domain whose success is recorded (default: the run's own)"
    )
    parser.add_argument("--overrides", default="", help="options the run added to the recipe, as typed")
    parser.add_argument("--root", type=Path, default=ROOT, help="folder of the shipped policies")
    args = parser.parse_args()

    run = RunDir(args.run)
    config = migrate(json.loads(run.config.read_text()), run.config)
    if config["agent"] not in ("dqn", "ddpg", "transfer"):
        sys.exit("export_pretrained: only DQN, DDPG and transfer runs")
    checkpoint = load_checkpoint(run.latest)
    evaluation = json.loads(args.eval.read_text())
    if evaluation["checkpoint_step"] != checkpoint["step"]:
        sys.exit(f"export_pretrained: {args.eval} is not of latest.pt (step {checkpoint['step']})")
    domain = args.domain or config["domain"]
    if domain not in evaluation["domains"]:
        sys.exit(f"export_pretrained: {args.eval} has no domain {domain!r}")
    given = ["--out", str(args.run), "--seed", str(config["seed"]), *shlex.split(args.overrides)]
    trained = parse_recipe(args.recipe, given)
    expected = {k: v for k, v in migrate(trained.to_json(), run.config).items() if k not in BOOKKEEPING}
    differ = sorted(k for k, v in expected.items() if config.get(k) != v)
    if differ:
        sys.exit(f"export_pretrained: not recipe {args.recipe} with {args.overrides!r}: {', '.join(differ)}")
    torch.set_num_threads(1)
    slim = (slim_transfer if config["agent"] == "transfer" else slim_rl)(config, checkpoint, run)

    out = args.root / args.name
    if out.exists():
        shutil.rmtree(out)
    (out / "checkpoints").mkdir(parents=True)
    atomic_write_json(out / "config.json", config)
    save_checkpoint({**checkpoint, "agent_state": slim}, out / "checkpoints" / "latest.pt")
    evals = [r for r in run.read_metrics() if any(k.startswith("eval/") for k in r)]
    atomic_write_text(out / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in evals))
    recipe = RECIPES[args.recipe]
    scored = evaluation["domains"][domain]
    meta = {
        "about": recipe.about,
        "recipe": recipe.name,
        "command": " ".join(["reach", "train", recipe.name, *given]),
        "step": checkpoint["step"],
        "recorded": {
            "domain": domain,
            "success_rate": scored["success_rate"],
            "ci95": scored["ci95"],
            "episodes": evaluation["episodes"],
            "seed": evaluation["seed"],
        },
    }
    atomic_write_json(out / "pretrained.json", meta)
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    print(f"wrote {out} ({size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
