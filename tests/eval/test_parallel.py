"""Tier 1: the worker pool reports a dead worker by pid even when the pool itself does not
notice the death (as when a worker is killed inside the pool's own queues), and it leaves
no thread of its own behind."""

from __future__ import annotations

import concurrent.futures.process
import os
import signal
import threading
import time
from typing import Any

import pytest

from reach.eval.parallel import run_in_workers
from reach.lifetime import WorkerError


def _unit(run: Any, checkpoint: Any, config: Any, domain: str, seeds: list[int], policy: Any) -> list[dict]:
    """A unit shaped like an evaluation's: the one on seed 0 kills its worker."""
    if seeds[0] == 0:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.2)
    return [{"episode_seed": s} for s in seeds]


def test_a_death_the_pool_misses_is_reported_as_a_death_not_a_stall(monkeypatch: pytest.MonkeyPatch) -> None:
    # The pool's manager thread then neither fails the futures nor ends the other worker.
    manager = concurrent.futures.process._ExecutorManagerThread
    monkeypatch.setattr(manager, "terminate_broken", lambda *_: None)
    units = {i: (None, None, None, "sim", [i * 10 + 10 if i else 0], None) for i in range(4)}
    started = time.monotonic()
    with pytest.raises(WorkerError) as caught:
        run_in_workers(units, 2, timeout=60, finished=lambda *_: None, fn=_unit)
    message = str(caught.value)
    assert "died (signal SIGKILL) on domain sim, 1 episodes from seed 0" in message, message
    assert time.monotonic() - started < 60  # seen at once, not after the timeout


def test_the_pools_own_thread_has_ended_when_a_death_is_reported() -> None:
    # Left running, it races the interpreter's exit hook over its wake-up pipe, and the
    # command's one-line error gains a traceback.
    units = {i: (None, None, None, "sim", [i * 10 + 10 if i else 0], None) for i in range(4)}
    with pytest.raises(WorkerError):
        run_in_workers(units, 2, timeout=60, finished=lambda *_: None, fn=_unit)
    manager = concurrent.futures.process._ExecutorManagerThread
    assert not [t for t in threading.enumerate() if isinstance(t, manager)]


class _ReapedElsewhere:
    """A worker that another thread reaps: its first joins return before its exit code is set."""

    def __init__(self, exitcode: int, joins_before: int) -> None:
        self._code, self._left, self.exitcode = exitcode, joins_before, None

    def join(self, timeout: float | None = None) -> None:
        self._left -= 1
        if self._left < 0:
            self.exitcode = self._code


def test_a_death_is_named_when_the_pools_thread_reaps_the_worker_first() -> None:
    from reach.eval.parallel import _died

    unit = (None, None, None, "sim", [0, 1], None)
    procs = {11: _ReapedElsewhere(-signal.SIGKILL, 3), 12: _ReapedElsewhere(-signal.SIGTERM, 1)}
    message = _died({0: unit}, {0: (11, 0.0)}, procs)
    assert message == "eval worker pid 11 died (signal SIGKILL) on domain sim, 2 episodes from seed 0"
