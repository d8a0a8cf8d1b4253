"""A checkpoint whose greedy network is the mean of a run's last K periodic checkpoints.

    python scripts/average_checkpoints.py RUN_DIR K OUT.pt
    reach eval RUN_DIR --checkpoint OUT.pt --domains sim --episodes 100 --seed 0

The screen behind ``--dqn.ema-tau`` (BENCHMARKS.md, "Averaged weights"): it takes the last
K ``step_*.pt`` files of a DQN run, averages the online network's floating-point tensors
over them and writes the newest checkpoint with that network in place of its own (the
target net, optimiser and counters are the newest one's), so ``reach eval`` scores the
averaged weights' greedy policy. In a run trained with ``--dqn.ema-tau`` the mean also
replaces the averaged weights that ``reach eval`` acts with, so K = 1 scores the newest
checkpoint's online weights.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reach.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from reach.train import RunDir


def average_last(run: Path, k: int) -> tuple[dict, list[Path]]:
    """The newest checkpoint's payload with its online net replaced by the mean of the last ``k``."""
    paths = RunDir(run).periodic()
    if k < 1 or k > len(paths):
        raise CheckpointError(f"K must be 1 to {len(paths)} (the periodic checkpoints in {run}), got {k}")
    states = [load_checkpoint(p) for p in paths[-k:]]
    newest = states[-1]
    if "q" not in newest.get("agent_state", {}):
        raise CheckpointError(f"{paths[-1]} is not a DQN checkpoint (no online network 'q')")
    q = newest["agent_state"]["q"]
    for name, tensor in q.items():
        if tensor.is_floating_point():
            q[name] = sum(s["agent_state"]["q"][name] for s in states) / k
    if "q_ema" in newest["agent_state"]:  # what the greedy policy of an --dqn.ema-tau run acts with
        newest["agent_state"]["q_ema"] = {name: t.clone() for name, t in q.items()}
    return newest, paths[-k:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="run directory (DQN)")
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
