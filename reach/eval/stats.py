"""Statistics of evaluation results, from SciPy rather than hand-rolled formulas."""

from __future__ import annotations

import numpy as np
from scipy import stats


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate."""
    if trials < 1:
        raise ValueError("trials must be at least 1")
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(
        confidence_level=confidence, method="wilson"
    )
    return float(ci.low), float(ci.high)


def mean_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float]:
    """Student-t interval of the mean of ``values`` (the point itself for fewer than two)."""
    x = np.asarray(values, dtype=np.float64)
    mean = float(x.mean())
    if x.size < 2:
        return mean, mean
    half = float(stats.t.ppf(0.5 + confidence / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return mean - half, mean + half


def paired_difference(
    a: np.ndarray, b: np.ndarray, seed: int, confidence: float = 0.95
) -> dict[str, float | list]:
    """Mean of ``a - b`` over paired episodes, with a seeded percentile-bootstrap interval."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError("paired samples must be two equal-length 1-D arrays")
    diff = a - b
    mean = float(diff.mean())
    if np.all(diff == diff[0]):  # no spread: the interval is the point
        return {"mean": mean, "ci95": [mean, mean]}
    res = stats.bootstrap(
        (diff,),
        np.mean,
        confidence_level=confidence,
        n_resamples=2000,
        method="percentile",
        random_state=np.random.default_rng(seed),
    )
    return {"mean": mean, "ci95": [float(res.confidence_interval.low), float(res.confidence_interval.high)]}


def paired_records(a: list[dict], b: list[dict], seed: int) -> dict[str, dict[str, float | list]]:
    """Success and final distance of two lists of per-episode records (the same episodes, in
    order), A minus B, each with :func:`paired_difference`'s interval."""
    return {
        key: paired_difference(
            np.array([r[field] for r in a], dtype=float), np.array([r[field] for r in b], dtype=float), seed
        )
        for key, field in (("success_rate", "success"), ("final_distance", "final_distance"))
    }
