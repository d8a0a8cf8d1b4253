"""Tier 3: behaviour preserved. Short seeded runs of each agent give the metrics and weights
recorded in ``tests/agents/golden.json`` (written by ``python tests/agents/test_golden.py``
from the code as it stood before the training package was reorganised).

Values are compared with a relative tolerance, not byte for byte: another CPU may pick other
float kernels (AVX-512 against AVX2), which moves sums in their last bits. The runs keep
exploration mostly random so that such bits cannot flip a greedy action and fork the run.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest

GOLDEN = Path(__file__).with_name("golden.json")
TIMING = ("train/steps_per_s", "pretrain/render_s", "pretrain/seconds")
"""Metrics that measure time, not behaviour: never compared."""

RUNS: dict[str, dict[str, Any]] = {
    "dqn": {"agent": "dqn", "dqn": {"aux_weight": 1.0}},
    "dqn-pretrain": {
        "agent": "dqn",
        "dqn": {"aux_weight": 1.0, "pretrain_episodes": 6, "pretrain_updates": 20, "aux_links": True},
    },
    "ddpg": {"agent": "ddpg", "ddpg": {}},
    "ddpg-keypoints-aux": {"agent": "ddpg", "ddpg": {"encoder": "keypoints", "aux_weight": 10.0}},
}
"""Each golden run: the agent and its hyperparameters on top of the tiny ones below."""


def run_golden(name: str, root: Path) -> dict[str, Any]:
    """Train the golden run ``name`` in ``root``; its metrics and a summary of its weights."""
    import torch

    from reach.runs.checkpoint import load_checkpoint
    from reach.training import DDPGConfig, DQNConfig, TrainConfig, train

    spec = RUNS[name]
    tiny_dqn = {"learning_starts": 60, "buffer_size": 500, "batch_size": 8, "target_update_interval": 40}
    tiny_dqn |= {"eps_fraction": 1.0, "eps_end": 0.9, "hidden": 32}
    tiny_ddpg = {"learning_starts": 60, "buffer_size": 500, "batch_size": 8, "feature_dim": 16, "hidden": 32}
    cfg = TrainConfig(
        out=root / name,
        agent=spec["agent"],
        steps=240,
        image_size=40,
        eval_every=120,
        eval_episodes=2,
        checkpoint_every=120,
        sample_frames=0,
        progress=False,
        reward="progress",
        pretrain_workers=1,
        dqn=DQNConfig(**{**tiny_dqn, **spec.get("dqn", {})}),
        ddpg=DDPGConfig(**{**tiny_ddpg, **spec.get("ddpg", {})}),
    )
    train(cfg)
    records = [json.loads(line) for line in (cfg.out / "metrics.jsonl").read_text().splitlines()]
    metrics = [{k: v for k, v in r.items() if k not in TIMING} for r in records]
    state = load_checkpoint(cfg.out / "checkpoints" / "latest.pt")["agent_state"]
    weights = {}
    for net, tensors in state.items():
        if isinstance(tensors, dict) and all(isinstance(t, torch.Tensor) for t in tensors.values()):
            for key, t in tensors.items():
                if t.is_floating_point():
                    weights[f"{net}.{key}"] = [float(t.double().sum()), float(t.double().abs().sum())]
    return {"metrics": metrics, "weights": weights}


METRIC_TOLERANCE = 5e-3
"""Relative drift allowed in a metric: several times what another CPU's float kernels move
a 240-step run's metrics; a change of draw order or of an update moves them far more."""


def _close(a: Any, b: Any, where: str) -> None:
    if isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=METRIC_TOLERANCE, abs_tol=2e-5), f"{where}: {a} != {b}"
    elif isinstance(a, dict):
        assert set(a) == set(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            _close(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), f"{where}: {len(a)} items != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


WEIGHT_TOLERANCE = 1e-2
"""Drift allowed in a tensor's sums, relative to its absolute sum: a few hundred updates
carry one CPU's last-bit differences further than a single metric."""


def _close_weights(got: dict[str, list[float]], recorded: dict[str, list[float]], where: str) -> None:
    assert set(got) == set(recorded), f"{where}: tensors {sorted(got)} != {sorted(recorded)}"
    for key, (total, size) in got.items():
        want_total, want_size = recorded[key]
        scale = WEIGHT_TOLERANCE * max(size, want_size) + 1e-6
        assert abs(total - want_total) <= scale, f"{where}.{key} sum: {total} != {want_total}"
        assert abs(size - want_size) <= scale, f"{where}.{key} abs sum: {size} != {want_size}"


@pytest.mark.parametrize("name", list(RUNS))
def test_a_seeded_run_gives_the_recorded_metrics_and_weights(tmp_path: Path, name: str) -> None:
    recorded = json.loads(GOLDEN.read_text())[name]
    got = run_golden(name, tmp_path)
    _close(got["metrics"], recorded["metrics"], f"{name}.metrics")
    _close_weights(got["weights"], recorded["weights"], f"{name}.weights")


if __name__ == "__main__":
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import reach  # noqa: F401

    with tempfile.TemporaryDirectory() as tmp:
        out = {name: run_golden(name, Path(tmp)) for name in RUNS}
    GOLDEN.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
