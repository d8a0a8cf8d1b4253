"""Tier 1: the soak benchmark's figures on known samples, and its memory reading."""

from __future__ import annotations

import os

import pytest

from reach.bench.soak import summarise, tree_rss_mb


def test_growth_after_the_replay_fills_is_fitted_per_hour() -> None:
    samples = [{"t": 0.0, "step": 0, "rss_mb": 500.0}, {"t": 1800.0, "step": 50_000, "rss_mb": 1500.0}]
    # after the fill (step 100k) memory grows 10 MB per half hour
    samples += [
        {"t": 3600.0 + 1800 * i, "step": 100_000 + 50_000 * i, "rss_mb": 2000.0 + 10 * i} for i in range(5)
    ]
    summary = summarise(samples, fill_step=100_000)
    assert summary["growth_mb_per_hour_after_fill"] == pytest.approx(20.0)
    assert summary["rss_at_fill_mb"] == 2000.0 and summary["rss_end_mb"] == 2040.0
    assert summary["hours_after_fill"] == pytest.approx(2.0) and summary["peak_rss_mb"] == 2040.0
    rates = summary["steps_per_s_by_quarter"]
    assert len(rates) == 4 and all(r == pytest.approx(50_000 / 1800) for r in rates[1:])


def test_a_run_that_never_fills_its_replay_reports_no_growth() -> None:
    samples = [{"t": float(t), "step": 10 * t, "rss_mb": 100.0 + t} for t in range(6)]
    summary = summarise(samples, fill_step=10**6)
    assert "growth_mb_per_hour_after_fill" not in summary and summary["last_step"] == 50


def test_tree_memory_counts_this_process() -> None:
    assert 10 < tree_rss_mb(os.getpid()) < 100_000
    assert tree_rss_mb(2**22 + 12345) == 0.0  # no such process


def test_an_agent_that_is_not_an_rl_agent_is_refused_before_any_run(tmp_path) -> None:
    from reach.bench.soak import BenchSoakConfig, run

    with pytest.raises(ValueError, match="one of dqn, ddpg, sac, not 'ppo'"):
        run(BenchSoakConfig(out=tmp_path / "soak", agent="ppo"))
    assert not (tmp_path / "soak").exists()
