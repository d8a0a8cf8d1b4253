"""Shared parts of the benchmarks: machine description, timing, interleaved rounds."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import statistics
import time
from collections.abc import Callable


def machine() -> dict[str, object]:
    """Cores, CPU model, GL backend and date of this run, for BENCHMARKS.md."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cores": os.cpu_count(),
        "cpu": cpu,
        "gpu": False,
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
        "date": _dt.date.today().isoformat(),
    }


def rate(fn: Callable[[], int]) -> float:
    """Run ``fn`` (returns the number of steps it made) and return steps per second."""
    start = time.perf_counter()
    steps = fn()
    return steps / (time.perf_counter() - start)


def median_of_rounds(results: dict[str, list[float]]) -> dict[str, float]:
    """Median of each subject's interleaved rounds."""
    return {key: statistics.median(values) for key, values in results.items()}
