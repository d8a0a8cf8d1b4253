"""Tier 3: SAC's behaviour preserved, beside the four runs of ``test_golden.py``. A short
seeded run (its first updates, the temperature's too) gives the metrics and weights recorded
in ``tests/agents/golden_sac.json`` (written by ``python tests/agents/test_golden_sac.py``
when the agent was added), within the same tolerances."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from tests.agents.test_golden import TIMING, _close, _close_weights

GOLDEN = Path(__file__).with_name("golden_sac.json")


def run_golden_sac(root: Path) -> dict[str, Any]:
    """Train the golden SAC run in ``root``; its metrics and a summary of its weights."""
    import torch

    from reach.agents.sac import SACConfig
    from reach.runs.checkpoint import load_checkpoint
    from reach.training import TrainConfig, train

    cfg = TrainConfig(
        out=root / "sac",
        agent="sac",
        steps=240,
        image_size=40,
        eval_every=120,
        eval_episodes=2,
        checkpoint_every=120,
        sample_frames=0,
        progress=False,
        reward="progress",
        pretrain_workers=1,
        sac=SACConfig(learning_starts=60, buffer_size=500, batch_size=8, feature_dim=16, hidden=32),
    )
    train(cfg)
    records = [json.loads(line) for line in (cfg.out / "metrics.jsonl").read_text().splitlines()]
    metrics = [{k: v for k, v in r.items() if k not in TIMING} for r in records]
    state = load_checkpoint(cfg.out / "checkpoints" / "latest.pt")["agent_state"]
    weights = {
        "log_alpha": [
            float(state["log_alpha"].double().sum()),
            float(state["log_alpha"].double().abs().sum()),
        ]
    }
    for net, tensors in state.items():
        if isinstance(tensors, dict) and all(isinstance(t, torch.Tensor) for t in tensors.values()):
            for key, t in tensors.items():
                if t.is_floating_point():
                    weights[f"{net}.{key}"] = [float(t.double().sum()), float(t.double().abs().sum())]
    return {"metrics": metrics, "weights": weights}


def test_a_seeded_sac_run_gives_the_recorded_metrics_and_weights(tmp_path: Path) -> None:
    recorded = json.loads(GOLDEN.read_text())
    got = run_golden_sac(tmp_path)
    _close(got["metrics"], recorded["metrics"], "sac.metrics")
    _close_weights(got["weights"], recorded["weights"], "sac.weights")


if __name__ == "__main__":
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import reach  # noqa: F401

    with tempfile.TemporaryDirectory() as tmp:
        out = run_golden_sac(Path(tmp))
    GOLDEN.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
