"""A checkpoint whose greedy policy is the mean of a run's last K periodic checkpoints.

    python scripts/average_checkpoints.py RUN_DIR K OUT.pt
    reach eval RUN_DIR --checkpoint OUT.pt --domains sim --episodes 100 --seed 0

The screen behind ``--dqn.ema-tau`` (BENCHMARKS.md, "Averaged weights"): it takes the last
K ``step_*.pt`` files of a run, averages the floating-point tensors of the networks the
greedy policy uses (DQN: the online network; DDPG: the encoder and the actor) over them
and writes the newest checkpoint with those in place of its own (target nets, critic,
optimisers and counters are the newest one's), so ``reach eval`` scores the averaged
weights' greedy policy. In a run trained with ``--dqn.ema-tau`` or ``--ddpg.ema-tau`` the
mean also replaces the averaged weights that ``reach eval`` acts with, so K = 1 scores the
newest checkpoint's online weights.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reach.runs.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from reach.runs.rundir import RunDir

# Per agent: the networks the greedy policy acts with, and the key of their averaged copy.
GREEDY = {"dqn": (("q",), "q_ema"), "ddpg": (("encoder", "actor"), "policy_ema")}


def _agent_of(agent_state: dict, path: Path) -> str:
    for agent, (parts, _) in GREEDY.items():
        if all(part in agent_state for part in parts):
            return agent
    raise CheckpointError(f"{path} is neither a DQN nor a DDPG checkpoint (no 'q', no 'encoder' and 'actor')")


def average_last(run: Path, k: int) -> tuple[dict, list[Path]]:
    """The newest checkpoint's payload with its greedy networks replaced by the mean of the last ``k``."""
    paths = RunDir(run).periodic()
    if k < 1 or k > len(paths):
        raise CheckpointError(f"K must be 1 to {len(paths)} (the periodic checkpoints in {run}), got {k}")
    states = [load_checkpoint(p) for p in paths[-k:]]
    newest = states[-1].get("agent_state", {})
    parts, ema = GREEDY[_agent_of(newest, paths[-1])]
    for part in parts:
        for name, tensor in newest[part].items():
            if tensor.is_floating_point():
                newest[part][name] = sum(s["agent_state"][part][name] for s in states) / k
    if ema in newest:  # what the greedy policy of an --*.ema-tau run acts with
        prefix = len(parts) > 1  # DDPG's averaged copy is a ModuleDict of the parts
        newest[ema] = {
            (f"{part}.{name}" if prefix else name): t.clone()
            for part in parts
            for name, t in newest[part].items()
        }
    return states[-1], paths[-k:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="run directory (DQN or DDPG)")
    parser.add_argument("k", type=int, help="how many of the newest periodic checkpoints to average")
    parser.add_argument("out", type=Path, help="checkpoint file to write (refused if it exists)")
    args = parser.parse_args(argv)
    if args.out.exists():
        print(f"error: {args.out} exists; choose another path", file=sys.stderr)
        return 2
    try:
        payload, used = average_last(args.run, args.k)
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    save_checkpoint(payload, args.out)
    print(f"wrote {args.out}: mean of {used[0].name} .. {used[-1].name} ({len(used)} checkpoints)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
