"""The core count, written once: the cores this process may run on (its CPU affinity) and
how many of them a process should use."""

from __future__ import annotations

import os


def core_ids() -> list[int]:
    """The ids of the cores this process may run on (its affinity; all cores where the
    platform has no affinity)."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def machine_cores() -> int:
    """How many cores this process may run on."""
    return len(core_ids())


def usable_cores() -> int:
    """:func:`machine_cores`, capped by ``OMP_NUM_THREADS`` when set (Ray sets it to a task's
    CPUs; ``reach sweep`` trials set it too)."""
    cores = machine_cores()
    limit = os.environ.get("OMP_NUM_THREADS", "")
    if limit.isdigit() and int(limit) > 0:
        cores = min(cores, int(limit))
    return cores
