"""``reach bench train`` passes its options to our training run (the speed itself is a benchmark)."""

from __future__ import annotations

from dataclasses import replace

import reach.bench.train as bench_train
from reach.bench.train import BenchTrainConfig


def test_ours_trains_with_the_benchmark_settings(monkeypatch):
    seen = []

    def fake_train(cfg):
        seen.append(cfg)
        return {"train_steps_per_s": 1.0, "replay_bytes": 1}

    monkeypatch.setattr(bench_train, "train", fake_train)
    cfg = replace(BenchTrainConfig(), num_envs=2, batch_size=16, train_freq=2, buffer_size=500, steps=300)
    bench_train._ours(cfg)
    (train_cfg,) = seen
    assert train_cfg.num_envs == 2
    assert train_cfg.steps == 300 and train_cfg.image_size == cfg.image_size
    dqn = train_cfg.dqn
    assert (dqn.batch_size, dqn.train_freq, dqn.buffer_size) == (16, 2, 500)
