"""Worker processes end when their parent ends, however it ends.

A process pool's workers and the vector env's workers are children of the command that
started them; killed with SIGKILL, the parent cannot tell them to stop, and each would keep
its renderer (a few hundred MB) alive for good. On Linux each worker asks the kernel to
send it SIGKILL when its parent thread dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere it
watches its parent's pid from a thread.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time
from typing import Any

PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Make this process end when its parent does (call first thing in a worker), and leave
    Ctrl-C to the parent: the terminal sends SIGINT to the whole process group, and the
    parent stops its workers itself after saving where it was."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent:  # the parent died before the request took effect
                os._exit(1)
            return
    threading.Thread(target=_watch, args=(parent,), daemon=True, name="reach-parent-watch").start()


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


class WorkerError(RuntimeError):
    """A worker process died or stalled; the message names it and what was kept."""


class RunStoppedError(Exception):
    """A run stopped by SIGTERM or SIGINT after saving where it was."""

    def __init__(self, signum: int, message: str) -> None:
        super().__init__(message)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """The shell's convention: 128 plus the signal's number."""
        return 128 + self.signum


class StopRequests:
    """While active, SIGTERM and SIGINT ask the run to stop at its next step boundary
    instead of killing it mid-write (a second Ctrl-C interrupts at once). Only the main
    thread can take signals; elsewhere this does nothing."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopRequests:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGTERM, signal.SIGINT):
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: object) -> None:
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signum = signum

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None
