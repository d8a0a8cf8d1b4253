"""``reach bench train`` passes its options to our training run (the speed itself is a benchmark)."""

from __future__ import annotations

from dataclasses import replace

import pytest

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


def test_rounds_report_medians_and_each_ratio(monkeypatch, tmp_path, capsys):
    ours = iter([100.0, 300.0, 200.0])
    sb3 = iter([100.0, 100.0, 200.0])
    monkeypatch.setattr(bench_train, "_ours", lambda cfg: {"steps_per_s": next(ours), "replay_bytes": 1.0})
    monkeypatch.setattr(bench_train, "_sb3", lambda cfg: {"steps_per_s": next(sb3), "replay_bytes": 4.0e9})
    cfg = replace(BenchTrainConfig(), rounds=3, buffer_size=1000, json_out=tmp_path / "b.json")
    result = bench_train.run(cfg)
    assert result["rounds_steps_per_s"] == {"reach": [100.0, 300.0, 200.0], "sb3": [100.0, 100.0, 200.0]}
    assert result["speed_ratio_rounds"] == [1.0, 3.0, 1.0]
    assert result["speed_ratio"] == 1.0  # median of the ratios, not the ratio of medians (2.0)
    assert result["reach"]["steps_per_s"] == 200.0 and result["sb3"]["steps_per_s"] == 100.0
    assert (tmp_path / "b.json").is_file()
    assert "round 3" in capsys.readouterr().out


def test_zero_rounds_refused():
    with pytest.raises(ValueError, match="rounds"):
        bench_train.run(replace(BenchTrainConfig(), rounds=0))
