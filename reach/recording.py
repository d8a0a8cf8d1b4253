"""rerun recordings written atomically: logged to a temp file, renamed when complete.

A rerun ``RecordingStream`` keeps its threads and about a megabyte for the life of the
process that made it, even once dropped; so the recording a training run rebuilds at every
checkpoint (:func:`write_series`) goes through one stream per process, pointed at a new
file each time, and a long run's memory stays flat.
"""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
import rerun as rr


def viewer_url(connect: str | None) -> str | None:
    """A rerun gRPC URL from ``--connect``'s value (a URL, or a port on this machine; ``None``
    when not given), refused in one line unless something listens there: a viewer
    (``rerun``), or a relay (``rerun --serve-relay``), or ``rerun --save FILE``."""
    if connect is None:
        return None
    url = f"rerun+http://127.0.0.1:{connect}/proxy" if connect.isdigit() else connect
    parsed = urlparse(url)
    if parsed.scheme not in ("rerun", "rerun+http", "rerun+https") or not parsed.hostname:
        raise ValueError(f"connect: expected a port or rerun+http://HOST:PORT/proxy, got {connect!r}")
    try:
        with socket.create_connection((parsed.hostname, parsed.port or 9876), timeout=3):
            pass
    except OSError as exc:
        raise ValueError(f"connect: no rerun viewer listens at {url} ({exc.strerror or exc})") from None
    return url


def _flush(rec: rr.RecordingStream, url: str | None) -> None:
    """Flush ``rec``; a live viewer that went away costs a warning, never the file."""
    try:
        rec.flush()
    except RuntimeError as exc:
        if url is None:
            raise
        print(f"reach: warning: the live stream to {url} was lost ({exc})", file=sys.stderr)


class LiveStream:
    """Metrics and frames of a training run streamed to a running rerun viewer as they are
    logged (the run's train.rrd is written as usual)."""

    def __init__(self, url: str, application_id: str = "reach-train") -> None:
        self.url = url
        self.rec = rr.RecordingStream(application_id)
        self.rec.set_sinks(rr.GrpcSink(url))

    def scalars(self, record: dict[str, Any]) -> None:
        """One metrics record: each number as a scalar on the ``step`` timeline."""
        self.rec.set_time("step", sequence=int(record["step"]))
        for key, value in scalar_items(record):
            self.rec.log(key, rr.Scalars(value))

    def frame(self, step: int, png: bytes) -> None:
        """An observation frame (PNG bytes)."""
        _log_frame(self.rec, step, png)

    def close(self) -> None:
        _flush(self.rec, self.url)
        self.rec.disconnect()


def _batching() -> rr.ChunkBatcherConfig:
    # Chunks close by size, not by the clock: rerun's default closes one every 200 ms, so
    # on a starved CPU a recording came out of many small chunks, 4x its usual size.
    return rr.ChunkBatcherConfig(flush_tick=3600.0, flush_num_bytes=2 * 2**20)


@contextmanager
def _atomic_rrd(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temp path beside ``path`` (an .rrd file) to write, renamed over it on success."""
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"recording path must end in .rrd, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def scalar_items(record: dict[str, Any]) -> Iterator[tuple[str, float]]:
    """A metrics record's numbers other than its ``step`` (booleans left out)."""
    for key, value in record.items():
        if key != "step" and isinstance(value, (int, float)) and not isinstance(value, bool):
            yield key, float(value)


def _log_frame(rec: rr.RecordingStream, step: int, png: bytes) -> None:
    rec.set_time("step", sequence=step)
    rec.log("samples/observation", rr.EncodedImage(contents=png, media_type="image/png"))


@contextmanager
def recording(
    path: str | os.PathLike[str], application_id: str = "reach", connect: str | None = None
) -> Iterator[rr.RecordingStream]:
    """A ``RecordingStream`` saving to ``path``, and streaming to the viewer at the gRPC URL
    ``connect`` too when given; the file appears only once it is complete."""
    with _atomic_rrd(path) as tmp:
        rec = rr.RecordingStream(application_id, batcher_config=_batching())
        if connect is None:
            rec.save(str(tmp))
        else:
            rec.set_sinks(rr.FileSink(str(tmp)), rr.GrpcSink(connect))
        yield rec
        _flush(rec, connect)
        rec.disconnect()


_REBUILDERS: dict[str, rr.RecordingStream] = {}
"""The stream :func:`write_series` reuses, by application id."""


SLICE = 4096
"""Scalars sent to rerun per call: each call's working memory stays this small, whatever
the length of the series (a run's whole history is sent at every checkpoint)."""


def write_series(
    path: str | os.PathLike[str], application_id: str, series: dict[str, Any], frames: list[str]
) -> None:
    """Write a recording atomically: scalars on a ``step`` timeline, one column each
    (``series``: name -> ``(steps, values)``, sequences or arrays), and PNG frames named
    ``step_N.png`` (``frames``: their paths)."""
    if application_id not in _REBUILDERS:
        _REBUILDERS[application_id] = rr.RecordingStream(application_id, batcher_config=_batching())
    rec = _REBUILDERS[application_id]
    with _atomic_rrd(path) as tmp:
        rec.save(str(tmp))  # only what is logged from here on goes to this file
        for key, (steps, values) in series.items():
            steps, values = np.asarray(steps, np.int64), np.asarray(values, np.float64)
            for start in range(0, len(steps), SLICE):
                index = rr.TimeColumn("step", sequence=steps[start : start + SLICE])
                part = rr.Scalars.columns(scalars=values[start : start + SLICE])
                rec.send_columns(key, indexes=[index], columns=part)
        for png in frames:
            _log_frame(rec, int(Path(png).stem.split("_")[1]), Path(png).read_bytes())
        rec.flush()
        rec.save(os.devnull)  # closes the file
