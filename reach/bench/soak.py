"""``reach bench soak``: a long training run with its resident memory and step rate sampled.

The run is a plain ``reach train`` in a child process (its env workers included in the
memory figure), so what is measured is what a user's run does. Memory is read from
``/proc`` for the child and all its descendants; the step from the run's own progress
lines. After the replay has filled, resident memory should stay flat: the summary gives its
growth per hour fitted over that span, and the step rate in each quarter of the run.
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reach.bench.common import machine
from reach.io import atomic_write_json
from reach.runs.config import RL_AGENTS

_STEP = re.compile(r"^train: (\d+)/")


@dataclass(frozen=True)
class BenchSoakConfig:
    """A long training run with resident memory and step rate sampled; memory after the replay fills."""

    out: Path
    """Run folder of the soak run (must not exist, or hold an unfinished run of it with --resume)."""
    steps: int = 1_000_000
    """Env steps of the run."""
    seconds: int = 7200
    """Wall-clock limit of the run (its ``--time-limit``); it checkpoints and stops there."""
    buffer_size: int = 100_000
    """Replay capacity; memory is judged from the step it fills."""
    sample_every: float = 30.0
    """Seconds between samples."""
    agent: str = "dqn"
    """Agent of the run: dqn, ddpg or sac (its default settings otherwise)."""
    num_envs: int = 1
    """Parallel envs of the run (more than one: worker processes, counted in the memory)."""
    json_out: Path | None = None
    """Also write the samples and the summary to this JSON file."""


def tree_rss_mb(pid: int) -> float:
    """Resident memory of ``pid`` and every descendant, in MB (``/proc``; 0 once gone)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="utf-8") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        ppid, pages = int(fields[1]), int(fields[21])
        children.setdefault(ppid, []).append(int(entry))
        rss[int(entry)] = pages
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo.extend(children.get(p, []))
    return total * os.sysconf("SC_PAGE_SIZE") / 1e6


def summarise(samples: list[dict[str, float]], fill_step: int) -> dict[str, object]:
    """Memory growth after the replay filled (MB per hour, least squares) and steps/s per
    quarter of the run's wall clock."""
    after = [s for s in samples if s["step"] >= fill_step]
    summary: dict[str, object] = {
        "samples": len(samples),
        "last_step": int(samples[-1]["step"]) if samples else 0,
        "elapsed_s": samples[-1]["t"] if samples else 0.0,
        "fill_step": fill_step,
        "peak_rss_mb": max((s["rss_mb"] for s in samples), default=0.0),
    }
    if len(after) >= 3:
        t = np.array([s["t"] for s in after]) / 3600.0
        rss = np.array([s["rss_mb"] for s in after])
        slope = float(np.polyfit(t, rss, 1)[0]) if t[-1] > t[0] else 0.0
        summary.update(
            rss_at_fill_mb=float(rss[0]),
            rss_end_mb=float(rss[-1]),
            rss_min_after_fill_mb=float(rss.min()),
            rss_max_after_fill_mb=float(rss.max()),
            growth_mb_per_hour_after_fill=slope,
            hours_after_fill=float(t[-1] - t[0]),
        )
    if len(samples) >= 5:
        t_end = samples[-1]["t"]
        rates = []
        for q in range(4):
            lo, hi = t_end * q / 4, t_end * (q + 1) / 4
            span = [s for s in samples if lo <= s["t"] <= hi]
            if len(span) >= 2 and span[-1]["t"] > span[0]["t"]:
                rates.append((span[-1]["step"] - span[0]["step"]) / (span[-1]["t"] - span[0]["t"]))
        summary["steps_per_s_by_quarter"] = rates
    return summary


def _sample_run(cmd: list[str], every: float) -> list[dict[str, float]]:
    """Run ``cmd`` (a ``reach train``), sampling its step (read from its progress lines) and
    the resident memory of its process tree every ``every`` seconds until it ends; refused
    with its last lines when it fails."""
    env = {**os.environ, "REACH_PROGRESS_INTERVAL": str(every / 2)}
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
    step = [0]
    tail: list[str] = []

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            match = _STEP.match(line)
            if match:
                step[0] = int(match.group(1))
            else:
                tail[:] = ([*tail, line.rstrip()])[-20:]

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    samples: list[dict[str, float]] = []
    while proc.poll() is None:
        rss = tree_rss_mb(proc.pid)
        samples.append({"t": round(time.monotonic() - start, 1), "step": step[0], "rss_mb": round(rss, 1)})
        last = samples[-1]
        print(f"  {last['t']:8.0f} s  step {last['step']:>9,}  rss {last['rss_mb']:8.1f} MB", flush=True)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=every)
    reader.join(timeout=5)
    if proc.returncode != 0:
        raise ValueError(f"the soak run exited {proc.returncode}: {' | '.join(tail[-3:])}")
    return samples


def _print_summary(result: dict[str, Any], buffer_size: int) -> None:
    m, summary = result["machine"], result["summary"]
    print(f"\nreach bench soak | {m['cores']} cores, {m['cpu']}, {m['date']}")
    steps, seconds, peak = summary["last_step"], summary["elapsed_s"], summary["peak_rss_mb"]
    print(f"  {steps:,} env steps in {seconds:.0f} s, peak {peak:.0f} MB")
    if "growth_mb_per_hour_after_fill" in summary:
        print(
            f"  after the replay filled (step {buffer_size:,}): {summary['rss_at_fill_mb']:.0f} MB -> "
            f"{summary['rss_end_mb']:.0f} MB over {summary['hours_after_fill']:.2f} h, "
            f"fitted growth {summary['growth_mb_per_hour_after_fill']:+.1f} MB/h"
        )
    if summary.get("steps_per_s_by_quarter"):
        print("  steps/s by quarter: " + ", ".join(f"{r:.0f}" for r in summary["steps_per_s_by_quarter"]))


def run(cfg: BenchSoakConfig) -> dict[str, object]:
    """Start the run, sample it until it ends, print and write the summary."""
    if cfg.agent not in RL_AGENTS:
        raise ValueError(f"--agent must be one of {', '.join(RL_AGENTS)}, not {cfg.agent!r}")
    if min(cfg.steps, cfg.seconds, cfg.buffer_size, cfg.num_envs) < 1 or not cfg.sample_every > 0:
        raise ValueError("steps, seconds, buffer_size and sample_every must be positive")
    if cfg.json_out is not None and not cfg.json_out.parent.is_dir():
        raise FileNotFoundError(f"--json-out: folder {cfg.json_out.parent} does not exist")
    cmd = [
        sys.executable, "-m", "reach.cli", "train", "--out", str(cfg.out),
        "--steps", str(cfg.steps), "--time-limit", str(cfg.seconds),
        "--agent", cfg.agent, f"--{cfg.agent}.buffer-size", str(cfg.buffer_size),
        "--num-envs", str(cfg.num_envs),
    ]  # fmt: skip
    samples = _sample_run(cmd, cfg.sample_every)
    summary = summarise(samples, cfg.buffer_size)
    result = {
        "benchmark": "soak",
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
        "command": cmd[2:],
        "machine": machine(),
        "summary": summary,
        "samples": samples,
    }
    _print_summary(result, cfg.buffer_size)
    if cfg.json_out:
        atomic_write_json(cfg.json_out, result)
    return result
