"""Test set-up: headless GL before anything imports mujoco, and small shared helpers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

import reach  # noqa: F401  (registers the envs)


def _read_recording(path: Path) -> tuple[set[str], dict[str, list[tuple[int, float]]]]:
    """An .rrd file read back with rerun's reader: every entity path, and each scalar entity's
    (step, value) pairs by metric name (of every recording the file holds)."""
    from rerun.chunk import RrdReader

    entities: set[str] = set()
    scalars: dict[str, list[tuple[int, float]]] = {}
    reader = RrdReader(path)
    stores = reader.recordings()
    chunks = (
        [c for store in stores for c in reader.stream(store=store)] if len(stores) > 1 else reader.stream()
    )
    for chunk in chunks:
        entities.add(chunk.entity_path)
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names and "step" in batch.schema.names:
            steps, values = batch.column("step").to_pylist(), batch.column("Scalars:scalars").to_pylist()
            pairs = zip(steps, values, strict=True)
            scalars.setdefault(chunk.entity_path.lstrip("/"), []).extend((s, v[0]) for s, v in pairs)
    return entities, scalars


@pytest.fixture
def read_recording():
    """:func:`_read_recording`: an .rrd file's entity paths and its scalars' (step, value) pairs."""
    return _read_recording


def _check_running_mean_then_average(onlines: list, averages: list, tau: float) -> None:
    """Averaged weights after updates 1..n (flat tensors) against the online ones: the plain
    mean of every update so far while ``1 / n >= tau``, then ``(1 - tau) * previous + tau *
    online``; and never equal to the newest online weights."""
    import torch

    for n, average in enumerate(averages, start=1):
        if 1.0 / n >= tau:
            torch.testing.assert_close(average, torch.stack(onlines[:n]).mean(dim=0))
        else:
            torch.testing.assert_close(average, (1 - tau) * averages[n - 2] + tau * onlines[n - 1])
    assert not torch.equal(averages[-1], onlines[-1])


@pytest.fixture
def check_running_mean_then_average():
    """:func:`_check_running_mean_then_average`, for the agents' ``ema_tau``."""
    return _check_running_mean_then_average
