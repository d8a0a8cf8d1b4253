"""Progress of long work: a live tqdm bar on a terminal; in a file or a CI log, a plain line
at a fixed interval (done/total, rate, ETA and the bar's figures), never carriage returns.

:func:`progress_bar` takes tqdm's arguments that this project uses (``total``, ``desc``,
``unit``, ``initial``, ``disable``, an iterable) and gives back an object with tqdm's
``update``, ``set_postfix``, ``close``, iteration and ``with`` support.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any, TextIO

from tqdm import tqdm

INTERVAL_S = float(os.environ.get("REACH_PROGRESS_INTERVAL", "30"))
"""Seconds between plain progress lines (``REACH_PROGRESS_INTERVAL`` overrides)."""


def _duration(seconds: float) -> str:
    seconds = int(max(0, seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


class PlainProgress:
    """tqdm's interface as plain lines: one at most every ``interval`` seconds, and a last
    one at ``close``."""

    def __init__(
        self,
        iterable: Iterable[Any] | None = None,
        total: float | None = None,
        desc: str = "",
        unit: str = "it",
        initial: float = 0,
        interval: float = INTERVAL_S,
        file: TextIO | None = None,
        **terminal_only: Any,
    ) -> None:
        """``terminal_only``: tqdm's display settings (smoothing, leave, ...), unused here."""
        self.iterable = iterable
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable)  # type: ignore[arg-type]
        self.total, self.desc, self.unit = total, desc, unit
        self.n = self.start_n = initial
        self.interval, self.file = interval, file
        self.started = self.last = time.monotonic()
        self.postfix = ""
        self.closed = False

    def line(self) -> str:
        """The current progress line."""
        elapsed = time.monotonic() - self.started
        rate = (self.n - self.start_n) / elapsed if elapsed > 0 else 0.0
        done = f"{self.n:g}" if self.total is None else f"{self.n:g}/{self.total:g} {self.unit}"
        parts = [f"{self.desc}: {done}"]
        if self.total:
            parts[0] += f" ({self.n / self.total:.0%})"
        parts.append(f"{rate:.1f} {self.unit}/s")
        if self.total and rate > 0:
            parts.append(f"ETA {_duration((self.total - self.n) / rate)}")
        parts.append(f"elapsed {_duration(elapsed)}")
        if self.postfix:
            parts.append(self.postfix)
        return ", ".join(parts)

    def _emit(self) -> None:
        print(self.line(), file=self.file or sys.stderr, flush=True)
        self.last = time.monotonic()

    def update(self, n: float = 1) -> None:
        self.n += n
        if time.monotonic() - self.last >= self.interval:
            self._emit()

    def set_postfix(self, ordered_dict: dict[str, Any] | None = None, **kwargs: Any) -> None:
        items = {**(ordered_dict or {}), **kwargs}
        self.postfix = " ".join(f"{k}={v}" for k, v in items.items())

    def set_postfix_str(self, text: str = "", refresh: bool = True) -> None:
        self.postfix = text

    def refresh(self) -> None:
        """A line if the interval has passed (for callers that set ``n`` themselves)."""
        if time.monotonic() - self.last >= self.interval:
            self._emit()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._emit()

    def __iter__(self) -> Iterator[Any]:
        assert self.iterable is not None, "progress_bar: nothing to iterate"
        for item in self.iterable:
            yield item
            self.update(1)
        self.close()

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Silent(PlainProgress):
    def _emit(self) -> None:
        pass


def progress_bar(iterable: Iterable[Any] | None = None, *, disable: bool = False, **kwargs: Any) -> Any:
    """A tqdm bar on a terminal, :class:`PlainProgress` lines elsewhere, nothing when
    ``disable``."""
    if disable:
        return _Silent(iterable, **kwargs)
    if sys.stderr.isatty():
        return tqdm(iterable, **kwargs)
    return PlainProgress(iterable, **kwargs)


def abandon(bar: Any) -> None:
    """Close ``bar`` without a last line (a work that failed: its one-line error follows
    instead): a tqdm bar is cleared from the terminal."""
    if isinstance(bar, PlainProgress):
        bar.closed = True
    else:
        bar.leave = False
        bar.close()
