"""Evaluation work that survives: finished units kept on disk as they come, and worker
processes watched, so that a worker that dies or stalls is reported by name with what
finished kept, and the same command resumes.

A unit is one domain's run of up to ten episodes; its records depend only on its arguments,
so units may finish in any order and the evaluation is the same however it was split over
workers or over interrupted attempts.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from reach.lifetime import WorkerError, die_with_parent

Records = list[dict[str, Any]]


class Partial:
    """``OUT.partial.jsonl``: a header naming the evaluation (run, checkpoint digest, seeds,
    domains, policy), then one line per finished unit. A file of another evaluation is
    refused, never overwritten."""

    def __init__(self, path: Path, identity: dict[str, Any], units: int) -> None:
        self.path, self.identity, self.units = path, identity, units
        self.count = 0

    def load(self) -> dict[int, Records]:
        """The units a previous attempt finished (said in one line), ``{}`` when none."""
        if not self.path.exists():
            return {}
        lines = self.path.read_text(encoding="utf-8", errors="replace").splitlines()
        try:
            header = json.loads(lines[0])["eval"] if lines else None
        except (json.JSONDecodeError, KeyError, TypeError):
            header = None
        if header != self.identity:
            differs = (
                [k for k in self.identity if header.get(k) != self.identity[k]]
                if isinstance(header, dict)
                else ["its header"]
            )
            raise FileExistsError(
                f"{self.path} holds a partial evaluation with other {', '.join(differs)}; "
                "remove it or choose another --out"
            )
        done: dict[int, Records] = {}
        for line in lines[1:]:
            try:
                entry = json.loads(line)
                index, records = int(entry["unit"]), entry["records"]
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                continue  # a line cut by a kill
            if 0 <= index < self.units and isinstance(records, list):
                done[index] = records
        self.count = len(done)
        if done:
            episodes = sum(len(r) for r in done.values())
            print(f"eval: resuming from {self.path.name}: {episodes} finished episodes kept")
        return done

    def add(self, index: int, records: Records) -> None:
        """Append one finished unit (flushed; the header first)."""
        if not self.path.exists():
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text(json.dumps({"eval": self.identity}) + "\n", encoding="utf-8")
        with self.path.open("a", encoding="utf-8") as handle:
            handle.write(json.dumps({"unit": index, "records": records}) + "\n")
            handle.flush()
        self.count += 1

    def kept(self) -> str:
        """What the file holds, for an error message."""
        if not self.count:
            return "no unit had finished;"
        return f"{self.count} of {self.units} units of episodes finished and are kept in {self.path};"


START_UP_S = 120.0
"""Seconds allowed, beyond the timeout, for the workers to start (spawn, import, first
render context) before one must have announced a unit."""

_STARTED: Any = None
"""The queue a worker announces each unit on: ``(unit, pid)`` (the parent times it)."""


def _init_worker(started: Any) -> None:
    global _STARTED
    die_with_parent()
    _STARTED = started


def _run_unit(fn: Callable[..., Records], index: int, args: tuple[Any, ...]) -> Records:
    _STARTED.put((index, os.getpid()))
    return fn(*args)


def _describe(unit: tuple[Any, ...]) -> str:
    """A unit as ``domain D, seeds a..b`` (its arguments: run, checkpoint, config, domain,
    seeds, policy)."""
    seeds = unit[4]
    return f"domain {unit[3]}, {len(seeds)} episodes from seed {seeds[0]}"


def _stop(pool: ProcessPoolExecutor, force: bool) -> None:
    """Shut the pool down without waiting on a stopped worker: killed at once when
    ``force``, otherwise given a few seconds to exit; then wait for the pool's own thread."""
    processes = list(getattr(pool, "_processes", {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)  # shutdown() drops it
    if force:
        for process in processes:
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + 10
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1)
    # The pool's manager thread closes its wake-up pipe as it ends; left running, it races
    # the interpreter's exit hook, which writes to that pipe, and a closed one prints a
    # traceback after the command's one-line error. The workers are gone by then, so it
    # has only its queues to close.
    if manager is not None:
        manager.join(10)


def run_in_workers(
    units: dict[int, tuple[Any, ...]],
    workers: int,
    timeout: float,
    finished: Callable[[int, Records], None],
    fn: Callable[..., Records],
) -> None:
    """Run ``fn(*units[i])`` for every unit in spawned worker processes, calling
    ``finished(i, records)`` as each ends. A worker that dies, or that spends more than
    ``timeout`` seconds on one unit (stopped or stuck), ends the work with a
    :class:`WorkerError` naming its pid and unit; what finished has been handed on."""
    context = mp.get_context("spawn")
    started = context.SimpleQueue()  # written at once, so an announced unit is never lost
    running: dict[int, tuple[int, float]] = {}
    procs: dict[int, Any] = {}
    workers = min(workers, len(units))  # no more processes than units
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker, initargs=(started,))
    force = True
    try:
        futures: dict[Future[Records], int] = {pool.submit(_run_unit, fn, i, a): i for i, a in units.items()}
        last_event = time.monotonic() + START_UP_S  # spawning and importing come first
        while futures:
            done, _ = wait(futures, timeout=0.5, return_when=FIRST_COMPLETED)
            procs.update(getattr(pool, "_processes", None) or {})
            # Seen here, not only through the pool: a worker killed inside the pool's own
            # queues can leave its manager waiting, and the death read as a stall. Read
            # before the queue, so that all a dead worker announced is in it.
            dead = any(process.exitcode is not None for process in procs.values())
            while not started.empty():  # the only reader, so a non-empty queue has a message
                index, pid = started.get()
                running[index] = (pid, time.monotonic())
                last_event = time.monotonic()
            for future in done:
                index = futures.pop(future)
                try:
                    records = future.result()
                except BrokenProcessPool:
                    raise WorkerError(_died(units, running, procs)) from None
                running.pop(index, None)
                finished(index, records)
                last_event = time.monotonic()
            if dead:
                raise WorkerError(_died(units, running, procs))
            now = time.monotonic()
            for index, (pid, since) in running.items():
                if now - since > timeout:
                    raise WorkerError(
                        f"eval worker pid {pid} made no progress for {timeout:g} s on "
                        f"{_describe(units[index])} (stopped or stuck)"
                    )
            if futures and not running and now - last_event > timeout:  # none announced a unit
                raise WorkerError(f"no eval worker started a unit for {timeout:g} s (stopped or stuck)")
        force = False
    finally:
        _stop(pool, force)


def _died(
    units: dict[int, tuple[Any, ...]], running: dict[int, tuple[int, float]], procs: dict[int, Any]
) -> str:
    """The message for a pool broken by a worker's death: the pid and unit it held. The pool
    ends the other workers with SIGTERM once it breaks, so the dead one is the worker that
    ended otherwise. Each worker is waited on until its exit code is known: the pool's own
    thread may reap a worker while this one looks, and a join then returns before the code is
    set."""
    deadline = time.monotonic() + 10
    for process in procs.values():
        while process.exitcode is None and time.monotonic() < deadline:
            process.join(0.1)
    dead = [pid for pid, p in procs.items() if p.exitcode is not None and p.exitcode != -signal.SIGTERM]
    if not dead:
        return f"an eval worker died (one of pids {', '.join(map(str, procs))})"
    pid = dead[0]
    held = [index for index, (holder, _) in running.items() if holder == pid]
    where = _describe(units[held[0]]) if held else "no unit (between units)"
    code = procs[pid].exitcode
    how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
    return f"eval worker pid {pid} died ({how}) on {where}"
